//! Helpers of the rigid-chain tests (`tests/rigid_*.rs`): the robots of the workspace's shared
//! fixtures (`tests/fixtures/robots/`) with their equations of motion compiled to Tapes, the
//! Pinocchio references in `shared/refs/*.json`, small dense linear algebra, a deterministic
//! random generator, and an independent numeric path written from the JSON descriptions (not
//! from the `.ocp` files): forward kinematics by 4×4 products of elementary DH transforms, M from
//! geometric Jacobians (Σ m Jᵥᵀ Jᵥ + J_ωᵀ R I Rᵀ J_ω), g = −Σ m Jᵥᵀ gravity,
//! C q̇ = Ṁ q̇ − ½ ∇_q(q̇ᵀ M q̇) by central differences, and the potential energy from the
//! centres of mass.
//!
//! The reference files live outside the workspace, in `../shared/refs` (override with
//! `OCP_REFS_DIR`); the tests fail, with that path in the message, when they are missing.

#![allow(dead_code)] // each test file uses a part of these
#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use ocp_cas::{Context, ExprId, SymId, Tape, TapeWorkspace};
use ocp_dsl::ir::{Dynamics, Mechanism};
use ocp_dsl::mechanics::{rigid_dynamics, RigidDynamics};
use rustc_hash::FxHashMap;
use serde_json::Value;
use std::path::PathBuf;

// ------------------------------------------------------------------------------------------------
// Loading models and references
// ------------------------------------------------------------------------------------------------

pub fn refs_dir() -> PathBuf {
    match std::env::var_os("OCP_REFS_DIR") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/refs"),
    }
}

pub fn reference(file: &str) -> Value {
    let path = refs_dir().join(file);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reference file {} is missing ({e}); set OCP_REFS_DIR", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

pub fn robot_source(name: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/robots").join(format!("{name}.ocp"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// An elaborated chain with its equations of motion, parameters replaced by their defaults.
pub struct Robot {
    pub ctx: Context,
    pub mech: Mechanism,
    pub n: usize,
    pub q: Vec<SymId>,
    pub qd: Vec<SymId>,
    pub dynamics: RigidDynamics,
    pub params: FxHashMap<ExprId, ExprId>,
}

impl Robot {
    pub fn load(name: &str) -> Robot {
        Robot::from_source(name, &robot_source(name))
    }

    pub fn from_source(name: &str, src: &str) -> Robot {
        let checked = ocp_dsl::check_source(src);
        let Some(program) = checked.program else {
            panic!(
                "{name} does not check:\n{}",
                ocp_dsl::diag::render(&format!("{name}.ocp"), src, &checked.diagnostics)
            )
        };
        let model = program.models[0].clone();
        let Dynamics::Mechanical(mech) = &model.dynamics else { panic!("{name} is not a mechanical model") };
        let mech = (**mech).clone();
        let mut ctx = program.ctx;
        let syms = |g: &str| -> Vec<SymId> {
            let group = model.states.group(g).unwrap_or_else(|| panic!("{name}: no state group {g}"));
            group.range().map(|i| model.states.vars[i].sym).collect()
        };
        let (q, qd) = (syms("q"), syms("qd"));
        let n = q.len();
        let qe: Vec<ExprId> = q.iter().map(|&s| ctx.sym(s)).collect();
        let qde: Vec<ExprId> = qd.iter().map(|&s| ctx.sym(s)).collect();
        let raw = rigid_dynamics(&mut ctx, &mech, &qe, &qde, None).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut params = FxHashMap::default();
        for p in &model.params {
            let s = ctx.sym(p.var.sym);
            let v = ctx.float(p.default);
            params.insert(s, v);
        }
        let mut r = Robot { ctx, mech, n, q, qd, dynamics: raw.clone(), params };
        let subst = |r: &mut Robot, v: &[ExprId]| r.fixed(v);
        let mm: Vec<Vec<ExprId>> = raw.mass_matrix.iter().map(|row| subst(&mut r, row)).collect();
        r.dynamics = RigidDynamics {
            dof: n,
            mass_matrix: mm,
            coriolis: subst(&mut r, &raw.coriolis),
            gravity: subst(&mut r, &raw.gravity),
            bias: subst(&mut r, &raw.bias),
            damping: subst(&mut r, &raw.damping),
            spring: subst(&mut r, &raw.spring),
            inverse_dynamics: None,
        };
        r
    }

    /// `roots` with the parameters replaced by their defaults.
    pub fn fixed(&mut self, roots: &[ExprId]) -> Vec<ExprId> {
        self.ctx.substitute_many(roots, &self.params)
    }

    pub fn inputs(&self) -> Vec<SymId> {
        self.q.iter().chain(&self.qd).copied().collect()
    }

    pub fn compile(&self, outputs: &[ExprId]) -> Compiled {
        Compiled::new(&self.ctx, outputs, &self.inputs())
    }

    pub fn qe(&mut self) -> Vec<ExprId> {
        let q = self.q.clone();
        q.iter().map(|&s| self.ctx.sym(s)).collect()
    }

    pub fn qde(&mut self) -> Vec<ExprId> {
        let qd = self.qd.clone();
        qd.iter().map(|&s| self.ctx.sym(s)).collect()
    }
}

/// A Tape with its workspace and output buffer.
pub struct Compiled {
    pub tape: Tape,
    pub ws: TapeWorkspace,
    pub out: Vec<f64>,
}

impl Compiled {
    pub fn new(ctx: &Context, outputs: &[ExprId], inputs: &[SymId]) -> Compiled {
        let tape = Tape::compile(ctx, outputs, inputs).expect("compiles");
        let ws = tape.workspace();
        Compiled { out: vec![0.0; tape.n_outputs()], tape, ws }
    }

    pub fn at(&mut self, q: &[f64], qd: &[f64]) -> Vec<f64> {
        let x: Vec<f64> = q.iter().chain(qd).copied().collect();
        self.tape.eval(&x, &mut self.out, &mut self.ws).expect("evaluates");
        self.out.clone()
    }
}

/// The tapes of M, C q̇, g and b q̇ of a robot.
pub struct Eom {
    pub m: Compiled,
    pub cqd: Compiled,
    pub g: Compiled,
    pub bqd: Compiled,
    pub n: usize,
}

impl Eom {
    pub fn new(r: &Robot) -> Eom {
        let d = &r.dynamics;
        Eom {
            m: r.compile(&d.mass_matrix_flat()),
            cqd: r.compile(&d.coriolis),
            g: r.compile(&d.gravity),
            bqd: r.compile(&d.damping),
            n: r.n,
        }
    }

    /// q̈ = M⁻¹(τ − C q̇ − g − b q̇), with or without damping.
    pub fn qdd(&mut self, q: &[f64], qd: &[f64], tau: &[f64], damped: bool) -> Vec<f64> {
        let m = self.m.at(q, qd);
        let c = self.cqd.at(q, qd);
        let g = self.g.at(q, qd);
        let b = if damped { self.bqd.at(q, qd) } else { vec![0.0; self.n] };
        let rhs: Vec<f64> = (0..self.n).map(|i| tau[i] - c[i] - g[i] - b[i]).collect();
        solve(&m, &rhs, self.n).expect("M is invertible")
    }
}

// ------------------------------------------------------------------------------------------------
// Small dense linear algebra and a deterministic random generator
// ------------------------------------------------------------------------------------------------

/// Gaussian elimination with partial pivoting; `a` row-major n×n.
pub fn solve(a: &[f64], b: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut m: Vec<Vec<f64>> = (0..n).map(|i| a[i * n..(i + 1) * n].to_vec()).collect();
    let mut x = b.to_vec();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))?;
        if m[p][c] == 0.0 || !m[p][c].is_finite() {
            return None;
        }
        m.swap(c, p);
        x.swap(c, p);
        for r in c + 1..n {
            let f = m[r][c] / m[c][c];
            for k in c..n {
                m[r][k] -= f * m[c][k];
            }
            x[r] -= f * x[c];
        }
    }
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|k| m[c][k] * x[k]).sum();
        x[c] = (x[c] - s) / m[c][c];
    }
    Some(x)
}

/// Lower Cholesky factor of a symmetric matrix, `None` unless positive definite.
pub fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                let d = a[i * n + i] - s;
                if !(d > 0.0) {
                    return None;
                }
                l[i * n + i] = d.sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    Some(l)
}

pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }

    pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

pub fn rel(x: f64, r: f64) -> f64 {
    (x - r).abs() / (1.0 + r.abs())
}

pub fn max_rel(x: &[f64], r: &[f64]) -> f64 {
    assert_eq!(x.len(), r.len());
    x.iter().zip(r).map(|(&a, &b)| rel(a, b)).fold(0.0, f64::max)
}

pub fn nums(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(xs) => xs.iter().flat_map(nums).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        other => panic!("not a number or array: {other}"),
    }
}

// ------------------------------------------------------------------------------------------------
// The independent numeric path: DH kinematics from the JSON description, Jacobian form of M and g
// ------------------------------------------------------------------------------------------------

#[derive(Clone, Copy, PartialEq, Debug)]
pub enum Kind {
    Revolute,
    Prismatic,
    Fixed,
}

#[derive(Clone, Debug)]
pub struct DescLink {
    pub kind: Kind,
    pub a: f64,
    pub alpha: f64,
    pub d: f64,
    pub theta: f64,
    pub mass: f64,
    pub com: [f64; 3],
    pub inertia: [[f64; 3]; 3],
    pub damping: f64,
    pub spring: f64,
}

#[derive(Clone, Debug)]
pub struct Desc {
    pub standard: bool,
    pub gravity: [f64; 3],
    pub links: Vec<DescLink>,
}

pub type T4 = [[f64; 4]; 4];

pub fn arr3(v: &Value) -> [f64; 3] {
    let x = nums(v);
    [x[0], x[1], x[2]]
}

impl Desc {
    pub fn from_json(v: &Value) -> Desc {
        let d = &v["description"];
        let links = d["links"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| {
                let kind = match l["joint"].as_str().unwrap() {
                    "revolute" => Kind::Revolute,
                    "prismatic" => Kind::Prismatic,
                    "fixed" => Kind::Fixed,
                    k => panic!("joint kind {k}"),
                };
                assert_eq!(l["armature"].as_f64().unwrap_or(0.0), 0.0, "armature is not modelled");
                let i = nums(&l["inertia_com"]);
                DescLink {
                    kind,
                    a: l["a"].as_f64().unwrap(),
                    alpha: l["alpha"].as_f64().unwrap(),
                    d: l["d"].as_f64().unwrap(),
                    theta: l["theta_offset"].as_f64().unwrap(),
                    mass: l["mass"].as_f64().unwrap(),
                    com: arr3(&l["com"]),
                    inertia: [[i[0], i[1], i[2]], [i[3], i[4], i[5]], [i[6], i[7], i[8]]],
                    damping: l["damping"].as_f64().unwrap(),
                    spring: 0.0,
                }
            })
            .collect();
        Desc { standard: d["convention"].as_str().unwrap() == "standard", gravity: arr3(&d["gravity"]), links }
    }

    pub fn dof(&self) -> usize {
        self.links.iter().filter(|l| l.kind != Kind::Fixed).count()
    }

    /// The chain as `.ocp` text.
    pub fn to_ocp(&self, name: &str) -> String {
        let mut s = format!(
            "model {name} {{\n  input tau[{}]\n  gravity [{:?}, {:?}, {:?}]\n  chain {} {{\n",
            self.dof(),
            self.gravity[0],
            self.gravity[1],
            self.gravity[2],
            if self.standard { "standard" } else { "modified" }
        );
        for l in &self.links {
            let kind = match l.kind {
                Kind::Revolute => "revolute",
                Kind::Prismatic => "prismatic",
                Kind::Fixed => "fixed",
            };
            let i = &l.inertia;
            s += &format!(
                "    {kind} {{ a = {:?}, alpha = {:?}, d = {:?}, theta = {:?}, mass = {:?}, com = [{:?}, {:?}, {:?}], \
                 inertia = [{:?}, {:?}, {:?}; {:?}, {:?}, {:?}; {:?}, {:?}, {:?}], damping = {:?}, spring = {:?} }}\n",
                l.a,
                l.alpha,
                l.d,
                l.theta,
                l.mass,
                l.com[0],
                l.com[1],
                l.com[2],
                i[0][0],
                i[0][1],
                i[0][2],
                i[1][0],
                i[1][1],
                i[1][2],
                i[2][0],
                i[2][1],
                i[2][2],
                l.damping,
                l.spring
            );
        }
        s + "  }\n  actuator torque(tau)\n}\n"
    }

    /// Link frames {0} (the base), {1}, …, {N} in base coordinates.
    pub fn frames(&self, q: &[f64]) -> Vec<T4> {
        let mut out = vec![identity()];
        let mut j = 0;
        for l in &self.links {
            let (theta, d) = match l.kind {
                Kind::Revolute => (l.theta + q[j], l.d),
                Kind::Prismatic => (l.theta, l.d + q[j]),
                Kind::Fixed => (l.theta, l.d),
            };
            if l.kind != Kind::Fixed {
                j += 1;
            }
            let t = if self.standard {
                mul4(&mul4(&mul4(&rz(theta), &tz(d)), &tx(l.a)), &rx(l.alpha))
            } else {
                mul4(&mul4(&mul4(&rx(l.alpha), &tx(l.a)), &rz(theta)), &tz(d))
            };
            let last = *out.last().unwrap();
            out.push(mul4(&last, &t));
        }
        out
    }

    /// Per body: mass, COM in the base frame, inertia about the COM in the base frame, and the
    /// linear and angular Jacobians of the body (3 × n each, row-major).
    #[allow(clippy::type_complexity)]
    pub fn bodies(&self, q: &[f64]) -> Vec<(f64, [f64; 3], [[f64; 3]; 3], Vec<f64>, Vec<f64>)> {
        let n = self.dof();
        let fr = self.frames(q);
        // Joint axes (direction, point) in base coordinates, and the element each belongs to.
        let mut axes = Vec::new();
        for (k, l) in self.links.iter().enumerate() {
            if l.kind == Kind::Fixed {
                continue;
            }
            let f = if self.standard { &fr[k] } else { &fr[k + 1] };
            axes.push((k, l.kind, [f[0][2], f[1][2], f[2][2]], [f[0][3], f[1][3], f[2][3]]));
        }
        let mut out = Vec::new();
        for (k, l) in self.links.iter().enumerate() {
            let f = &fr[k + 1];
            let mut c = [f[0][3], f[1][3], f[2][3]];
            for (r, cr) in c.iter_mut().enumerate() {
                *cr += (0..3).map(|s| f[r][s] * l.com[s]).sum::<f64>();
            }
            let mut iw = [[0.0; 3]; 3];
            for (r, row) in iw.iter_mut().enumerate() {
                for (s, x) in row.iter_mut().enumerate() {
                    *x = (0..3)
                        .flat_map(|u| (0..3).map(move |v| (u, v)))
                        .map(|(u, v)| f[r][u] * l.inertia[u][v] * f[s][v])
                        .sum();
                }
            }
            let mut jv = vec![0.0; 3 * n];
            let mut jw = vec![0.0; 3 * n];
            for (j, &(owner, kind, z, o)) in axes.iter().enumerate() {
                if owner > k {
                    break;
                }
                match kind {
                    Kind::Revolute => {
                        let rr = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
                        let v = cross(&z, &rr);
                        for r in 0..3 {
                            jv[r * n + j] = v[r];
                            jw[r * n + j] = z[r];
                        }
                    }
                    _ => {
                        for r in 0..3 {
                            jv[r * n + j] = z[r];
                        }
                    }
                }
            }
            out.push((l.mass, c, iw, jv, jw));
        }
        out
    }

    pub fn mass_matrix(&self, q: &[f64]) -> Vec<f64> {
        let n = self.dof();
        let mut m = vec![0.0; n * n];
        for (mass, _, iw, jv, jw) in self.bodies(q) {
            for a in 0..n {
                for b in 0..n {
                    let mut x = 0.0;
                    for r in 0..3 {
                        x += mass * jv[r * n + a] * jv[r * n + b];
                        for s in 0..3 {
                            x += jw[r * n + a] * iw[r][s] * jw[s * n + b];
                        }
                    }
                    m[a * n + b] += x;
                }
            }
        }
        m
    }

    pub fn gravity_torque(&self, q: &[f64]) -> Vec<f64> {
        let n = self.dof();
        let mut g = vec![0.0; n];
        for (mass, _, _, jv, _) in self.bodies(q) {
            for (j, gj) in g.iter_mut().enumerate() {
                *gj -= mass * (0..3).map(|r| jv[r * n + j] * self.gravity[r]).sum::<f64>();
            }
        }
        g
    }

    pub fn potential(&self, q: &[f64]) -> f64 {
        self.bodies(q).iter().map(|(m, c, ..)| -m * (0..3).map(|r| self.gravity[r] * c[r]).sum::<f64>()).sum()
    }

    /// C q̇ = Ṁ q̇ − ½ ∇_q (q̇ᵀ M q̇), by central differences of the Jacobian-form M.
    pub fn coriolis_fd(&self, q: &[f64], qd: &[f64]) -> Vec<f64> {
        let n = self.dof();
        let h = 1e-5;
        let shifted = |dir: &[f64], s: f64| -> Vec<f64> {
            let x: Vec<f64> = q.iter().zip(dir).map(|(a, b)| a + s * b).collect();
            self.mass_matrix(&x)
        };
        let (mp, mm) = (shifted(qd, h), shifted(qd, -h));
        let quad = |m: &[f64]| -> f64 {
            (0..n).flat_map(|a| (0..n).map(move |b| (a, b))).map(|(a, b)| qd[a] * m[a * n + b] * qd[b]).sum()
        };
        (0..n)
            .map(|i| {
                let mdot_qd: f64 = (0..n).map(|j| (mp[i * n + j] - mm[i * n + j]) / (2.0 * h) * qd[j]).sum();
                let mut e = vec![0.0; n];
                e[i] = 1.0;
                let dk = (quad(&shifted(&e, h)) - quad(&shifted(&e, -h))) / (2.0 * h);
                mdot_qd - 0.5 * dk
            })
            .collect()
    }
}

pub fn identity() -> T4 {
    let mut t = [[0.0; 4]; 4];
    for (i, row) in t.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    t
}

pub fn rz(t: f64) -> T4 {
    let (s, c) = t.sin_cos();
    [[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
}

pub fn rx(t: f64) -> T4 {
    let (s, c) = t.sin_cos();
    [[1.0, 0.0, 0.0, 0.0], [0.0, c, -s, 0.0], [0.0, s, c, 0.0], [0.0, 0.0, 0.0, 1.0]]
}

pub fn tz(d: f64) -> T4 {
    let mut t = identity();
    t[2][3] = d;
    t
}

pub fn tx(a: f64) -> T4 {
    let mut t = identity();
    t[0][3] = a;
    t
}

pub fn mul4(a: &T4, b: &T4) -> T4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

pub fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
