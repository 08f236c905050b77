//! Rigid-chain equations of motion (`ocp_dsl::mechanics::rigid`), checked against
//!
//! * Pinocchio's values in `shared/refs/*.json` (20 states per robot: M, C q̇, g, b q̇, q̈, the
//!   tip pose and the energies), for the `.ocp` models in `tests/robots/` written from each
//!   file's `description`;
//! * an independent numeric path written here from the JSON description (not from the `.ocp`
//!   file): forward kinematics by 4×4 products of elementary DH transforms, M from geometric
//!   Jacobians (Σ m Jᵥᵀ Jᵥ + J_ωᵀ R I Rᵀ J_ω), g = −Σ m Jᵥᵀ gravity, C q̇ = Ṁ q̇ − ½ ∇_q(q̇ᵀ M q̇) by
//!   central differences, and the potential energy from the centres of mass;
//! * structural properties: M symmetric positive definite, the Christoffel C with C q̇ equal to
//!   the Newton–Euler C q̇, Ṁ − 2C skew-symmetric, and conservation of energy by RK4.
//!
//! The reference files live outside the workspace, in `../shared/refs` (override with
//! `OCP_REFS_DIR`); the tests fail, with that path in the message, when they are missing.
//! Run with `--nocapture` to see the error table and the DAG/Tape sizes.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use ocp_cas::{Context, ExprId, SymId, Tape, TapeWorkspace};
use ocp_dsl::ir::{Dynamics, Mechanism};
use ocp_dsl::mechanics::{
    coriolis_matrix, forward_kinematics, potential_energy, rigid_dynamics, MechanicsError, RigidDynamics,
};
use rustc_hash::FxHashMap;
use serde_json::Value;
use std::f64::consts::PI;
use std::path::PathBuf;

// ------------------------------------------------------------------------------------------------
// Loading models and references
// ------------------------------------------------------------------------------------------------

fn refs_dir() -> PathBuf {
    match std::env::var_os("OCP_REFS_DIR") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/refs"),
    }
}

fn reference(file: &str) -> Value {
    let path = refs_dir().join(file);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reference file {} is missing ({e}); set OCP_REFS_DIR", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn robot_source(name: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/robots").join(format!("{name}.ocp"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// An elaborated chain with its equations of motion, parameters replaced by their defaults.
struct Robot {
    ctx: Context,
    mech: Mechanism,
    n: usize,
    q: Vec<SymId>,
    qd: Vec<SymId>,
    dynamics: RigidDynamics,
    params: FxHashMap<ExprId, ExprId>,
}

impl Robot {
    fn load(name: &str) -> Robot {
        Robot::from_source(name, &robot_source(name))
    }

    fn from_source(name: &str, src: &str) -> Robot {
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
    fn fixed(&mut self, roots: &[ExprId]) -> Vec<ExprId> {
        self.ctx.substitute_many(roots, &self.params)
    }

    fn inputs(&self) -> Vec<SymId> {
        self.q.iter().chain(&self.qd).copied().collect()
    }

    fn compile(&self, outputs: &[ExprId]) -> Compiled {
        Compiled::new(&self.ctx, outputs, &self.inputs())
    }

    fn qe(&mut self) -> Vec<ExprId> {
        let q = self.q.clone();
        q.iter().map(|&s| self.ctx.sym(s)).collect()
    }

    fn qde(&mut self) -> Vec<ExprId> {
        let qd = self.qd.clone();
        qd.iter().map(|&s| self.ctx.sym(s)).collect()
    }
}

/// A Tape with its workspace and output buffer.
struct Compiled {
    tape: Tape,
    ws: TapeWorkspace,
    out: Vec<f64>,
}

impl Compiled {
    fn new(ctx: &Context, outputs: &[ExprId], inputs: &[SymId]) -> Compiled {
        let tape = Tape::compile(ctx, outputs, inputs).expect("compiles");
        let ws = tape.workspace();
        Compiled { out: vec![0.0; tape.n_outputs()], tape, ws }
    }

    fn at(&mut self, q: &[f64], qd: &[f64]) -> Vec<f64> {
        let x: Vec<f64> = q.iter().chain(qd).copied().collect();
        self.tape.eval(&x, &mut self.out, &mut self.ws).expect("evaluates");
        self.out.clone()
    }
}

/// The tapes of M, C q̇, g and b q̇ of a robot.
struct Eom {
    m: Compiled,
    cqd: Compiled,
    g: Compiled,
    bqd: Compiled,
    n: usize,
}

impl Eom {
    fn new(r: &Robot) -> Eom {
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
    fn qdd(&mut self, q: &[f64], qd: &[f64], tau: &[f64], damped: bool) -> Vec<f64> {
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
fn solve(a: &[f64], b: &[f64], n: usize) -> Option<Vec<f64>> {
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
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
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

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

fn rel(x: f64, r: f64) -> f64 {
    (x - r).abs() / (1.0 + r.abs())
}

fn max_rel(x: &[f64], r: &[f64]) -> f64 {
    assert_eq!(x.len(), r.len());
    x.iter().zip(r).map(|(&a, &b)| rel(a, b)).fold(0.0, f64::max)
}

fn nums(v: &Value) -> Vec<f64> {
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
enum Kind {
    Revolute,
    Prismatic,
    Fixed,
}

#[derive(Clone, Debug)]
struct DescLink {
    kind: Kind,
    a: f64,
    alpha: f64,
    d: f64,
    theta: f64,
    mass: f64,
    com: [f64; 3],
    inertia: [[f64; 3]; 3],
    damping: f64,
    spring: f64,
}

#[derive(Clone, Debug)]
struct Desc {
    standard: bool,
    gravity: [f64; 3],
    links: Vec<DescLink>,
}

type T4 = [[f64; 4]; 4];

fn arr3(v: &Value) -> [f64; 3] {
    let x = nums(v);
    [x[0], x[1], x[2]]
}

impl Desc {
    fn from_json(v: &Value) -> Desc {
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

    fn dof(&self) -> usize {
        self.links.iter().filter(|l| l.kind != Kind::Fixed).count()
    }

    /// The chain as `.ocp` text.
    fn to_ocp(&self, name: &str) -> String {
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
    fn frames(&self, q: &[f64]) -> Vec<T4> {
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
    fn bodies(&self, q: &[f64]) -> Vec<(f64, [f64; 3], [[f64; 3]; 3], Vec<f64>, Vec<f64>)> {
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

    fn mass_matrix(&self, q: &[f64]) -> Vec<f64> {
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

    fn gravity_torque(&self, q: &[f64]) -> Vec<f64> {
        let n = self.dof();
        let mut g = vec![0.0; n];
        for (mass, _, _, jv, _) in self.bodies(q) {
            for (j, gj) in g.iter_mut().enumerate() {
                *gj -= mass * (0..3).map(|r| jv[r * n + j] * self.gravity[r]).sum::<f64>();
            }
        }
        g
    }

    fn potential(&self, q: &[f64]) -> f64 {
        self.bodies(q).iter().map(|(m, c, ..)| -m * (0..3).map(|r| self.gravity[r] * c[r]).sum::<f64>()).sum()
    }

    /// C q̇ = Ṁ q̇ − ½ ∇_q (q̇ᵀ M q̇), by central differences of the Jacobian-form M.
    fn coriolis_fd(&self, q: &[f64], qd: &[f64]) -> Vec<f64> {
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

fn identity() -> T4 {
    let mut t = [[0.0; 4]; 4];
    for (i, row) in t.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    t
}

fn rz(t: f64) -> T4 {
    let (s, c) = t.sin_cos();
    [[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
}

fn rx(t: f64) -> T4 {
    let (s, c) = t.sin_cos();
    [[1.0, 0.0, 0.0, 0.0], [0.0, c, -s, 0.0], [0.0, s, c, 0.0], [0.0, 0.0, 0.0, 1.0]]
}

fn tz(d: f64) -> T4 {
    let mut t = identity();
    t[2][3] = d;
    t
}

fn tx(a: f64) -> T4 {
    let mut t = identity();
    t[0][3] = a;
    t
}

fn mul4(a: &T4, b: &T4) -> T4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

// ------------------------------------------------------------------------------------------------
// Reference values
// ------------------------------------------------------------------------------------------------

/// (model file, reference file)
const REFERENCED: [(&str, &str); 13] = [
    ("planar1_gperp", "planar1_gperp.json"),
    ("planar1_gplane", "planar1_gplane.json"),
    ("planar2_gperp", "planar2_gperp.json"),
    ("planar2_gplane", "planar2_gplane.json"),
    ("planar3_gperp", "planar3_gperp.json"),
    ("planar3_gplane", "planar3_gplane.json"),
    ("planar6_gperp", "planar6_gperp.json"),
    ("planar6_gplane", "planar6_gplane.json"),
    ("planar7_gperp", "planar7_gperp.json"),
    ("planar7_gplane", "planar7_gplane.json"),
    ("puma560", "puma560.json"),
    ("swingup3", "swingup3.json"),
    ("pendulum", "pendulum.json"),
];

#[test]
fn matches_pinocchio_on_every_reference_state() {
    println!(
        "{:<16} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "robot", "M", "Cqd", "g", "bqd", "qdd", "T_ee", "energy"
    );
    let mut failures = Vec::new();
    for (model, file) in REFERENCED {
        let refv = reference(file);
        let mut r = Robot::load(model);
        let n = r.n;
        assert_eq!(n, refv["n"].as_u64().unwrap() as usize, "{model}: dof");
        let mut eom = Eom::new(&r);
        // The module's own kinematics and potential energy, for the pose and energy columns.
        let qe = r.qe();
        let frames = forward_kinematics(&mut r.ctx, &r.mech, &qe).unwrap();
        let tip = *frames.last().unwrap();
        let v = potential_energy(&mut r.ctx, &r.mech, &qe).unwrap();
        let mut pose_roots: Vec<ExprId> = tip.rotation.to_vec();
        pose_roots.extend(tip.origin);
        pose_roots.push(v);
        let pose_roots = r.fixed(&pose_roots);
        let mut pose = r.compile(&pose_roots);
        let mut worst = [0.0f64; 7];
        let states = refv["states"].as_array().unwrap();
        assert_eq!(states.len(), 20);
        for st in states {
            let (q, qd, tau) = (nums(&st["q"]), nums(&st["qd"]), nums(&st["tau"]));
            let m = eom.m.at(&q, &qd);
            let e = [
                max_rel(&m, &nums(&st["M"])),
                max_rel(&eom.cqd.at(&q, &qd), &nums(&st["Cqd"])),
                max_rel(&eom.g.at(&q, &qd), &nums(&st["g"])),
                max_rel(&eom.bqd.at(&q, &qd), &nums(&st["bqd"])),
                max_rel(&eom.qdd(&q, &qd, &tau, true), &nums(&st["qdd"])),
            ];
            let p = pose.at(&q, &qd);
            let t = nums(&st["T_ee"]);
            let t_ref = [t[0], t[1], t[2], t[4], t[5], t[6], t[8], t[9], t[10], t[3], t[7], t[11]];
            let e_pose = max_rel(&p[..12], &t_ref);
            let ke: f64 = 0.5
                * (0..n)
                    .flat_map(|a| (0..n).map(move |b| (a, b)))
                    .map(|(a, b)| qd[a] * m[a * n + b] * qd[b])
                    .sum::<f64>();
            let e_energy = rel(ke, st["kinetic_energy"].as_f64().unwrap())
                .max(rel(p[12], st["potential_energy"].as_f64().unwrap()));
            for (w, x) in worst.iter_mut().zip(e.iter().chain(&[e_pose, e_energy])) {
                *w = w.max(*x);
            }
        }
        println!(
            "{:<16} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e}",
            model, worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6]
        );
        let limits = [1e-9, 1e-9, 1e-9, 1e-9, 1e-8, 1e-9, 1e-9];
        for ((w, l), what) in worst.iter().zip(limits).zip(["M", "Cqd", "g", "bqd", "qdd", "T_ee", "energy"]) {
            if !(*w <= l) {
                failures.push(format!("{model}: {what} relative error {w:e} > {l:e}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The `.ocp` files and the independent Jacobian path read the same robots: M, g, C q̇ and the
/// potential energy agree at random states (C q̇ by central differences, so to 1e-6).
#[test]
fn agrees_with_jacobian_form_computed_from_the_json_description() {
    let mut rng = Rng(7);
    let cases: Vec<(&str, &str)> =
        REFERENCED.iter().copied().chain([("panda", "panda_mdh_description.json")]).collect();
    for (model, file) in cases {
        let desc = Desc::from_json(&reference(file));
        let mut r = Robot::load(model);
        let mut eom = Eom::new(&r);
        let qe = r.qe();
        let v = potential_energy(&mut r.ctx, &r.mech, &qe).unwrap();
        let v = r.fixed(&[v]);
        let mut pot = r.compile(&v);
        let mut worst = [0.0f64; 4];
        for _ in 0..10 {
            let q = rng.vec(r.n, -PI, PI);
            let qd = rng.vec(r.n, -2.0, 2.0);
            worst[0] = worst[0].max(max_rel(&eom.m.at(&q, &qd), &desc.mass_matrix(&q)));
            worst[1] = worst[1].max(max_rel(&eom.g.at(&q, &qd), &desc.gravity_torque(&q)));
            worst[2] = worst[2].max(max_rel(&eom.cqd.at(&q, &qd), &desc.coriolis_fd(&q, &qd)));
            worst[3] = worst[3].max(rel(pot.at(&q, &qd)[0], desc.potential(&q)));
        }
        println!("{model:<16} M {:.1e}  g {:.1e}  Cqd(fd) {:.1e}  V {:.1e}", worst[0], worst[1], worst[2], worst[3]);
        assert!(worst[0] < 1e-12 && worst[1] < 1e-12 && worst[3] < 1e-12, "{model}: {worst:?}");
        assert!(worst[2] < 1e-6, "{model}: C qd against finite differences {:e}", worst[2]);
    }
}

// ------------------------------------------------------------------------------------------------
// Structure
// ------------------------------------------------------------------------------------------------

const STRUCTURAL: [&str; 8] = [
    "planar2_gplane",
    "planar7_gplane",
    "planar13_gplane",
    "puma560",
    "swingup3",
    "pendulum",
    "panda",
    "planar3_gperp",
];

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = Rng(11);
    for name in STRUCTURAL {
        let r = Robot::load(name);
        let n = r.n;
        for i in 0..n {
            for j in 0..n {
                assert_eq!(r.dynamics.mass_matrix[i][j], r.dynamics.mass_matrix[j][i], "{name}: M[{i}][{j}]");
            }
        }
        let mut m = r.compile(&r.dynamics.mass_matrix_flat());
        for _ in 0..50 {
            let q = rng.vec(n, -PI, PI);
            let mq = m.at(&q, &vec![0.0; n]);
            assert!(cholesky(&mq, n).is_some(), "{name}: M not positive definite at {q:?}");
        }
    }
}

#[test]
fn christoffel_coriolis_matrix_matches_newton_euler_and_makes_mdot_minus_2c_skew() {
    let mut rng = Rng(13);
    for name in STRUCTURAL {
        let mut r = Robot::load(name);
        let n = r.n;
        let (qe, qde) = (r.qe(), r.qde());
        let mm = r.dynamics.mass_matrix.clone();
        let c = coriolis_matrix(&mut r.ctx, &mm, &qe, &qde).unwrap();
        // Ṁ = Σ_k ∂M/∂q_k q̇_k, differentiated here.
        let flat = r.dynamics.mass_matrix_flat();
        let mut mdot = vec![r.ctx.zero(); n * n];
        for k in 0..n {
            let d = r.ctx.diff_many(&flat, r.q[k]);
            for (x, dk) in mdot.iter_mut().zip(d) {
                let t = r.ctx.mul2(dk, qde[k]);
                *x = r.ctx.add2(*x, t);
            }
        }
        let cflat: Vec<ExprId> = c.iter().flatten().copied().collect();
        let mut cm = r.compile(&cflat);
        let mut md = r.compile(&mdot);
        let mut cqd = r.compile(&r.dynamics.coriolis);
        let (mut e_cqd, mut e_skew) = (0.0f64, 0.0f64);
        for _ in 0..20 {
            let q = rng.vec(n, -PI, PI);
            let qd = rng.vec(n, -2.0, 2.0);
            let cv = cm.at(&q, &qd);
            let cq: Vec<f64> = (0..n).map(|i| (0..n).map(|j| cv[i * n + j] * qd[j]).sum()).collect();
            e_cqd = e_cqd.max(max_rel(&cq, &cqd.at(&q, &qd)));
            let mdv = md.at(&q, &qd);
            let nmat: Vec<f64> = (0..n * n).map(|k| mdv[k] - 2.0 * cv[k]).collect();
            for i in 0..n {
                for j in 0..n {
                    let s = nmat[i * n + j] + nmat[j * n + i];
                    e_skew = e_skew.max(s.abs() / (1.0 + nmat[i * n + j].abs()));
                }
            }
        }
        println!("{name:<16} |C qd − RNEA| {e_cqd:.1e}   |N + Nᵀ| {e_skew:.1e}");
        assert!(e_cqd < 1e-11, "{name}: Christoffel C qd differs from Newton–Euler by {e_cqd:e}");
        assert!(e_skew < 1e-11, "{name}: Mdot − 2C is not skew-symmetric ({e_skew:e})");
    }
}

/// Largest |E(t) − E(0)| / (T(0) + |V(0)|) over 1 s of RK4 with step `dt`, τ = 0 and no damping;
/// E = ½ q̇ᵀ M q̇ + V with V from this file's own kinematics.
fn energy_drift(eom: &mut Eom, desc: &Desc, q0: &[f64], qd0: &[f64], dt: f64) -> f64 {
    let n = q0.len();
    let zero = vec![0.0; n];
    let energy = |eom: &mut Eom, q: &[f64], qd: &[f64]| -> (f64, f64) {
        let m = eom.m.at(q, qd);
        let ke = 0.5
            * (0..n).flat_map(|a| (0..n).map(move |b| (a, b))).map(|(a, b)| qd[a] * m[a * n + b] * qd[b]).sum::<f64>();
        let v = desc.potential(q);
        (ke + v, ke + v.abs())
    };
    let f =
        |eom: &mut Eom, q: &[f64], qd: &[f64]| -> (Vec<f64>, Vec<f64>) { (qd.to_vec(), eom.qdd(q, qd, &zero, false)) };
    let step = |x: &[f64], k: &[f64], h: f64| -> Vec<f64> { x.iter().zip(k).map(|(a, b)| a + h * b).collect() };
    let (e0, scale) = energy(eom, q0, qd0);
    let (mut q, mut qd) = (q0.to_vec(), qd0.to_vec());
    let mut worst = 0.0f64;
    for _ in 0..(1.0 / dt).round() as usize {
        let (k1q, k1v) = f(eom, &q, &qd);
        let (k2q, k2v) = f(eom, &step(&q, &k1q, dt / 2.0), &step(&qd, &k1v, dt / 2.0));
        let (k3q, k3v) = f(eom, &step(&q, &k2q, dt / 2.0), &step(&qd, &k2v, dt / 2.0));
        let (k4q, k4v) = f(eom, &step(&q, &k3q, dt), &step(&qd, &k3v, dt));
        for i in 0..n {
            q[i] += dt / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
            qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        let (e, _) = energy(eom, &q, &qd);
        worst = worst.max((e - e0).abs() / scale);
    }
    worst
}

const ENERGY_CASES: [(&str, &str); 7] = [
    ("planar2_gplane", "planar2_gplane.json"),
    ("planar7_gplane", "planar7_gplane.json"),
    ("planar7_gperp", "planar7_gperp.json"),
    ("puma560", "puma560.json"),
    ("swingup3", "swingup3.json"),
    ("pendulum", "pendulum.json"),
    ("panda", "panda_mdh_description.json"),
];

/// RK4 at 1 kHz over 1 s with τ = 0 and no damping conserves energy to 1e-9, from states of
/// moderate energy: within ±0.3 rad of hanging down (gravity-in-plane chains, the swing-up arm,
/// the pendulum, the Panda with q₂ = π) or of a random pose (the rest), and |q̇| ≤ 0.5 rad/s.
#[test]
fn energy_is_conserved_at_1khz_from_moderate_states() {
    let mut rng = Rng(17);
    for (name, file) in ENERGY_CASES {
        let desc = Desc::from_json(&reference(file));
        let r = Robot::load(name);
        let n = r.n;
        let mut eom = Eom::new(&r);
        let mut q = match name {
            "swingup3" | "pendulum" => vec![0.0; n],
            "panda" => vec![0.0, std::f64::consts::PI, 0.0, 0.0, 0.0, 0.0, 0.0],
            _ if name.ends_with("_gplane") => {
                let mut q = vec![0.0; n];
                q[0] = -std::f64::consts::FRAC_PI_2;
                q
            }
            _ => rng.vec(n, -PI, PI),
        };
        for x in &mut q {
            *x += rng.uniform(-0.3, 0.3);
        }
        let qd = rng.vec(n, -0.5, 0.5);
        let drift = energy_drift(&mut eom, &desc, &q, &qd, 1e-3);
        println!("{name:<16} 1 kHz, moderate state: max |E − E0| / (T0 + |V0|) = {drift:.1e}");
        assert!(drift < 1e-9, "{name}: energy drift {drift:e}");
    }
}

/// From random states (q anywhere, |q̇| ≤ 1) fast chains whip and RK4 at 1 kHz drifts by more
/// than 1e-9 (up to ~1e-4 for the 7-link chain in gravity); the drift must then be the
/// integrator's: it falls at fourth order (≈ 16×) when the step is halved, or is at round-off.
#[test]
fn energy_drift_from_random_states_is_fourth_order_in_the_step() {
    let mut rng = Rng(19);
    for (name, file) in ENERGY_CASES {
        let desc = Desc::from_json(&reference(file));
        let r = Robot::load(name);
        let n = r.n;
        let mut eom = Eom::new(&r);
        let q = rng.vec(n, -PI, PI);
        let qd = rng.vec(n, -1.0, 1.0);
        let d1 = energy_drift(&mut eom, &desc, &q, &qd, 1e-3);
        let d2 = energy_drift(&mut eom, &desc, &q, &qd, 5e-4);
        println!("{name:<16} random state: drift {d1:.1e} at 1 kHz, {d2:.1e} at 2 kHz (ratio {:.1})", d1 / d2);
        assert!(d1 < 1e-12 || d2 < d1 / 12.0, "{name}: drift {d1:e} at 1 kHz, {d2:e} at 2 kHz");
    }
}

/// Random chains of every element kind in both conventions, with full inertia tensors and
/// parameters that are not quarter turns, against the Jacobian form.
#[test]
fn random_chains_with_prismatic_and_fixed_elements() {
    let mut rng = Rng(23);
    let mut seen = [false; 3];
    for case in 0..12 {
        let standard = case % 2 == 0;
        let count = 2 + (rng.next() % 5) as usize;
        let mut links = Vec::new();
        for k in 0..count {
            let kind = match (rng.next() % 5, k) {
                (_, 0) => Kind::Revolute,
                (0, _) => Kind::Prismatic,
                (1, _) => Kind::Fixed,
                _ => Kind::Revolute,
            };
            let quarter = |rng: &mut Rng| {
                if rng.next().is_multiple_of(2) {
                    (rng.next() % 4) as f64 * std::f64::consts::FRAC_PI_2 - std::f64::consts::PI
                } else {
                    rng.uniform(-3.0, 3.0)
                }
            };
            // A physically consistent inertia: R diag Rᵀ with random principal moments.
            let (p1, p2) = (rng.uniform(0.01, 0.1), rng.uniform(0.01, 0.1));
            let p3 = rng.uniform((p1 - p2).abs() + 0.001, p1 + p2);
            let rot = mul4(&rz(rng.uniform(-3.0, 3.0)), &rx(rng.uniform(-3.0, 3.0)));
            let mut inertia = [[0.0; 3]; 3];
            for (i, row) in inertia.iter_mut().enumerate() {
                for (j, x) in row.iter_mut().enumerate() {
                    *x = (0..3).map(|k| rot[i][k] * [p1, p2, p3][k] * rot[j][k]).sum();
                }
            }
            links.push(DescLink {
                kind,
                a: rng.uniform(-0.5, 0.5),
                alpha: quarter(&mut rng),
                d: rng.uniform(-0.5, 0.5),
                theta: quarter(&mut rng),
                mass: rng.uniform(0.2, 3.0),
                com: [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)],
                inertia,
                damping: rng.uniform(0.0, 0.5),
                spring: rng.uniform(0.0, 20.0),
            });
        }
        let gravity = [rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), rng.uniform(-10.0, 10.0)];
        let desc = Desc { standard, gravity, links };
        let src = desc.to_ocp("random");
        let mut r = Robot::from_source("random", &src);
        let n = r.n;
        assert_eq!(n, desc.dof());
        let mut eom = Eom::new(&r);
        let qe = r.qe();
        let v = potential_energy(&mut r.ctx, &r.mech, &qe).unwrap();
        let mut pot = r.compile(&[v]);
        let mut spring = r.compile(&r.dynamics.spring);
        for l in &desc.links {
            seen[l.kind as usize] = true;
        }
        for _ in 0..5 {
            let q = rng.vec(n, -2.0, 2.0);
            let qd = rng.vec(n, -2.0, 2.0);
            let em = max_rel(&eom.m.at(&q, &qd), &desc.mass_matrix(&q));
            let eg = max_rel(&eom.g.at(&q, &qd), &desc.gravity_torque(&q));
            let ec = max_rel(&eom.cqd.at(&q, &qd), &desc.coriolis_fd(&q, &qd));
            let ev = rel(pot.at(&q, &qd)[0], desc.potential(&q));
            let joints: Vec<&DescLink> = desc.links.iter().filter(|l| l.kind != Kind::Fixed).collect();
            let bq: Vec<f64> = joints.iter().zip(&qd).map(|(l, v)| l.damping * v).collect();
            let kq: Vec<f64> = joints.iter().zip(&q).map(|(l, x)| l.spring * x).collect();
            let eb = max_rel(&eom.bqd.at(&q, &qd), &bq);
            let ek = max_rel(&spring.at(&q, &qd), &kq);
            assert!(
                em < 1e-12 && eg < 1e-12 && ev < 1e-12 && eb < 1e-15 && ek < 1e-15 && ec < 1e-6,
                "case {case}: M {em:e} g {eg:e} V {ev:e} bqd {eb:e} kq {ek:e} Cqd {ec:e}\n{src}"
            );
        }
    }
    assert_eq!(seen, [true; 3], "the random chains cover revolute, prismatic and fixed elements");
}

/// Parameters stay symbols until they are substituted: the planar arm's equations, compiled with
/// m, l, b as Tape inputs, match the Jacobian form of an arm with other masses and lengths.
#[test]
fn parameters_stay_symbolic() {
    let src = robot_source("planar2_gplane");
    let checked = ocp_dsl::check_source(&src);
    let mut program = checked.program.unwrap();
    let model = program.models[0].clone();
    let Dynamics::Mechanical(mech) = &model.dynamics else { panic!() };
    let states = model.states.syms();
    let xs: Vec<ExprId> = states.iter().map(|&s| program.ctx.sym(s)).collect();
    let d = rigid_dynamics(&mut program.ctx, mech, &xs[..2], &xs[2..], None).unwrap();
    let mut roots = d.mass_matrix_flat();
    roots.extend(&d.gravity);
    roots.extend(&d.coriolis);
    roots.extend(&d.damping);
    let mut inputs = states.clone();
    inputs.extend(model.param_syms());
    assert_eq!(model.params.iter().map(|p| p.var.name.as_str()).collect::<Vec<_>>(), ["m", "l", "b"]);
    let tape = Tape::compile(&program.ctx, &roots, &inputs).unwrap();
    let (m, l, b) = (2.5, 0.4, 0.03);
    let link = DescLink {
        kind: Kind::Revolute,
        a: l,
        alpha: 0.0,
        d: 0.0,
        theta: 0.0,
        mass: m,
        com: [-l / 2.0, 0.0, 0.0],
        inertia: [[0.0; 3], [0.0, m * l * l / 12.0, 0.0], [0.0, 0.0, m * l * l / 12.0]],
        damping: b,
        spring: 0.0,
    };
    let desc = Desc { standard: true, gravity: [0.0, -9.81, 0.0], links: vec![link.clone(), link] };
    let mut rng = Rng(37);
    for _ in 0..10 {
        let q = rng.vec(2, -PI, PI);
        let qd = rng.vec(2, -2.0, 2.0);
        let x = [q[0], q[1], qd[0], qd[1], m, l, b];
        let out = tape.eval_vec(&x).unwrap();
        assert!(max_rel(&out[..4], &desc.mass_matrix(&q)) < 1e-14);
        assert!(max_rel(&out[4..6], &desc.gravity_torque(&q)) < 1e-14);
        assert!(max_rel(&out[6..8], &desc.coriolis_fd(&q, &qd)) < 1e-8);
        assert!(max_rel(&out[8..10], &[b * qd[0], b * qd[1]]) < 1e-15);
    }
}

#[test]
fn panda_mass_matrix_is_positive_definite_at_random_states() {
    let r = Robot::load("panda");
    assert_eq!(r.n, 7);
    let mut m = r.compile(&r.dynamics.mass_matrix_flat());
    let mut rng = Rng(29);
    for _ in 0..200 {
        let q = rng.vec(7, -PI, PI);
        let mq = m.at(&q, &[0.0; 7]);
        for i in 0..7 {
            for j in 0..7 {
                assert!((mq[i * 7 + j] - mq[j * 7 + i]).abs() <= 1e-15 * (1.0 + mq[i * 7 + j].abs()));
            }
        }
        assert!(cholesky(&mq, 7).is_some(), "M not positive definite at {q:?}");
    }
}

// ------------------------------------------------------------------------------------------------
// Exactness, errors, sizes
// ------------------------------------------------------------------------------------------------

/// Quarter-turn twists and offsets are exact: every rotation of the Puma's and the Panda's link
/// frames is built from exact 0, ±1 and sin/cos of the joint angles only (no `cos(π/2) = 6e-17`),
/// so at q = 0 the rotations are exactly signed permutations; the hanging pendulum and swing-up
/// arm have exactly zero gravity torque at q = 0, and the pendulum's M is the constant 1.
#[test]
fn quarter_turn_constants_are_exact() {
    for name in ["puma560", "panda", "swingup3", "pendulum"] {
        let mut r = Robot::load(name);
        let n = r.n;
        let qe = r.qe();
        let frames = forward_kinematics(&mut r.ctx, &r.mech, &qe).unwrap();
        let rots: Vec<ExprId> = frames.iter().flat_map(|f| f.rotation).collect();
        for id in r.ctx.reachable(&rots) {
            if let Some(x) = r.ctx.as_num(id) {
                assert!(x.as_rational().is_some(), "{name}: float constant {} in a link rotation", x.to_f64());
            }
        }
        let mut t = r.compile(&rots);
        for x in t.at(&vec![0.0; n], &vec![0.0; n]) {
            assert!(x == 0.0 || x.abs() == 1.0, "{name}: rotation entry {x:e} at q = 0");
        }
    }
    for name in ["swingup3", "pendulum"] {
        let r = Robot::load(name);
        let g = r.compile(&r.dynamics.gravity).at(&vec![0.0; r.n], &vec![0.0; r.n]);
        assert!(g.iter().all(|&x| x == 0.0), "{name}: g(0) = {g:?}");
    }
    let r = Robot::load("pendulum");
    assert_eq!(r.ctx.as_num(r.dynamics.mass_matrix[0][0]).map(|x| x.to_f64()), Some(1.0));
}

#[test]
fn continuum_chains_and_bad_arguments_are_errors() {
    let src = "model soft {\n  input tau[2]\n  chain { continuum seg { height = 0.2, radius = 0.05, mass = 1 } }\n  actuator torque(tau)\n}\n";
    let checked = ocp_dsl::check_source(src);
    let mut program = checked.program.expect("checks");
    let Dynamics::Mechanical(mech) = &program.models[0].dynamics else { panic!() };
    let q: Vec<ExprId> = (0..2).map(|i| program.ctx.symbol(&format!("q[{i}]"))).collect();
    let err = rigid_dynamics(&mut program.ctx, mech, &q, &q, None).unwrap_err();
    assert!(
        matches!(&err, MechanicsError::Unsupported { element: 0, what: "continuum joint", name: Some(n) } if n == "seg"),
        "{err:?}"
    );
    assert!(err.to_string().contains("continuum"), "{err}");

    let mut r = Robot::load("planar2_gplane");
    let (qe, qde) = (r.qe(), r.qde());
    let err = rigid_dynamics(&mut r.ctx, &r.mech, &qe[..1], &qde, None).unwrap_err();
    assert_eq!(err, MechanicsError::Dimension { what: "q", expected: 2, got: 1 });
    let err = rigid_dynamics(&mut r.ctx, &r.mech, &qe, &qde, Some(&qde[..1])).unwrap_err();
    assert_eq!(err, MechanicsError::Dimension { what: "qdd", expected: 2, got: 1 });
    let two = r.ctx.int(2);
    let mm = r.dynamics.mass_matrix.clone();
    let err = coriolis_matrix(&mut r.ctx, &mm, &[qe[0], two], &qde).unwrap_err();
    assert_eq!(err, MechanicsError::NotASymbol { what: "q", index: 1 });
}

/// With q̈ given, the inverse dynamics equal M q̈ + C q̇ + g.
#[test]
fn inverse_dynamics_is_m_qdd_plus_bias() {
    let mut r = Robot::load("puma560");
    let n = r.n;
    let (qe, qde) = (r.qe(), r.qde());
    let a: Vec<ExprId> = (0..n).map(|i| r.ctx.symbol(&format!("qdd[{i}]"))).collect();
    let d = rigid_dynamics(&mut r.ctx, &r.mech, &qe, &qde, Some(&a)).unwrap();
    let id = d.inverse_dynamics.clone().unwrap();
    let mut inputs = r.inputs();
    inputs.extend(a.iter().map(|&e| r.ctx.as_sym(e).unwrap()));
    let mut roots = id.clone();
    roots.extend(d.mass_matrix_flat());
    roots.extend(&d.bias);
    let mut t = Compiled::new(&r.ctx, &roots, &inputs);
    let mut rng = Rng(31);
    for _ in 0..20 {
        let x = rng.vec(3 * n, -2.0, 2.0);
        t.tape.eval(&x, &mut t.out, &mut t.ws).unwrap();
        let o = &t.out;
        for i in 0..n {
            let want = o[n + n * n + i] + (0..n).map(|j| o[n + i * n + j] * x[2 * n + j]).sum::<f64>();
            assert!(rel(o[i], want) < 1e-12, "τ[{i}] = {} vs {want}", o[i]);
        }
    }
}

fn planar_source(n: usize) -> String {
    robot_source("planar7_gplane").replace("const n = 7", &format!("const n = {n}"))
}

/// DAG sizes of M, C q̇ and g for planar chains of 1…13 links and the Puma 560: C q̇ and g grow
/// linearly with n (constant increments), M with its n² entries.
#[test]
fn expression_size_grows_linearly() {
    println!("{:>4} {:>8} {:>8} {:>8}   (DAG nodes; Tape ops in brackets)", "n", "M", "Cqd", "g");
    let mut sizes = Vec::new();
    let mut tape_ops = Vec::new();
    for n in 1..=13 {
        let r = Robot::from_source(&format!("planar{n}"), &planar_source(n));
        let d = &r.dynamics;
        let (m, c, g) = (d.mass_matrix_flat(), d.coriolis.clone(), d.gravity.clone());
        let s = [r.ctx.dag_size(&m), r.ctx.dag_size(&c), r.ctx.dag_size(&g)];
        let ops = [
            Tape::compile(&r.ctx, &m, &r.inputs()).unwrap().stats().ops,
            Tape::compile(&r.ctx, &c, &r.inputs()).unwrap().stats().ops,
            Tape::compile(&r.ctx, &g, &r.inputs()).unwrap().stats().ops,
        ];
        println!("{n:>4} {:>8} {:>8} {:>8}   [{} {} {}]", s[0], s[1], s[2], ops[0], ops[1], ops[2]);
        sizes.push(s);
        tape_ops.push(ops);
    }
    for name in ["puma560", "panda"] {
        let r = Robot::load(name);
        let d = &r.dynamics;
        for (what, roots) in [("M", d.mass_matrix_flat()), ("Cqd", d.coriolis.clone()), ("g", d.gravity.clone())] {
            let st = Tape::compile(&r.ctx, &roots, &r.inputs()).unwrap().stats();
            println!("{name} {what}: DAG {} nodes, Tape {} ops {:?}", r.ctx.dag_size(&roots), st.ops, st.by_kind);
        }
    }
    for n in [7usize, 13] {
        let r = Robot::from_source(&format!("planar{n}"), &planar_source(n));
        let d = &r.dynamics;
        for (what, roots) in [("M", d.mass_matrix_flat()), ("Cqd", d.coriolis.clone()), ("g", d.gravity.clone())] {
            let st = Tape::compile(&r.ctx, &roots, &r.inputs()).unwrap().stats();
            println!("planar{n} {what}: DAG {} nodes, Tape {} ops {:?}", r.ctx.dag_size(&roots), st.ops, st.by_kind);
        }
    }
    // Linear growth of C q̇ and g, in the DAG and in the Tape: the increment per link stays
    // bounded (from 4…7 links to 10…13 links it may grow by at most a third), and M grows no
    // faster than its n² entries.
    for k in [1usize, 2] {
        for (what, table) in [("DAG", &sizes), ("Tape", &tape_ops)] {
            let inc = |a: usize, b: usize| (table[b - 1][k] - table[a - 1][k]) as f64 / (b - a) as f64;
            assert!(
                inc(10, 13) <= 1.34 * inc(4, 7),
                "{what} of quantity {k}: {} per link at 10…13 links, {} at 4…7",
                inc(10, 13),
                inc(4, 7)
            );
        }
    }
    let per_entry = |n: usize| sizes[n - 1][0] as f64 / (n * n) as f64;
    assert!(per_entry(13) <= 2.0 * per_entry(7), "M: {} vs {} nodes per entry", per_entry(13), per_entry(7));
}
