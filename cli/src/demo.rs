//! `ocp demo`: the symbolic layer end to end on a constant-curvature continuum segment.

use ocp_cas::{Context, ExprId, Tape};
use std::fmt::Write as _;
use std::process::ExitCode;

/// Tip position of a constant-curvature segment in the coordinates (u, v) of chapter 3:
/// p = h [u c₂(s), v c₂(s), c₁(s)] with s = u² + v² = φ², written with the smooth arc primitives
/// so it is exact at the straight configuration.
fn tip_position(c: &mut Context, u: ExprId, v: ExprId, h: ExprId) -> [ExprId; 3] {
    let u2 = c.powi(u, 2);
    let v2 = c.powi(v, 2);
    let s = c.add2(u2, v2);
    let c1 = c.arc_sinc(s);
    let c2 = c.arc_versine(s);
    let px = c.mul(&[h, u, c2]);
    let py = c.mul(&[h, v, c2]);
    let pz = c.mul2(h, c1);
    [px, py, pz]
}

/// Runs the demo for a segment of spine length `height` metres.
pub fn run(height: f64) -> ExitCode {
    if !(height.is_finite() && height > 0.0) {
        eprintln!("error: --height must be a positive number of metres, got {height}");
        return ExitCode::from(2);
    }
    let mut out = String::new();
    let mut c = Context::new();
    let u = c.symbol("u");
    let v = c.symbol("v");
    let h = c.float(height);
    let (us, vs) = (c.as_sym(u).expect("symbol"), c.as_sym(v).expect("symbol"));
    let p = tip_position(&mut c, u, v, h);
    let jac = c.jacobian(&p, &[us, vs]);
    let mut outputs: Vec<ExprId> = p.to_vec();
    outputs.extend(jac.iter().flatten().copied());
    let tape = match Tape::compile(&c, &outputs, &[us, vs]) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let _ = writeln!(out, "Continuum segment, h = {height} m: tip position p(u, v) and Jacobian ∂p/∂(u, v)");
    let _ = writeln!(out, "  p_x = {}", ocp_cas::print::sympy(&c, p[0]));
    let _ = writeln!(out, "  tape: {}", tape.stats());
    out.push('\n');
    let _ = writeln!(out, "  {:>10} {:>10}   {:>12} {:>12} {:>12}   {:>12}", "u", "v", "p_x", "p_y", "p_z", "∂p_x/∂u");
    let mut ws = tape.workspace();
    let mut vals = vec![0.0; tape.n_outputs()];
    for &(uu, vv) in &[(0.0, 0.0), (1e-9, 0.0), (1e-4, -2e-4), (0.3, 0.4), (1.2, -0.9)] {
        if let Err(e) = tape.eval(&[uu, vv], &mut vals, &mut ws) {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
        let _ = writeln!(
            out,
            "  {:>10.3e} {:>10.3e}   {:>12.9} {:>12.9} {:>12.9}   {:>12.9}",
            uu, vv, vals[0], vals[1], vals[2], vals[3]
        );
    }
    // The same quantity written naively has 0/0 at the straight configuration.
    let naive = |uu: f64, vv: f64| {
        let phi = (uu * uu + vv * vv).sqrt();
        height * uu * (1.0 - phi.cos()) / (phi * phi)
    };
    out.push('\n');
    let _ = writeln!(
        out,
        "  naive (1 − cos φ)/φ² form of p_x: {:e} at u = 1e-9 (true ≈ {:e}), {} at u = v = 0",
        naive(1e-9, 0.0),
        height * 1e-9 / 2.0,
        naive(0.0, 0.0)
    );
    crate::source::print(&out);
    ExitCode::SUCCESS
}
