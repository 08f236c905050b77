//! The AST builder: pest pairs to [`crate::ast`] nodes, with spans in the whole source and
//! expression precedence by a Pratt parser.

use crate::ast::*;
use crate::grammar::Rule;
use crate::keywords;
use pest::iterators::{Pair, Pairs};
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::OnceLock;

fn pratt() -> &'static PrattParser<Rule> {
    static P: OnceLock<PrattParser<Rule>> = OnceLock::new();
    P.get_or_init(|| {
        PrattParser::new()
            .op(Op::infix(Rule::op_or, Assoc::Left))
            .op(Op::infix(Rule::op_and, Assoc::Left))
            .op(Op::infix(Rule::op_eq, Assoc::Left)
                | Op::infix(Rule::op_ne, Assoc::Left)
                | Op::infix(Rule::op_lt, Assoc::Left)
                | Op::infix(Rule::op_le, Assoc::Left)
                | Op::infix(Rule::op_gt, Assoc::Left)
                | Op::infix(Rule::op_ge, Assoc::Left))
            .op(Op::infix(Rule::op_add, Assoc::Left) | Op::infix(Rule::op_sub, Assoc::Left))
            .op(Op::infix(Rule::op_mul, Assoc::Left) | Op::infix(Rule::op_div, Assoc::Left))
            .op(Op::prefix(Rule::op_neg) | Op::prefix(Rule::op_not))
            .op(Op::infix(Rule::op_pow, Assoc::Right))
            .op(Op::postfix(Rule::index))
    })
}

/// Children of a pair without keyword tokens.
type KidPairs<'i> = std::iter::Filter<Pairs<'i, Rule>, fn(&Pair<'i, Rule>) -> bool>;

/// The children of a pair, keywords left out.
trait Kids<'i> {
    fn kids(self) -> KidPairs<'i>;
}

impl<'i> Kids<'i> for Pair<'i, Rule> {
    fn kids(self) -> KidPairs<'i> {
        self.into_inner().filter(|p| !keywords::is_skipped_token(p.as_rule()))
    }
}

/// Builds AST nodes from the pairs of one parse of `source[offset..]`, with spans in the whole
/// source.
struct AstBuilder<'s> {
    /// Where the parsed text begins in `source`.
    offset: usize,
    /// The whole source, to trim trailing whitespace and comments from spans.
    source: &'s str,
}

impl AstBuilder<'_> {
    /// The pair's span without the whitespace and comments pest may include at its end.
    fn span(&self, p: &Pair<Rule>) -> Span {
        let s = p.as_span();
        let (start, mut end) = (s.start() + self.offset, s.end() + self.offset);
        loop {
            let text = &self.source[start..end];
            let trimmed = text.trim_end();
            let line_start = trimmed.rfind('\n').map_or(0, |i| i + 1);
            let cut = match trimmed[line_start..].find("//") {
                Some(c) => line_start + c,
                None => trimmed.len(),
            };
            let new_end = start + cut;
            if new_end == end || new_end <= start {
                break;
            }
            end = new_end;
        }
        Span::new(start, end)
    }

    fn ident(&self, p: Pair<Rule>) -> Ident {
        Ident { name: p.as_str().to_string(), span: self.span(&p) }
    }

    fn expr(&self, p: Pair<Rule>) -> Expr {
        debug_assert_eq!(p.as_rule(), Rule::expr);
        self.expr_pairs(p.into_inner())
    }

    fn expr_pairs(&self, pairs: Pairs<Rule>) -> Expr {
        pratt()
            .map_primary(|p| self.primary(p))
            .map_prefix(|op, rhs| {
                let span = self.span(&op).to(rhs.span);
                let u = if op.as_rule() == Rule::op_neg { UnOp::Neg } else { UnOp::Not };
                Expr { kind: ExprKind::Unary(u, Box::new(rhs)), span }
            })
            .map_postfix(|lhs, op| {
                let span = lhs.span.to(self.span(&op));
                let idx: Vec<Expr> = op.kids().map(|e| self.expr(e)).collect();
                Expr { kind: ExprKind::Index(Box::new(lhs), idx), span }
            })
            .map_infix(|lhs, op, rhs| {
                let b = match op.as_rule() {
                    Rule::op_or => BinOp::Or,
                    Rule::op_and => BinOp::And,
                    Rule::op_eq => BinOp::Eq,
                    Rule::op_ne => BinOp::Ne,
                    Rule::op_lt => BinOp::Lt,
                    Rule::op_le => BinOp::Le,
                    Rule::op_gt => BinOp::Gt,
                    Rule::op_ge => BinOp::Ge,
                    Rule::op_add => BinOp::Add,
                    Rule::op_sub => BinOp::Sub,
                    Rule::op_mul => BinOp::Mul,
                    Rule::op_div => BinOp::Div,
                    _ => BinOp::Pow,
                };
                let span = lhs.span.to(rhs.span);
                Expr { kind: ExprKind::Binary(b, Box::new(lhs), Box::new(rhs)), span }
            })
            .parse(pairs)
    }

    fn primary(&self, p: Pair<Rule>) -> Expr {
        let span = self.span(&p);
        let kind = match p.as_rule() {
            Rule::number => ExprKind::Num(p.as_str().parse().unwrap_or(f64::NAN)),
            Rule::boolean => ExprKind::Bool(p.as_str() == "true"),
            Rule::ident => ExprKind::Var(self.ident(p)),
            Rule::expr => return self.expr(p),
            Rule::call => {
                let mut it = p.kids();
                let name = self.ident(it.next().expect("call name"));
                ExprKind::Call(name, it.map(|e| self.expr(e)).collect())
            }
            Rule::matrix => ExprKind::Matrix(p.kids().map(|row| row.kids().map(|e| self.expr(e)).collect()).collect()),
            Rule::norm => ExprKind::Norm(Box::new(self.expr(p.kids().next().expect("norm body")))),
            Rule::if_expr => {
                let mut it = p.kids().map(|e| self.expr(e));
                let (c, a, b) = (it.next(), it.next(), it.next());
                match (c, a, b) {
                    (Some(c), Some(a), Some(b)) => ExprKind::If(Box::new(c), Box::new(a), Box::new(b)),
                    _ => ExprKind::Num(f64::NAN),
                }
            }
            _ => ExprKind::Num(f64::NAN),
        };
        Expr { kind, span }
    }

    fn binding(&self, p: Pair<Rule>) -> Binding {
        let span = self.span(&p);
        let mut it = p.kids();
        let name = self.ident(it.next().expect("binding name"));
        let value = self.expr(it.next().expect("binding value"));
        Binding { name, value, span }
    }

    fn bindings(&self, p: Pair<Rule>) -> Vec<Binding> {
        p.kids().filter(|q| q.as_rule() == Rule::binding).map(|q| self.binding(q)).collect()
    }

    fn unit(&self, p: Pair<Rule>) -> Unit {
        let span = self.span(&p);
        let mut atoms = Vec::new();
        let mut divide = false;
        for q in p.kids() {
            match q.as_rule() {
                Rule::unit_op => divide = q.as_str() == "/",
                Rule::unit_atom => {
                    let mut it = q.kids();
                    let name = it.next().map(|n| n.as_str().to_string()).unwrap_or_default();
                    let exp = it.next().and_then(|e| e.as_str().parse().ok()).unwrap_or(1);
                    atoms.push(UnitAtom { divide, name, exp });
                }
                _ => {}
            }
        }
        Unit { atoms, span }
    }

    fn param_item(&self, p: Pair<Rule>) -> ParamItem {
        let span = self.span(&p);
        let mut it = p.kids();
        let name = self.ident(it.next().expect("param name"));
        let value = self.expr(it.next().expect("param value"));
        let mut unit = None;
        let mut adaptive = None;
        for q in it {
            match q.as_rule() {
                Rule::unit => unit = Some(self.unit(q)),
                Rule::kw_adaptive => adaptive = Some(self.span(&q)),
                _ => {}
            }
        }
        ParamItem { name, value, unit, adaptive, span }
    }

    fn shape(&self, p: Pair<Rule>) -> Expr {
        self.expr(p.kids().next().expect("shape expr"))
    }

    fn interval(&self, p: Pair<Rule>) -> (Expr, Expr) {
        let mut it = p.kids().map(|e| self.expr(e));
        let lo = it.next().expect("interval lo");
        let hi = it.next().expect("interval hi");
        (lo, hi)
    }

    fn range(&self, p: Pair<Rule>) -> (Expr, Expr, bool) {
        let mut it = p.kids();
        let lo = self.expr(it.next().expect("range lo"));
        let inclusive = it.next().is_some_and(|o| o.as_str() == "..=");
        let hi = self.expr(it.next().expect("range hi"));
        (lo, hi, inclusive)
    }

    fn props(&self, p: Pair<Rule>) -> Props {
        let span = self.span(&p);
        let items = p
            .kids()
            .map(|q| {
                let span = self.span(&q);
                let mut it = q.kids();
                let key = self.ident(it.next().expect("prop key"));
                let v = it.next().expect("prop value");
                let value = if v.as_rule() == Rule::word_value {
                    PropValue::Word(v.as_str().to_string(), self.span(&v))
                } else {
                    PropValue::Expr(self.expr(v))
                };
                Prop { key, value, span }
            })
            .collect();
        Props { items, span }
    }

    fn model_stmt(&self, p: Pair<Rule>) -> ModelStmt {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::param_decl => ModelStmt::Param(p.kids().map(|q| self.param_item(q)).collect()),
            Rule::state_decl => ModelStmt::State(
                p.kids()
                    .map(|q| {
                        let span = self.span(&q);
                        let mut it = q.kids();
                        let name = self.ident(it.next().expect("state name"));
                        let shape = it.next().map(|s| self.shape(s));
                        StateItem { name, shape, span }
                    })
                    .collect(),
            ),
            Rule::input_decl => ModelStmt::Input(
                p.kids()
                    .map(|q| {
                        let span = self.span(&q);
                        let mut it = q.kids();
                        let name = self.ident(it.next().expect("input name"));
                        let mut shape = None;
                        let mut bounds = None;
                        for r in it {
                            match r.as_rule() {
                                Rule::shape => shape = Some(self.shape(r)),
                                Rule::interval => bounds = Some(self.interval(r)),
                                _ => {}
                            }
                        }
                        InputItem { name, shape, bounds, span }
                    })
                    .collect(),
            ),
            Rule::der_stmt => ModelStmt::Der(self.der(p)),
            Rule::let_stmt => ModelStmt::Let(self.bindings(p)),
            Rule::const_decl => ModelStmt::Const(self.bindings(p)),
            Rule::gravity_stmt => ModelStmt::Gravity(self.expr(p.kids().next().expect("gravity")), span),
            Rule::chain_block => {
                let mut convention = None;
                let mut items = Vec::new();
                for q in p.kids() {
                    match q.as_rule() {
                        Rule::convention => convention = Some((q.as_str().to_string(), self.span(&q))),
                        _ => items.push(self.chain_item(q)),
                    }
                }
                ModelStmt::Chain(Chain { convention, items, span })
            }
            Rule::actuator_decl => {
                let mut it = p.kids();
                let kind = match it.next().map(|k| k.as_str().to_string()).as_deref() {
                    Some("impedance") => ActuatorKind::Impedance,
                    Some("pressure") => ActuatorKind::Pressure,
                    _ => ActuatorKind::Torque,
                };
                let input = self.ident(it.next().expect("actuator input"));
                let props = it.next().map(|q| self.props(q));
                ModelStmt::Actuator(Actuator { kind, input, props, span })
            }
            Rule::model_for => {
                let mut it = p.kids();
                let var = self.ident(it.next().expect("for var"));
                let (lo, hi, inclusive) = self.range(it.next().expect("for range"));
                let body = it.map(|q| self.model_stmt(q)).collect();
                ModelStmt::For(ForBlock { var, lo, hi, inclusive, body, span })
            }
            _ => ModelStmt::Let(Vec::new()),
        }
    }

    fn der(&self, p: Pair<Rule>) -> Der {
        let span = self.span(&p);
        let mut it = p.kids();
        let mut t = it.next().expect("der target").kids();
        let target = self.ident(t.next().expect("der name"));
        let index = t.next().and_then(|i| i.kids().next()).map(|e| self.expr(e));
        let value = self.expr(it.next().expect("der value"));
        Der { target, index, value, span }
    }

    fn chain_item(&self, p: Pair<Rule>) -> ChainItem {
        let span = self.span(&p);
        match p.as_rule() {
            Rule::chain_for => {
                let mut it = p.kids();
                let var = self.ident(it.next().expect("for var"));
                let (lo, hi, inclusive) = self.range(it.next().expect("for range"));
                let body = it.map(|q| self.chain_item(q)).collect();
                ChainItem::For(ForBlock { var, lo, hi, inclusive, body, span })
            }
            _ => {
                let mut it = p.kids();
                let kind = it.next().and_then(|k| keywords::elem_kind(k.as_str())).unwrap_or(ElemKind::Revolute);
                let mut name = None;
                let mut props = Props { items: Vec::new(), span };
                for q in it {
                    match q.as_rule() {
                        Rule::ident => name = Some(self.ident(q)),
                        Rule::props => props = self.props(q),
                        _ => {}
                    }
                }
                ChainItem::Elem(ChainElem { kind, name, props, span })
            }
        }
    }

    fn problem_stmt(&self, p: Pair<Rule>) -> ProblemStmt {
        let span = self.span(&p);
        let rule = p.as_rule();
        let mut it = p.kids();
        match rule {
            Rule::horizon_stmt => ProblemStmt::Horizon(self.expr(it.next().expect("horizon")), span),
            Rule::step_stmt => ProblemStmt::Step(self.expr(it.next().expect("step")), span),
            Rule::reference_decl => ProblemStmt::Reference(it.map(|q| self.param_item(q)).collect()),
            Rule::minimize_stmt => ProblemStmt::Minimize(self.expr(it.next().expect("minimize")), span),
            Rule::terminal_stmt => ProblemStmt::Terminal(self.expr(it.next().expect("terminal")), span),
            Rule::subject_stmt => ProblemStmt::Subject(
                it.map(|c| {
                    let span = self.span(&c);
                    let mut ci = c.kids();
                    let expr = self.expr(ci.next().expect("constraint"));
                    let bounds = ci.next().map(|i| self.interval(i));
                    Constraint { expr, bounds, span }
                })
                .collect(),
            ),
            Rule::inputs_stmt => {
                let pz = it.next().expect("parameterization").kids().next().expect("kind");
                let par = match pz.as_rule() {
                    Rule::param_knots => {
                        let mut k = pz.kids();
                        let count = self.expr(k.next().expect("knot count"));
                        let interp = k.next().map(|i| {
                            let s = self.span(&i);
                            (if i.as_str() == "cubic" { Interp::Cubic } else { Interp::Linear }, s)
                        });
                        Parameterization::Knots { count, interp }
                    }
                    Rule::param_hold => Parameterization::Hold(self.expr(pz.kids().next().expect("hold"))),
                    _ => Parameterization::Full,
                };
                ProblemStmt::Inputs(par, span)
            }
            Rule::solver_stmt => {
                let kind = self.ident(it.next().expect("solver kind"));
                let mut args = Vec::new();
                let mut props = None;
                for q in it {
                    match q.as_rule() {
                        Rule::ident => args.push(self.ident(q)),
                        Rule::props => props = Some(self.props(q)),
                        _ => {}
                    }
                }
                ProblemStmt::Solver(SolverSpec { kind, args, props, span })
            }
            Rule::let_stmt => ProblemStmt::Let(it.map(|q| self.binding(q)).collect()),
            Rule::const_decl => ProblemStmt::Const(it.map(|q| self.binding(q)).collect()),
            _ => ProblemStmt::Let(Vec::new()),
        }
    }

    fn scenario_stmt(&self, p: Pair<Rule>) -> ScenarioStmt {
        let span = self.span(&p);
        let rule = p.as_rule();
        let mut it = p.kids();
        match rule {
            Rule::duration_stmt => ScenarioStmt::Duration(self.expr(it.next().expect("duration")), span),
            Rule::initial_stmt => ScenarioStmt::Initial(it.map(|q| self.binding(q)).collect()),
            Rule::at_stmt => {
                let t = self.expr(it.next().expect("time"));
                ScenarioStmt::At(t, it.map(|q| self.binding(q)).collect(), span)
            }
            Rule::mismatch_stmt => ScenarioStmt::Mismatch(
                it.map(|q| {
                    let span = self.span(&q);
                    let mut s = q.kids();
                    let name = self.ident(s.next().expect("scale name"));
                    let factor = self.expr(s.next().expect("scale factor"));
                    Scale { name, factor, span }
                })
                .collect(),
            ),
            Rule::disturbance_stmt => ScenarioStmt::Disturbance(it.map(|q| self.binding(q)).collect()),
            Rule::noise_stmt => ScenarioStmt::Noise(it.map(|q| self.binding(q)).collect()),
            Rule::rate_stmt => {
                let k = it.next().map(|k| k.as_str().to_string()).unwrap_or_default();
                let kind = if k == "plant_rate" { RateKind::Plant } else { RateKind::Control };
                ScenarioStmt::Rate(kind, self.expr(it.next().expect("rate")), span)
            }
            _ => ScenarioStmt::Seed(self.expr(it.next().expect("seed")), span),
        }
    }
}

/// The AST of one top-level item of `source[offset..]`.
pub(super) fn build_item(p: Pair<Rule>, offset: usize, source: &str) -> Item {
    let b = AstBuilder { offset, source };
    let span = b.span(&p);
    match p.as_rule() {
        Rule::const_decl => Item::Const(b.bindings(p)),
        Rule::model => {
            let mut it = p.kids();
            let name = b.ident(it.next().expect("model name"));
            Item::Model(Model { name, stmts: it.map(|q| b.model_stmt(q)).collect(), span })
        }
        Rule::problem => {
            let mut it = p.kids();
            let name = b.ident(it.next().expect("problem name"));
            let model = b.ident(it.next().expect("problem model"));
            Item::Problem(Problem { name, model, stmts: it.map(|q| b.problem_stmt(q)).collect(), span })
        }
        _ => {
            let mut it = p.kids();
            let name = b.ident(it.next().expect("scenario name"));
            let problem = b.ident(it.next().expect("scenario problem"));
            Item::Scenario(Scenario { name, problem, stmts: it.map(|q| b.scenario_stmt(q)).collect(), span })
        }
    }
}
