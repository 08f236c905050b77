//! Regressors for adaptive control: `f = Y · a` with `a` monomials of the `adaptive` parameters.
//!
//! Owns: splitting
//! `f = M(q) q̈_ref + C(q, q̇) q̇_ref + g(q) + D q̇ + K q`
//! (built from a [`ModelDynamics`] and fresh symbols `q̇_ref`, `q̈_ref`) into
//! `f = Y(q, q̇, q̇_ref, q̈_ref; other parameters) · a + f₀`, where the entries of `a` ("base
//! parameters") are monomials `θ₁^k₁ θ₂^k₂ …` of the adaptive parameters `θ` that are *found*
//! from the expressions, not assumed, and `f₀` ([`Regressor::known`]) collects the terms free
//! of every adaptive parameter (e.g. a spring whose gain is not adaptive).
//! Must not: evaluate anything numerically, or assume a parameterization for a kind of joint.
//!
//! # Method
//!
//! Every node of the expression DAG is decomposed, bottom-up in id order (no recursion), into a
//! finite sum `Σ_μ c_μ · μ` of monomials `μ` of `θ` with coefficients `c_μ` free of `θ`:
//!
//! * sums merge, products multiply out (so no global `expand` of the huge continuum closed form
//!   is needed), `select(c, a, b)` with a `θ`-free condition is split per monomial;
//! * powers: `(c μ)^p = c^p μ^p` for any constant `p` (exponents may become rational), and a sum
//!   of several monomials may be raised to a non-negative integer power (≤ 16);
//! * functions (`sin`, `cos`, Stumpff `c_n`, `exp`, …, comparisons) are allowed only when their
//!   arguments decompose into the monomial `1`, i.e. the adaptive parameters **cancel** inside
//!   them (`sin(h · (φ² h⁻²)^½) = sin(φ)`); `|c μ| = |c| μ` and `sign(c μ) = sign c`.
//!
//! The power and `abs` rules hold because physical parameters (masses, lengths, inertias, gains)
//! are positive: the decomposition is exact for `θ > 0`. Anything else — an adaptive parameter
//! left inside a function after cancellation, a negative or fractional power of a sum that
//! involves it, a `select` whose condition depends on it — means `f` is not linear in any
//! monomial of that parameter, and [`RegressorError::NotPolynomial`] names it and where it
//! appears. [`RegressorOptions::frozen`] is the realistic fallback: a listed parameter keeps its
//! polynomial occurrences as monomial factors, but where it appears non-polynomially (inside
//! the kinematics) it is treated as a known constant; `Y` then depends on it (on its nominal or
//! current estimate), which [`Regressor::depends_on_frozen`] records.
//!
//! Columns are ordered by total degree, then by the declaration order of the parameters; names
//! are written like `m*h^2`, `h^-1`, `h^(1/2)`. Columns whose entries are all structurally zero
//! are dropped (a column that is zero only after simplification the CAS does not do would stay). The monomials are *not* reduced to a minimal (identifiable) set: two columns may
//! be linearly dependent over all trajectories.
//!
//! # What is found
//!
//! * **One continuum joint** (adaptive `m`, `h`, `r`): columns `m*h^2`, `m*r^2`, `m*h`.
//!   The disc position scales with `h`, the disc angular velocity depends on `σ = l/h` only, and
//!   `μ dl = m dσ`, so `M = m h² M_A(q) + m r² M_B(q)` and `g = m h G(q)` with `M_A`, `M_B`, `G`
//!   functions of `q` alone: `h` appears inside the Stumpff arguments and the trigonometric
//!   closed form only as `l/h` and `h √(φ²/h²)`, which cancel, so no freezing is needed.
//!   Columns: `M_A q̈_ref + C_A q̇_ref`, `M_B q̈_ref + C_B q̇_ref`, `G` — not the dissertation's
//!   `(m, h², r²)`, in which `f` is not linear (gravity scales with `m h`, the inertia with
//!   `m h²`). With `k_spring`, `k_damp` adaptive, their columns are `q` and `q̇`.
//! * **DH chains** with adaptive link masses `m_i`: one column per mass (named `m[0]`, …), free
//!   of every adaptive parameter, when the centre of mass is a constant and the inertia a
//!   multiple of the mass (`inertia = m l²/12`, a uniform rod): the spatial inertia of a link is
//!   then `m_i` times a constant. A constant inertia (not scaled with the mass) is linear too,
//!   but lands in [`Regressor::known`] (`f = Y a + f₀`, affine); a centre of mass that is itself
//!   adaptive gives products like `m*c^2`. Link lengths in DH rows enter polynomially too
//!   (`a cos θ`), so adaptive lengths give monomials like `m*l^2`, `m*l`. A twist or angle offset
//!   inside `sin`/`cos` is not polynomial and is reported (or frozen).
//! * Adaptive spring/damper gains give the columns `q` (`diag(q)`) and `q̇` (`diag(q̇)`).

use super::ModelDynamics;
use crate::ir::Model;
use ocp_cas::{Context, ExprId, Fn1, Node, Num, Rational, SymId};
use rustc_hash::FxHashMap;
use std::fmt;

/// Options of [`regressor_with`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RegressorOptions {
    /// Adaptive parameters (by printable name) treated as known constants wherever they appear
    /// non-polynomially (e.g. inside the kinematics); their polynomial occurrences still form
    /// monomials.
    pub frozen: Vec<String>,
    /// Append an identity block: one column per joint coordinate for an unknown constant offset
    /// torque (section 7.4.2: unmodelled bellows forces), with parameters `offset[i]`.
    pub offset_torques: bool,
}

/// `f = Y · a + known`, `a = monomials`.
#[derive(Clone, Debug)]
pub struct Regressor {
    /// Adaptive parameter symbols in model order (the variables of the monomials).
    pub params: Vec<SymId>,
    /// Column names, e.g. `m*h^2`.
    pub columns: Vec<String>,
    /// The monomial of each column as an expression of the adaptive parameters.
    pub monomials: Vec<ExprId>,
    /// Exponent of each adaptive parameter (in [`Regressor::params`] order) in each monomial.
    pub exponents: Vec<Vec<Rational>>,
    /// `Y`, `dof × columns`, free of the adaptive parameters (except frozen ones).
    pub y: Vec<Vec<ExprId>>,
    /// `f₀`: the part of `f` free of every adaptive parameter, one per dof.
    pub known: Vec<ExprId>,
    /// `f` itself, one per dof.
    pub f: Vec<ExprId>,
    /// Frozen parameters that `Y` (or `known`) still depends on.
    pub depends_on_frozen: Vec<String>,
}

/// Why a regressor could not be built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RegressorError {
    /// The model has no adaptive parameter.
    NoAdaptiveParameters(String),
    /// A slice passed in has the wrong length.
    Dimension {
        /// What (`"qd_ref"`, `"qdd_ref"`).
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// An adaptive parameter enters `f` other than as a polynomial factor.
    NotPolynomial {
        /// The parameter's name.
        param: String,
        /// Where it appears (`"inside sin"`, …).
        context: String,
    },
    /// A decomposition grew past the monomial budget.
    TooManyMonomials(usize),
    /// A frozen parameter name is not an adaptive parameter of the model.
    UnknownFrozen(String),
}

impl fmt::Display for RegressorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RegressorError::NoAdaptiveParameters(m) => write!(f, "model `{m}` has no `adaptive` parameter"),
            RegressorError::Dimension { what, expected, got } => {
                write!(f, "`{what}` has {got} element(s), expected {expected}")
            }
            RegressorError::NotPolynomial { param, context } => write!(
                f,
                "f is not linear in any monomial of `{param}`: {param} appears {context} (the kinematics); \
                 freeze it in the kinematics with `RegressorOptions::frozen`"
            ),
            RegressorError::TooManyMonomials(n) => write!(f, "regressor decomposition exceeded {n} monomials"),
            RegressorError::UnknownFrozen(p) => write!(f, "`{p}` is not an adaptive parameter of the model"),
        }
    }
}

impl std::error::Error for RegressorError {}

/// Most distinct monomials in one node's decomposition.
const MAX_MONOMIALS: usize = 256;
/// Largest integer power of a multi-monomial sum that is multiplied out.
const MAX_POWER: i64 = 16;

/// Exponents, one per adaptive parameter, as reduced `(numerator, denominator)`.
type Mono = Vec<(i128, i128)>;
/// `Σ c_μ μ`, monomials distinct.
type Poly = Vec<(Mono, ExprId)>;

/// The regressor of `f = M q̈_ref + C q̇_ref + g + D q̇ + K q` in the adaptive parameters of
/// `model`, with nothing frozen. See the [module docs](self).
pub fn regressor(
    ctx: &mut Context,
    model: &Model,
    dynamics: &ModelDynamics,
    qd_ref: &[ExprId],
    qdd_ref: &[ExprId],
) -> Result<Regressor, RegressorError> {
    regressor_with(ctx, model, dynamics, qd_ref, qdd_ref, &RegressorOptions::default())
}

/// [`regressor`] with options.
pub fn regressor_with(
    ctx: &mut Context,
    model: &Model,
    dynamics: &ModelDynamics,
    qd_ref: &[ExprId],
    qdd_ref: &[ExprId],
    options: &RegressorOptions,
) -> Result<Regressor, RegressorError> {
    let n = dynamics.dof;
    for (what, s) in [("qd_ref", qd_ref), ("qdd_ref", qdd_ref)] {
        if s.len() != n {
            return Err(RegressorError::Dimension { what, expected: n, got: s.len() });
        }
    }
    let adaptive: Vec<&crate::ir::Param> = model.params.iter().filter(|p| p.adaptive).collect();
    if adaptive.is_empty() {
        return Err(RegressorError::NoAdaptiveParameters(model.name.clone()));
    }
    for name in &options.frozen {
        if !adaptive.iter().any(|p| &p.var.name == name) {
            return Err(RegressorError::UnknownFrozen(name.clone()));
        }
    }
    let params: Vec<SymId> = adaptive.iter().map(|p| p.var.sym).collect();
    let names: Vec<String> = adaptive.iter().map(|p| p.var.name.clone()).collect();
    let frozen: Vec<bool> = names.iter().map(|nm| options.frozen.contains(nm)).collect();
    let f: Vec<ExprId> = (0..n)
        .map(|i| {
            let m = ctx.dot(&dynamics.mass_matrix[i], qdd_ref);
            let c = ctx.dot(&dynamics.coriolis_matrix[i], qd_ref);
            ctx.add(&[m, c, dynamics.gravity[i], dynamics.damping[i], dynamics.spring[i]])
        })
        .collect();
    let mut dec = Decomposer { params: &params, names: &names, frozen: &frozen, polys: FxHashMap::default() };
    let rows = dec.run(ctx, &f)?;
    let zero_mono: Mono = vec![(0, 1); params.len()];
    let mut monos: Vec<Mono> = Vec::new();
    for row in &rows {
        for (mu, c) in row {
            if *mu != zero_mono && !ctx.is_zero(*c) && !monos.contains(mu) {
                monos.push(mu.clone());
            }
        }
    }
    let degree = |m: &Mono| m.iter().map(|&(a, b)| a as f64 / b as f64).sum::<f64>();
    monos.sort_by(|a, b| {
        degree(a).total_cmp(&degree(b)).then_with(|| {
            // Earlier parameters with higher powers first: m*h^2 before m*r^2.
            let ka: Vec<f64> = a.iter().map(|&(x, y)| -(x as f64) / y as f64).collect();
            let kb: Vec<f64> = b.iter().map(|&(x, y)| -(x as f64) / y as f64).collect();
            ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
        })
    });
    let lookup = |row: &Poly, m: &Mono, ctx: &mut Context| row.iter().find(|(k, _)| k == m).map_or(ctx.zero(), |p| p.1);
    let y: Vec<Vec<ExprId>> = rows.iter().map(|row| monos.iter().map(|m| lookup(row, m, ctx)).collect()).collect();
    let known: Vec<ExprId> = rows.iter().map(|row| lookup(row, &zero_mono, ctx)).collect();
    let monomials: Vec<ExprId> = monos
        .iter()
        .map(|m| {
            let fs: Vec<ExprId> = m
                .iter()
                .zip(&params)
                .map(|(&(a, b), &s)| {
                    let base = ctx.sym(s);
                    let e = ctx.num(rat(a, b));
                    ctx.pow(base, e)
                })
                .collect();
            ctx.mul(&fs)
        })
        .collect();
    let columns = monos.iter().map(|m| mono_name(m, &names)).collect();
    let exponents =
        monos.iter().map(|m| m.iter().map(|&(a, b)| Rational::new(a, b).unwrap_or(Rational::ZERO)).collect()).collect();
    let mut roots: Vec<ExprId> = y.iter().flatten().copied().collect();
    roots.extend(&known);
    let free = ctx.free_symbols(&roots);
    let depends_on_frozen =
        names.iter().zip(&params).filter(|(_, s)| free.contains(s)).map(|(nm, _)| nm.clone()).collect();
    let mut r = Regressor { params, columns, monomials, exponents, y, known, f, depends_on_frozen };
    if options.offset_torques {
        add_offset_block(ctx, &mut r);
    }
    Ok(r)
}

/// Appends the identity block of constant offset torques: parameters `offset[i]`, columns e_i.
fn add_offset_block(ctx: &mut Context, r: &mut Regressor) {
    let dof = r.y.len();
    let (zero, one) = (ctx.zero(), ctx.one());
    let base = r.params.len();
    let offsets: Vec<ExprId> = (0..dof).map(|i| ctx.symbol(&format!("offset[{i}]"))).collect();
    r.params.extend(offsets.iter().map(|&o| ctx.as_sym(o).expect("symbol")));
    for e in &mut r.exponents {
        e.extend(std::iter::repeat_n(Rational::ZERO, dof));
    }
    for (i, &o) in offsets.iter().enumerate() {
        r.columns.push(format!("offset[{i}]"));
        r.monomials.push(o);
        let mut e = vec![Rational::ZERO; base + dof];
        e[base + i] = Rational::ONE;
        r.exponents.push(e);
        for (row, y_row) in r.y.iter_mut().enumerate() {
            y_row.push(if row == i { one } else { zero });
        }
    }
}

fn rat(a: i128, b: i128) -> Num {
    Num::Rat(Rational::new(a, b).unwrap_or(Rational::ZERO))
}

fn mono_name(m: &Mono, names: &[String]) -> String {
    let parts: Vec<String> = m
        .iter()
        .zip(names)
        .filter(|((a, _), _)| *a != 0)
        .map(|(&(a, b), nm)| match (a, b) {
            (1, 1) => nm.clone(),
            (a, 1) => format!("{nm}^{a}"),
            (a, b) => format!("{nm}^({a}/{b})"),
        })
        .collect();
    if parts.is_empty() {
        "1".into()
    } else {
        parts.join("*")
    }
}

fn mono_add(a: &Mono, b: &Mono) -> Option<Mono> {
    a.iter()
        .zip(b)
        .map(|(&(p, q), &(r, s))| {
            let x = Rational::new(p, q)?.checked_add(Rational::new(r, s)?)?;
            Some((x.numer(), x.denom()))
        })
        .collect()
}

fn mono_scale(a: &Mono, e: Rational) -> Option<Mono> {
    a.iter()
        .map(|&(p, q)| {
            let x = Rational::new(p, q)?.checked_mul(e)?;
            Some((x.numer(), x.denom()))
        })
        .collect()
}

struct Decomposer<'a> {
    params: &'a [SymId],
    names: &'a [String],
    frozen: &'a [bool],
    polys: FxHashMap<ExprId, Poly>,
}

impl Decomposer<'_> {
    fn zero_mono(&self) -> Mono {
        vec![(0, 1); self.params.len()]
    }

    fn constant(&self, c: ExprId) -> Poly {
        vec![(self.zero_mono(), c)]
    }

    /// The θ-free value of `id` when its decomposition is the single monomial 1.
    fn as_constant(&self, ctx: &mut Context, id: ExprId) -> Option<ExprId> {
        let p = &self.polys[&id];
        let z = self.zero_mono();
        match p.as_slice() {
            [] => Some(ctx.zero()),
            [(m, c)] if *m == z => Some(*c),
            _ => None,
        }
    }

    fn run(&mut self, ctx: &mut Context, roots: &[ExprId]) -> Result<Vec<Poly>, RegressorError> {
        let order = ctx.reachable(roots);
        let len = order.last().map_or(0, |l| l.index() + 1);
        // Bit k: depends on adaptive parameter k.
        let mut dep = vec![0u128; len];
        for &id in &order {
            let node = ctx.node(id);
            dep[id.index()] = match node {
                Node::Sym(s) => self.params.iter().position(|p| p == s).map_or(0, |k| 1u128 << k.min(127)),
                _ => {
                    let mut d = 0;
                    node.for_each_child(|c| d |= dep[c.index()]);
                    d
                }
            };
        }
        for &id in &order {
            let poly = if dep[id.index()] == 0 { self.constant(id) } else { self.node_poly(ctx, id)? };
            if poly.len() > MAX_MONOMIALS {
                return Err(RegressorError::TooManyMonomials(MAX_MONOMIALS));
            }
            self.polys.insert(id, poly);
        }
        Ok(roots.iter().map(|r| self.polys[r].clone()).collect())
    }

    /// Parameters (names) whose monomial exponents are non-zero in `id`'s decomposition.
    fn offending(&self, ids: &[ExprId]) -> Vec<usize> {
        let mut out = Vec::new();
        for id in ids {
            for (m, _) in &self.polys[id] {
                for (k, &(a, _)) in m.iter().enumerate() {
                    if a != 0 && !out.contains(&k) {
                        out.push(k);
                    }
                }
            }
        }
        out
    }

    /// `id` cannot be decomposed: freeze it when every offending parameter is frozen.
    fn not_polynomial(&self, id: ExprId, kids: &[ExprId], what: &str) -> Result<Poly, RegressorError> {
        let bad = self.offending(kids);
        match bad.iter().find(|&&k| !self.frozen[k]) {
            Some(&k) => Err(RegressorError::NotPolynomial { param: self.names[k].clone(), context: what.into() }),
            None => Ok(self.constant(id)),
        }
    }

    fn mul_polys(&self, ctx: &mut Context, a: &Poly, b: &Poly) -> Result<Poly, RegressorError> {
        let mut out: Vec<(Mono, Vec<ExprId>)> = Vec::new();
        for (ma, ca) in a {
            for (mb, cb) in b {
                let m = mono_add(ma, mb).ok_or(RegressorError::TooManyMonomials(MAX_MONOMIALS))?;
                let c = ctx.mul2(*ca, *cb);
                match out.iter_mut().find(|(k, _)| *k == m) {
                    Some((_, v)) => v.push(c),
                    None => out.push((m, vec![c])),
                }
            }
            if out.len() > MAX_MONOMIALS {
                return Err(RegressorError::TooManyMonomials(MAX_MONOMIALS));
            }
        }
        Ok(finish(ctx, out))
    }

    fn node_poly(&mut self, ctx: &mut Context, id: ExprId) -> Result<Poly, RegressorError> {
        let node = ctx.node(id).clone();
        match node {
            Node::Num(_) => Ok(self.constant(id)),
            Node::Sym(s) => match self.params.iter().position(|&p| p == s) {
                Some(k) => {
                    let mut m = self.zero_mono();
                    m[k] = (1, 1);
                    Ok(vec![(m, ctx.one())])
                }
                None => Ok(self.constant(id)),
            },
            Node::Add(xs) => {
                let mut out: Vec<(Mono, Vec<ExprId>)> = Vec::new();
                for x in xs.iter() {
                    for (m, c) in &self.polys[x] {
                        match out.iter_mut().find(|(k, _)| k == m) {
                            Some((_, v)) => v.push(*c),
                            None => out.push((m.clone(), vec![*c])),
                        }
                    }
                }
                Ok(finish(ctx, out))
            }
            Node::Mul(xs) => {
                let mut acc = self.constant(ctx.one());
                for x in xs.iter() {
                    let p = self.polys[x].clone();
                    acc = self.mul_polys(ctx, &acc, &p)?;
                }
                Ok(acc)
            }
            Node::Pow(b, e) => {
                let Some(ec) = self.as_constant(ctx, e) else {
                    return self.not_polynomial(id, &[e], "in an exponent");
                };
                let base = self.polys[&b].clone();
                let exact = ctx.as_num(ec).and_then(|n| n.as_rational());
                match (base.as_slice(), exact) {
                    ([], _) => {
                        let z = ctx.zero();
                        let v = ctx.pow(z, ec);
                        Ok(self.constant(v))
                    }
                    ([(m, c)], Some(r)) => match mono_scale(m, r) {
                        Some(m2) => {
                            let c2 = ctx.pow(*c, ec);
                            Ok(vec![(m2, c2)])
                        }
                        None => Err(RegressorError::TooManyMonomials(MAX_MONOMIALS)),
                    },
                    (_, Some(r)) if r.is_integer() && (0..=MAX_POWER).contains(&r.as_i64().unwrap_or(-1)) => {
                        let k = r.as_i64().unwrap_or(0);
                        let mut acc = self.constant(ctx.one());
                        for _ in 0..k {
                            acc = self.mul_polys(ctx, &acc, &base)?;
                        }
                        Ok(acc)
                    }
                    _ => self.not_polynomial(id, &[b], "in the base of a negative, fractional or symbolic power"),
                }
            }
            Node::Fn1(Fn1::Abs, a) | Node::Fn1(Fn1::Sign, a) => {
                let p = self.polys[&a].clone();
                let is_abs = matches!(node, Node::Fn1(Fn1::Abs, _));
                match p.as_slice() {
                    [(m, c)] => {
                        let c2 = if is_abs { ctx.abs(*c) } else { ctx.sign(*c) };
                        let m2 = if is_abs { m.clone() } else { self.zero_mono() };
                        Ok(vec![(m2, c2)])
                    }
                    [] => Ok(Vec::new()),
                    _ => self.not_polynomial(id, &[a], if is_abs { "inside abs" } else { "inside sign" }),
                }
            }
            Node::Select(c, a, b) => {
                let Some(cc) = self.as_constant(ctx, c) else {
                    return self.not_polynomial(id, &[c], "in the condition of a select");
                };
                let (pa, pb) = (self.polys[&a].clone(), self.polys[&b].clone());
                let mut monos: Vec<Mono> = pa.iter().map(|p| p.0.clone()).collect();
                for (m, _) in &pb {
                    if !monos.contains(m) {
                        monos.push(m.clone());
                    }
                }
                let zero = ctx.zero();
                Ok(monos
                    .into_iter()
                    .map(|m| {
                        let x = pa.iter().find(|p| p.0 == m).map_or(zero, |p| p.1);
                        let y = pb.iter().find(|p| p.0 == m).map_or(zero, |p| p.1);
                        let s = ctx.select(cc, x, y);
                        (m, s)
                    })
                    .collect())
            }
            _ => {
                // Functions and comparisons: the parameters must cancel in every argument.
                let mut kids = Vec::new();
                node.for_each_child(|k| kids.push(k));
                let mut consts = Vec::with_capacity(kids.len());
                for &k in &kids {
                    match self.as_constant(ctx, k) {
                        Some(c) => consts.push(c),
                        None => {
                            let what = match &node {
                                Node::Fn1(f, _) => format!("inside {}", f.name()),
                                Node::Fn2(f, ..) => format!("inside {}", f.name()),
                                Node::Stumpff(n, _) => format!("inside the Stumpff function c_{n}"),
                                _ => "inside a comparison".to_string(),
                            };
                            return self.not_polynomial(id, &kids, &what);
                        }
                    }
                }
                let r = ctx.rebuild(id, &consts);
                Ok(self.constant(r))
            }
        }
    }
}

/// Sums the coefficient lists and drops structurally zero coefficients.
fn finish(ctx: &mut Context, out: Vec<(Mono, Vec<ExprId>)>) -> Poly {
    out.into_iter()
        .filter_map(|(m, cs)| {
            let c = ctx.add(&cs);
            (!ctx.is_zero(c)).then_some((m, c))
        })
        .collect()
}
