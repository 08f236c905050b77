//! Discretization: the fixed-step integrators (from `ocp_runtime::integrate`, re-exported) and the
//! exact zero-order-hold discretization of a linear(ized) model through the matrix
//! exponential of the augmented matrix `[[A, B, w], [0, 0, 0]]` (eqs. 4.7–4.10 and 5.2 of the
//! dissertation), which needs no `A⁻¹`, so singular `A` (integrators, free joints) works.

pub use ocp_runtime::integrate::{advance, Integrator, Scheme};
use ocp_runtime::{check_len, ModelError};

/// `e^A` of the row-major `n × n` matrix `a`, by scaling and squaring: `A / 2^s` with
/// `‖A‖₁ / 2^s ≤ 1/2`, a Taylor polynomial of degree 20 (truncation below 1e-22 relative at that
/// norm), then `s` squarings. Non-finite input gives non-finite output.
pub fn expm(a: &[f64], n: usize) -> Vec<f64> {
    let norm = (0..n).map(|j| (0..n).map(|i| a[i * n + j].abs()).sum::<f64>()).fold(0.0, f64::max);
    let mut s = 0i32;
    if norm > 0.5 {
        s = (norm / 0.5).log2().ceil() as i32;
    }
    let scale = 0.5f64.powi(s);
    let x: Vec<f64> = a.iter().map(|v| v * scale).collect();
    // Horner: I + X (I + X/2 (I + X/3 (… (I + X/20)))).
    let mut r = identity(n);
    for k in (1..=20).rev() {
        let mut t = matmul(&x, &r, n);
        for v in t.iter_mut() {
            *v /= k as f64;
        }
        for i in 0..n {
            t[i * n + i] += 1.0;
        }
        r = t;
    }
    for _ in 0..s {
        r = matmul(&r, &r, n);
    }
    r
}

fn identity(n: usize) -> Vec<f64> {
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * n + i] = 1.0;
    }
    m
}

fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut c = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..n {
            let aik = a[i * n + k];
            if aik == 0.0 {
                continue;
            }
            for j in 0..n {
                c[i * n + j] += aik * b[k * n + j];
            }
        }
    }
    c
}

/// The exact discretization of `ẋ = A x + B u + w` with `u` held over `dt`:
/// `x⁺ = A_d x + B_d u + w_d`.
#[derive(Clone, Debug, PartialEq)]
pub struct Discrete {
    /// `A_d = e^{A dt}` (`nx × nx`, row-major).
    pub a: Vec<f64>,
    /// `B_d = ∫₀^dt e^{A s} ds B` (`nx × nu`).
    pub b: Vec<f64>,
    /// `w_d = ∫₀^dt e^{A s} ds w` (`nx`).
    pub w: Vec<f64>,
}

/// Zero-order-hold discretization through `exp(dt [[A, B, w], [0, 0, 0]])` (eq. 5.2): its top
/// block row is `[A_d, B_d, w_d]`.
pub fn zero_order_hold(a: &[f64], b: &[f64], w: &[f64], nx: usize, nu: usize, dt: f64) -> Result<Discrete, ModelError> {
    check_len("a", a, nx * nx)?;
    check_len("b", b, nx * nu)?;
    check_len("w", w, nx)?;
    let n = nx + nu + 1;
    let mut big = vec![0.0; n * n];
    for i in 0..nx {
        for j in 0..nx {
            big[i * n + j] = dt * a[i * nx + j];
        }
        for j in 0..nu {
            big[i * n + nx + j] = dt * b[i * nu + j];
        }
        big[i * n + nx + nu] = dt * w[i];
    }
    let e = expm(&big, n);
    let mut d = Discrete { a: vec![0.0; nx * nx], b: vec![0.0; nx * nu], w: vec![0.0; nx] };
    for i in 0..nx {
        d.a[i * nx..(i + 1) * nx].copy_from_slice(&e[i * n..i * n + nx]);
        d.b[i * nu..(i + 1) * nu].copy_from_slice(&e[i * n + nx..i * n + nx + nu]);
        d.w[i] = e[i * n + nx + nu];
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64], tol: f64) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= tol * (1.0 + y.abs()), "{a:?}\nvs\n{b:?}");
        }
    }

    #[test]
    fn exponential_of_a_rotation_generator_and_of_a_large_diagonal() {
        // exp([[0, t], [−t, 0]]) = [[cos t, sin t], [−sin t, cos t]], t large enough to square.
        let t = 7.3;
        close(&expm(&[0.0, t, -t, 0.0], 2), &[t.cos(), t.sin(), -t.sin(), t.cos()], 1e-13);
        close(&expm(&[-30.0, 0.0, 0.0, 2.5], 2), &[(-30.0f64).exp(), 0.0, 0.0, 2.5f64.exp()], 1e-13);
        close(&expm(&[0.0; 4], 2), &[1.0, 0.0, 0.0, 1.0], 0.0);
    }

    #[test]
    fn zero_order_hold_of_a_double_integrator_with_a_singular_a() {
        // ẋ = [x₂, u + w]: A_d = [[1, dt], [0, 1]], B_d = [dt²/2, dt], w_d = w [dt²/2, dt].
        let dt = 0.1;
        let d = zero_order_hold(&[0.0, 1.0, 0.0, 0.0], &[0.0, 1.0], &[0.0, 3.0], 2, 1, dt).unwrap();
        close(&d.a, &[1.0, dt, 0.0, 1.0], 1e-15);
        close(&d.b, &[dt * dt / 2.0, dt], 1e-15);
        close(&d.w, &[3.0 * dt * dt / 2.0, 3.0 * dt], 1e-15);
        assert!(zero_order_hold(&[0.0; 3], &[0.0], &[0.0], 2, 1, dt).is_err());
    }

    #[test]
    fn zero_order_hold_matches_a_fine_integration_of_the_linear_ode() {
        // A damped oscillator with a drift term, integrated by 2000 RK4 substeps.
        let (a, b, w) = ([0.0, 1.0, -4.0, -0.3], [0.0, 2.0], [0.1, -0.5]);
        let (dt, u, x0) = (0.25, 0.7, [0.3, -1.1]);
        let d = zero_order_hold(&a, &b, &w, 2, 1, dt).unwrap();
        let exact = [
            d.a[0] * x0[0] + d.a[1] * x0[1] + d.b[0] * u + d.w[0],
            d.a[2] * x0[0] + d.a[3] * x0[1] + d.b[1] * u + d.w[1],
        ];
        let f =
            |x: [f64; 2]| [a[0] * x[0] + a[1] * x[1] + b[0] * u + w[0], a[2] * x[0] + a[3] * x[1] + b[1] * u + w[1]];
        let mut x = x0;
        let h = dt / 2000.0;
        for _ in 0..2000 {
            let k1 = f(x);
            let k2 = f([x[0] + h / 2.0 * k1[0], x[1] + h / 2.0 * k1[1]]);
            let k3 = f([x[0] + h / 2.0 * k2[0], x[1] + h / 2.0 * k2[1]]);
            let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]]);
            for i in 0..2 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        close(&exact, &x, 1e-13);
    }
}
