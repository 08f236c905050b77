//! The expression DAG: node kinds, typed handles, and the hash-consing arena ([`Context`]).
//!
//! Every node is interned once: structurally equal expressions built in the same context get the
//! same [`ExprId`]. A node's children always have smaller ids than the node itself, so ascending id
//! order is a topological order; every pass in the crate relies on this and walks nodes without
//! recursion.

pub use crate::functions::{CmpOp, Fn1, Fn2};
use crate::num::Num;
use rustc_hash::FxHashMap;

/// Handle to an interned expression inside a [`Context`].
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct ExprId(pub(crate) u32);

impl ExprId {
    /// Position in the arena (also a topological rank).
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Handle to a symbol (a named scalar variable).
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct SymId(pub(crate) u32);

impl SymId {
    /// Position in the context's symbol table.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// One node of the DAG. Construct nodes only through [`Context`]'s builder methods, which keep
/// them canonical (see the crate documentation for what "canonical" means).
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// A numeric constant.
    Num(Num),
    /// A symbol.
    Sym(SymId),
    /// n-ary sum (n ≥ 2): at most one numeric term, first; the other terms sorted by id, with
    /// distinct non-numeric parts (like terms collected).
    Add(Box<[ExprId]>),
    /// n-ary product (n ≥ 2): at most one numeric coefficient (≠ 0, 1), first; the other factors
    /// sorted by id, with distinct bases (powers collected).
    Mul(Box<[ExprId]>),
    /// `base ^ exponent`.
    Pow(ExprId, ExprId),
    /// Unary function application.
    Fn1(Fn1, ExprId),
    /// Binary function application.
    Fn2(Fn2, ExprId, ExprId),
    /// Stumpff function `c_n(s) = Σ_k (−s)^k / (2k+n)!`: the smooth arc primitives
    /// (`c_1(φ²) = sin φ / φ`, `c_2(φ²) = (1 − cos φ)/φ²`, …). See [`crate::arc`].
    Stumpff(u32, ExprId),
    /// Comparison, 1.0 when true, 0.0 when false.
    Cmp(CmpOp, ExprId, ExprId),
    /// `select(cond, a, b)`: `a` where `cond ≠ 0`, else `b`.
    Select(ExprId, ExprId, ExprId),
}

impl Node {
    /// Calls `f` on each child in order.
    pub fn for_each_child(&self, mut f: impl FnMut(ExprId)) {
        match self {
            Node::Num(_) | Node::Sym(_) => {}
            Node::Add(xs) | Node::Mul(xs) => xs.iter().for_each(|&x| f(x)),
            Node::Pow(a, b) | Node::Fn2(_, a, b) | Node::Cmp(_, a, b) => {
                f(*a);
                f(*b)
            }
            Node::Fn1(_, a) | Node::Stumpff(_, a) => f(*a),
            Node::Select(c, a, b) => {
                f(*c);
                f(*a);
                f(*b)
            }
        }
    }
}

/// The arena: interned nodes and the symbol table.
#[derive(Default, Clone, Debug)]
pub struct Context {
    nodes: Vec<Node>,
    lookup: FxHashMap<Node, ExprId>,
    symbols: Vec<String>,
    symbol_lookup: FxHashMap<String, SymId>,
    operands: usize,
    node_limit: Option<usize>,
}

/// A derivation found the arena over its size limit ([`Context::set_node_limit`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NodeLimitExceeded {
    /// [`Context::size`] when the limit was found exceeded.
    pub nodes: usize,
    /// The limit.
    pub limit: usize,
}

impl std::fmt::Display for NodeLimitExceeded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the symbolic work went over its budget: {} expression nodes and operands, the limit is {}",
            self.nodes, self.limit
        )
    }
}

impl std::error::Error for NodeLimitExceeded {}

impl Context {
    /// An empty context.
    pub fn new() -> Context {
        Context::default()
    }

    /// Interns a node as it is (no canonicalization). Crate-internal: builders call this once
    /// they have put the node in canonical form.
    pub(crate) fn intern(&mut self, node: Node) -> ExprId {
        if let Some(&id) = self.lookup.get(&node) {
            return id;
        }
        let id = ExprId(u32::try_from(self.nodes.len()).expect("CAS arena exceeds 2^32 nodes"));
        let mut operands = 0;
        node.for_each_child(|_| operands += 1);
        self.operands += operands;
        self.nodes.push(node.clone());
        self.lookup.insert(node, id);
        id
    }

    /// The node behind a handle.
    pub fn node(&self, id: ExprId) -> &Node {
        &self.nodes[id.index()]
    }

    /// Number of nodes in the arena.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when the arena holds no node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The arena's size: its nodes plus their operands (a sum of n terms counts n + 1), which is
    /// what its memory and the time to build it grow with.
    pub fn size(&self) -> usize {
        self.nodes.len() + self.operands
    }

    /// Caps the arena's [`Context::size`] for the derivations that check it ([`Context::check_node_limit`]
    /// between their steps: the equations of motion link by link, Jacobians column by column), so
    /// that a model too large to derive is refused after bounded work instead of exhausting memory.
    /// Builders themselves never fail; `None` (the default of a new context) is no limit.
    pub fn set_node_limit(&mut self, limit: Option<usize>) {
        self.node_limit = limit;
    }

    /// The node limit, if any.
    pub fn node_limit(&self) -> Option<usize> {
        self.node_limit
    }

    /// `Err` when the arena's [`Context::size`] is over its limit.
    pub fn check_node_limit(&self) -> Result<(), NodeLimitExceeded> {
        match self.node_limit {
            Some(limit) if self.size() > limit => Err(NodeLimitExceeded { nodes: self.size(), limit }),
            _ => Ok(()),
        }
    }

    /// The symbol with this name, created on first use.
    pub fn symbol_id(&mut self, name: &str) -> SymId {
        if let Some(&s) = self.symbol_lookup.get(name) {
            return s;
        }
        let s = SymId(u32::try_from(self.symbols.len()).expect("too many symbols"));
        self.symbols.push(name.to_string());
        self.symbol_lookup.insert(name.to_string(), s);
        s
    }

    /// `count` new symbols `#base[0]`, `#base[1]`, … named apart from every existing symbol (more
    /// `#` until no name is taken): arguments of derived quantities (accelerations, reference
    /// velocities) that must not collide with a model's own names.
    pub fn fresh_symbols(&mut self, base: &str, count: usize) -> Vec<SymId> {
        let mut tag = String::from("#");
        while (0..count).any(|i| self.find_symbol(&format!("{tag}{base}[{i}]")).is_some()) {
            tag.push('#');
        }
        (0..count).map(|i| self.symbol_id(&format!("{tag}{base}[{i}]"))).collect()
    }

    /// The symbol with this name, if it exists.
    pub fn find_symbol(&self, name: &str) -> Option<SymId> {
        self.symbol_lookup.get(name).copied()
    }

    /// The name of a symbol.
    pub fn symbol_name(&self, s: SymId) -> &str {
        &self.symbols[s.index()]
    }

    /// Number of symbols.
    pub fn symbol_count(&self) -> usize {
        self.symbols.len()
    }

    /// Expression for a symbol, created on first use.
    pub fn symbol(&mut self, name: &str) -> ExprId {
        let s = self.symbol_id(name);
        self.intern(Node::Sym(s))
    }

    /// Expression for an existing symbol handle.
    pub fn sym(&mut self, s: SymId) -> ExprId {
        self.intern(Node::Sym(s))
    }

    /// The numeric value when `id` is a constant.
    pub fn as_num(&self, id: ExprId) -> Option<Num> {
        match self.node(id) {
            Node::Num(n) => Some(*n),
            _ => None,
        }
    }

    /// The symbol when `id` is a bare symbol.
    pub fn as_sym(&self, id: ExprId) -> Option<SymId> {
        match self.node(id) {
            Node::Sym(s) => Some(*s),
            _ => None,
        }
    }

    /// True when `id` is the exact or float constant zero.
    pub fn is_zero(&self, id: ExprId) -> bool {
        self.as_num(id).is_some_and(|n| n.is_zero())
    }

    /// True when `id` is the constant one.
    pub fn is_one(&self, id: ExprId) -> bool {
        self.as_num(id).is_some_and(|n| n.is_one())
    }

    /// All nodes reachable from `roots`, in ascending id (topological) order.
    pub fn reachable(&self, roots: &[ExprId]) -> Vec<ExprId> {
        self.reachable_until(roots, |_| false)
    }

    /// Nodes reachable from `roots` without passing through a node for which `stop` holds (such
    /// nodes are included, their children are not unless reached otherwise), in id order.
    pub fn reachable_until(&self, roots: &[ExprId], stop: impl Fn(ExprId) -> bool) -> Vec<ExprId> {
        let Some(max) = roots.iter().max() else { return Vec::new() };
        let mut seen = vec![false; max.index() + 1];
        let mut stack: Vec<ExprId> = roots.to_vec();
        let mut out = Vec::new();
        while let Some(id) = stack.pop() {
            if seen[id.index()] {
                continue;
            }
            seen[id.index()] = true;
            out.push(id);
            if stop(id) {
                continue;
            }
            self.node(id).for_each_child(|c| {
                if !seen[c.index()] {
                    stack.push(c)
                }
            });
        }
        out.sort_unstable();
        out
    }

    /// Number of distinct nodes reachable from `roots` (the DAG size).
    pub fn dag_size(&self, roots: &[ExprId]) -> usize {
        self.reachable(roots).len()
    }

    /// Symbols that occur in `roots`, sorted by id.
    pub fn free_symbols(&self, roots: &[ExprId]) -> Vec<SymId> {
        let mut out: Vec<SymId> = self.reachable(roots).into_iter().filter_map(|id| self.as_sym(id)).collect();
        out.sort_unstable();
        out
    }

    /// For every node reachable from `roots`, whether it depends on symbol `s`; indexed by
    /// [`ExprId::index`], length `max(roots) + 1`.
    pub fn dependency_mask(&self, roots: &[ExprId], s: SymId) -> Vec<bool> {
        let order = self.reachable(roots);
        let len = order.last().map_or(0, |l| l.index() + 1);
        let mut dep = vec![false; len];
        for id in order {
            let node = self.node(id);
            let d = match node {
                Node::Sym(t) => *t == s,
                _ => {
                    let mut any = false;
                    node.for_each_child(|c| any |= dep[c.index()]);
                    any
                }
            };
            dep[id.index()] = d;
        }
        dep
    }

    /// True when `e` contains symbol `s`.
    pub fn depends_on(&self, e: ExprId, s: SymId) -> bool {
        self.dependency_mask(&[e], s)[e.index()]
    }
}
