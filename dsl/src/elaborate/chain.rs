//! `chain` blocks: the kinematic chain's elements (DH rows of revolute, prismatic and fixed
//! joints, continuum joints, rigid links) with their properties checked and their bodies
//! completed (default centre of mass and inertia).

use super::scope::Elab;
use super::value::Value;
use crate::ast::{self, ChainItem, ElemKind, Span};
use crate::diag::{join_or, Diagnostic};
use crate::ir;
use crate::keywords;
use ocp_cas::ExprId;

impl<'a> Elab<'a> {
    /// The elements of a `chain` block (loops unrolled), its convention and its number of
    /// coordinates; `None` after an error in it or when it has no joint.
    pub(super) fn chain(&mut self, chain: &'a ast::Chain) -> Option<(ir::DhConvention, Vec<ir::Element>, usize)> {
        let convention = match chain.convention.as_ref().map(|c| c.0.as_str()) {
            Some("modified") => ir::DhConvention::Modified,
            _ => ir::DhConvention::Standard,
        };
        let mut elements = Vec::new();
        let errors_before = self.diags.iter().filter(|d| d.is_error()).count();
        for item in &chain.items {
            self.chain_item(item, &[], &mut elements);
        }
        if self.diags.iter().filter(|d| d.is_error()).count() > errors_before {
            return None;
        }
        let dof: usize = elements.iter().map(ir::Element::dof).sum();
        if dof == 0 {
            self.error(
                Diagnostic::error("the chain has no joint", chain.span, "no degrees of freedom")
                    .with_help(format!("add {} elements", join_or(&keywords::elem_kind_words(true)))),
            );
            return None;
        }
        Some((convention, elements, dof))
    }

    fn chain_item(&mut self, item: &'a ChainItem, loops: &[(&'a ast::Ident, f64)], out: &mut Vec<ir::Element>) {
        match item {
            ChainItem::Elem(e) => {
                if let Some(el) = self.with_loop_vars(loops, &[], |s| s.chain_elem(e)) {
                    out.push(el);
                }
            }
            ChainItem::For(f) => {
                let Some(range) = self.with_loop_vars(loops, &[], |s| s.loop_range(&f.lo, &f.hi, f.inclusive)) else {
                    return;
                };
                for i in range {
                    let mut inner = loops.to_vec();
                    inner.push((&f.var, i as f64));
                    for it in &f.body {
                        self.chain_item(it, &inner, out);
                    }
                }
            }
        }
    }

    fn chain_elem(&mut self, e: &'a ast::ChainElem) -> Option<ir::Element> {
        let (what, keys, required): (&str, &[&str], &[&str]) = match e.kind {
            ElemKind::Revolute | ElemKind::Prismatic | ElemKind::Fixed => {
                ("a DH joint", &["a", "alpha", "d", "theta", "mass", "com", "inertia", "damping", "spring"], &[])
            }
            ElemKind::Continuum => (
                "a continuum joint",
                &["height", "radius", "mass", "spring", "damping", "quadrature"],
                &["height", "radius", "mass"],
            ),
            ElemKind::Rigid => ("a rigid link", &["length", "mass", "radius", "com", "inertia"], &["length"]),
        };
        let props = self.props(&e.props, keys, what)?;
        for r in required {
            if !props.contains_key(*r) {
                self.error(
                    Diagnostic::error(format!("{what} needs `{r}`"), e.span, format!("`{r}` is missing"))
                        .with_help(format!("add `{r} = …` to the braces")),
                );
                return None;
            }
        }
        let name = e.name.as_ref().map(|n| n.name.clone());
        let zero = self.ctx.zero();
        let scalar = |el: &mut Self, key: &str, min: Bound| -> Option<ExprId> {
            match props.get(key) {
                None => Some(el.ctx.zero()),
                Some((v, span)) => el.checked_scalar(v.clone(), *span, key, min),
            }
        };
        let mass =
            scalar(self, "mass", if e.kind == ElemKind::Continuum { Bound::Positive } else { Bound::NonNegative })?;
        let damping = scalar(self, "damping", Bound::WarnNegative)?;
        let spring = scalar(self, "spring", Bound::WarnNegative)?;
        match e.kind {
            ElemKind::Continuum => {
                let height = scalar(self, "height", Bound::Positive)?;
                let radius = scalar(self, "radius", Bound::Positive)?;
                let quadrature = match props.get("quadrature") {
                    None => None,
                    Some((v, span)) => match v.numbers(&self.ctx).as_deref() {
                        Some([n]) if n.fract() == 0.0 && (1.0..=256.0).contains(n) => Some(*n as usize),
                        _ => {
                            self.error(
                                Diagnostic::error(
                                    "`quadrature` must be a constant integer from 1 to 256",
                                    *span,
                                    "bad node count",
                                )
                                .with_help(
                                    "the number of Gauss–Legendre nodes along the spine, e.g. `quadrature = 16`",
                                ),
                            );
                            return None;
                        }
                    },
                };
                Some(ir::Element::Continuum { name, height, radius, mass, spring, damping, quadrature })
            }
            ElemKind::Rigid => {
                let length = scalar(self, "length", Bound::NonNegative)?;
                let radius = scalar(self, "radius", Bound::NonNegative)?;
                let com = match props.get("com") {
                    Some((v, s)) => self.vec3(v.clone(), *s, "com")?,
                    None => {
                        let half = self.ctx.rational(1, 2);
                        [zero, zero, self.ctx.mul2(half, length)]
                    }
                };
                let inertia = match props.get("inertia") {
                    Some((v, s)) => self.inertia(v.clone(), *s)?,
                    None => {
                        // Uniform solid cylinder about its centre, axis along z.
                        let r2 = self.ctx.powi(radius, 2);
                        let l2 = self.ctx.powi(length, 2);
                        let three = self.ctx.int(3);
                        let t = self.ctx.mul2(three, r2);
                        let s = self.ctx.add2(t, l2);
                        let twelfth = self.ctx.rational(1, 12);
                        let ixx = self.ctx.mul(&[twelfth, mass, s]);
                        let half = self.ctx.rational(1, 2);
                        let izz = self.ctx.mul(&[half, mass, r2]);
                        [ixx, zero, zero, zero, ixx, zero, zero, zero, izz]
                    }
                };
                Some(ir::Element::Rigid { name, length, body: ir::Body { mass, com, inertia } })
            }
            kind => {
                let row = ir::DhRow {
                    a: scalar(self, "a", Bound::Any)?,
                    alpha: scalar(self, "alpha", Bound::Any)?,
                    d: scalar(self, "d", Bound::Any)?,
                    theta: scalar(self, "theta", Bound::Any)?,
                };
                let com = match props.get("com") {
                    Some((v, s)) => self.vec3(v.clone(), *s, "com")?,
                    None => [zero; 3],
                };
                let inertia = match props.get("inertia") {
                    Some((v, s)) => self.inertia(v.clone(), *s)?,
                    None => [zero; 9],
                };
                let kind = match kind {
                    ElemKind::Prismatic => ir::JointKind::Prismatic,
                    ElemKind::Fixed => ir::JointKind::Fixed,
                    _ => ir::JointKind::Revolute,
                };
                Some(ir::Element::Dh { name, kind, row, body: ir::Body { mass, com, inertia }, damping, spring })
            }
        }
    }

    fn checked_scalar(&mut self, v: Value, span: Span, key: &str, min: Bound) -> Option<ExprId> {
        let Some(x) = v.scalar() else {
            self.error(Diagnostic::error(
                format!("`{key}` must be a scalar, found {}", v.shape()),
                span,
                "not a scalar",
            ));
            return None;
        };
        let at = self.value_at_defaults(x);
        let bad = match min {
            Bound::Any => None,
            Bound::Positive if !(at > 0.0) => Some("must be positive"),
            Bound::NonNegative if !(at >= 0.0) => Some("must not be negative"),
            Bound::WarnNegative if at < 0.0 => {
                self.error(
                    Diagnostic::warning(format!("`{key}` is negative ({at})"), span, "negative value")
                        .with_help("a negative damping or stiffness feeds energy into the system"),
                );
                None
            }
            _ => None,
        };
        if let Some(msg) = bad {
            self.error(Diagnostic::error(format!("`{key}` {msg}, found {at}"), span, msg.to_string()));
            return None;
        }
        Some(x)
    }

    fn vec3(&mut self, v: Value, span: Span, key: &str) -> Option<[ExprId; 3]> {
        match v {
            Value::Vector(x) if x.len() == 3 => Some([x[0], x[1], x[2]]),
            other => {
                self.error(Diagnostic::error(
                    format!("`{key}` must be a vector of length 3, found {}", other.shape()),
                    span,
                    "wrong shape",
                ));
                None
            }
        }
    }

    /// An inertia tensor from `[Ixx, Iyy, Izz]`, `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]` or a 3×3 matrix.
    fn inertia(&mut self, v: Value, span: Span) -> Option<[ExprId; 9]> {
        let z = self.ctx.zero();
        let t = match &v {
            Value::Vector(x) if x.len() == 3 => [x[0], z, z, z, x[1], z, z, z, x[2]],
            Value::Vector(x) if x.len() == 6 => [x[0], x[3], x[4], x[3], x[1], x[5], x[4], x[5], x[2]],
            Value::Matrix { rows: 3, cols: 3, data } => {
                let mut a = [z; 9];
                a.copy_from_slice(data);
                a
            }
            other => {
                self.error(
                    Diagnostic::error(
                        format!("`inertia` must have 3, 6 or 3×3 entries, found {}", other.shape()),
                        span,
                        "wrong shape",
                    )
                    .with_help(
                        "[Ixx, Iyy, Izz], [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] or a 3×3 matrix about the centre of mass",
                    ),
                );
                return None;
            }
        };
        let (ixx, iyy, izz) =
            (self.value_at_defaults(t[0]), self.value_at_defaults(t[4]), self.value_at_defaults(t[8]));
        let tol = 1e-12 * (ixx.abs() + iyy.abs() + izz.abs());
        if ixx < 0.0
            || iyy < 0.0
            || izz < 0.0
            || ixx + iyy + tol < izz
            || ixx + izz + tol < iyy
            || iyy + izz + tol < ixx
        {
            self.error(
                Diagnostic::warning(
                    format!("inertia diagonal ({ixx}, {iyy}, {izz}) is not physically consistent"),
                    span,
                    "violates Ixx + Iyy ≥ Izz (and permutations) or is negative",
                )
                .with_help("some published data sets (e.g. the Puma 560) have such values; check the source"),
            );
        }
        Some(t)
    }
}

/// Lower bounds checked for a property.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Bound {
    Any,
    Positive,
    NonNegative,
    WarnNegative,
}
