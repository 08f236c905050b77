//! Input parameterization over a horizon (chapter 5, App. A): the `T × p` matrix `Φ` with
//! `u_k = Σ_j Φ_kj U_j` for each input channel, where `U_j` are the free knot (or block) values.
//! The QP formulations (#6) use `Φ` to put knots instead of inputs into the decision vector, and
//! the sampling controllers (#7) use it to turn an individual's knots into its input trajectory.
//!
//! * `full`: `Φ = I` (one free input per step).
//! * `knots(p, linear)`: eqs. 5.19–5.21 — knots equally spaced with one at the first and one at
//!   the last step, `ΔT = (T − 1)/(p − 1)`, `u_k = (1 − c) U_i + c U_{i+1}` with
//!   `i = ⌊k/ΔT⌋`, `c = k/ΔT − i`. Every row is a convex combination, so bounds on the knots
//!   bound the inputs; `p = T` gives exactly `Φ = I`.
//! * `knots(p, cubic)`: the natural cubic spline through the same knots (App. A); reproduces
//!   constant and linear trajectories exactly (rows sum to 1) but may overshoot between knots.
//! * `hold(p)`: move blocking — `p` consecutive blocks of held inputs, lengths differing by at
//!   most one step.

pub use ocp_dsl::ir::InputParameterization;
use std::fmt;

/// Why a parameterization does not fit a horizon.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ParameterizationError {
    /// The horizon is zero.
    EmptyHorizon,
    /// The knot or block count is outside `1..=T` (linear knots need at least 2 unless `T = 1`,
    /// cubic knots at least 2).
    BadCount {
        /// The count asked for.
        count: usize,
        /// The horizon.
        horizon: usize,
    },
    /// Φ (T × p, dense) would pass the controllers' memory limit.
    TooLarge {
        /// The horizon.
        horizon: usize,
        /// The free inputs per input channel.
        count: usize,
    },
}

impl fmt::Display for ParameterizationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParameterizationError::EmptyHorizon => write!(f, "the horizon must have at least one step"),
            ParameterizationError::BadCount { count, horizon } => write!(
                f,
                "{count} knots or blocks do not fit a horizon of {horizon} steps (use 2 ≤ p ≤ T for knots, \
                 1 ≤ p ≤ T for hold)"
            ),
            ParameterizationError::TooLarge { horizon, count } => write!(
                f,
                "the {horizon} × {count} interpolation matrix would need about {:.1} GB (the limit is {:.0} GB): \
                 lower the horizon or the number of knots",
                8.0 * *horizon as f64 * *count as f64 / 1e9,
                crate::control::MAX_CONTROLLER_BYTES / 1e9
            ),
        }
    }
}

impl std::error::Error for ParameterizationError {}

/// The number of free input vectors of `param` (T for `full`).
pub fn free_inputs(param: InputParameterization, horizon: usize) -> usize {
    match param {
        InputParameterization::Full => horizon,
        InputParameterization::LinearKnots(p)
        | InputParameterization::CubicKnots(p)
        | InputParameterization::Hold(p) => p,
    }
}

/// `Φ` (row-major `T × p`) of `param` over a horizon of `horizon` steps.
pub fn interpolation_matrix(param: InputParameterization, horizon: usize) -> Result<Vec<f64>, ParameterizationError> {
    let t = horizon;
    if t == 0 {
        return Err(ParameterizationError::EmptyHorizon);
    }
    let p = free_inputs(param, t);
    if 8.0 * t as f64 * p as f64 > crate::control::MAX_CONTROLLER_BYTES {
        return Err(ParameterizationError::TooLarge { horizon: t, count: p });
    }
    let bad = ParameterizationError::BadCount { count: p, horizon: t };
    match param {
        InputParameterization::Full | InputParameterization::Hold(_) | InputParameterization::LinearKnots(_) => {
            // one implementation of the piecewise-linear rows, shared with the code generators
            param.piecewise_linear_matrix(t).ok_or(bad)
        }
        InputParameterization::CubicKnots(p) => {
            if p < 2 || p > t {
                return Err(bad);
            }
            let mut phi = vec![0.0; t * p];
            let h = if t == 1 { 1.0 } else { (t - 1) as f64 / (p - 1) as f64 };
            for j in 0..p {
                let mut e = vec![0.0; p];
                e[j] = 1.0;
                let m = natural_spline_moments(&e, h);
                for k in 0..t {
                    phi[k * p + j] = spline_value(&e, &m, h, k as f64);
                }
            }
            Ok(phi)
        }
    }
}

/// Second derivatives of the natural cubic spline through `y` at equally spaced knots `h` apart
/// (tridiagonal system `m_{i−1} + 4 m_i + m_{i+1} = 6 (y_{i−1} − 2 y_i + y_{i+1}) / h²`,
/// `m_0 = m_{p−1} = 0`, solved by the Thomas algorithm).
fn natural_spline_moments(y: &[f64], h: f64) -> Vec<f64> {
    let p = y.len();
    let mut m = vec![0.0; p];
    if p < 3 {
        return m;
    }
    let n = p - 2;
    let mut diag = vec![4.0; n];
    let mut rhs: Vec<f64> = (1..p - 1).map(|i| 6.0 * (y[i - 1] - 2.0 * y[i] + y[i + 1]) / (h * h)).collect();
    for i in 1..n {
        let w = 1.0 / diag[i - 1];
        diag[i] -= w;
        rhs[i] -= w * rhs[i - 1];
    }
    m[n] = rhs[n - 1] / diag[n - 1];
    for i in (0..n - 1).rev() {
        m[i + 1] = (rhs[i] - m[i + 2]) / diag[i];
    }
    m
}

/// The spline's value at time `s` (in steps).
fn spline_value(y: &[f64], m: &[f64], h: f64, s: f64) -> f64 {
    let p = y.len();
    let i = ((s / h).floor() as usize).min(p - 2);
    let a = (i as f64 + 1.0) * h - s;
    let b = s - i as f64 * h;
    (m[i] * a * a * a + m[i + 1] * b * b * b) / (6.0 * h)
        + (y[i] / h - m[i] * h / 6.0) * a
        + (y[i + 1] / h - m[i + 1] * h / 6.0) * b
}

#[cfg(test)]
mod tests {
    use super::*;
    use InputParameterization::*;

    fn row(phi: &[f64], p: usize, k: usize) -> &[f64] {
        &phi[k * p..(k + 1) * p]
    }

    #[test]
    fn p_equal_to_t_is_exactly_the_traditional_formulation() {
        for t in [1, 2, 5, 50] {
            let a = interpolation_matrix(Full, t).unwrap();
            let b = interpolation_matrix(LinearKnots(t), t).unwrap();
            assert_eq!(a, b, "T = {t}");
            for k in 0..t {
                for j in 0..t {
                    assert_eq!(a[k * t + j], if k == j { 1.0 } else { 0.0 });
                }
            }
        }
    }

    #[test]
    fn linear_knots_follow_eq_5_21() {
        // T = 5, p = 3 (the dissertation's example): ΔT = 2, knots at k = 0, 2, 4.
        let phi = interpolation_matrix(LinearKnots(3), 5).unwrap();
        let want = [[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]];
        for (k, w) in want.iter().enumerate() {
            assert_eq!(row(&phi, 3, k), w);
        }
        // T = 50, p = 5: rows are convex combinations of at most two neighbouring knots.
        let phi = interpolation_matrix(LinearKnots(5), 50).unwrap();
        for k in 0..50 {
            let r = row(&phi, 5, k);
            assert!(r.iter().all(|&v| (0.0..=1.0).contains(&v)));
            assert!((r.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            assert!(r.iter().filter(|&&v| v != 0.0).count() <= 2);
            // c = k/ΔT − ⌊k/ΔT⌋ with ΔT = 49/4.
            let s = k as f64 * 4.0 / 49.0;
            let (i, c) = (s.floor() as usize, s - s.floor());
            if i < 4 {
                assert!((r[i] - (1.0 - c)).abs() < 1e-14 && (r[i + 1] - c).abs() < 1e-14, "k = {k}");
            }
        }
        assert_eq!(row(&phi, 5, 49), [0.0, 0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn cubic_knots_interpolate_and_reproduce_lines() {
        let (t, p) = (21, 5);
        let phi = interpolation_matrix(CubicKnots(p), t).unwrap();
        // Knots at k = 0, 5, 10, 15, 20: the rows there are unit vectors.
        for j in 0..p {
            let r = row(&phi, p, 5 * j);
            for (i, &v) in r.iter().enumerate() {
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14, "knot {j}: {r:?}");
            }
        }
        // A linear knot sequence gives the line itself at every step.
        let knots: Vec<f64> = (0..p).map(|j| 2.0 - 0.75 * j as f64).collect();
        for k in 0..t {
            let u: f64 = row(&phi, p, k).iter().zip(&knots).map(|(a, b)| a * b).sum();
            assert!((u - (2.0 - 0.75 * k as f64 / 5.0)).abs() < 1e-13, "k = {k}: {u}");
        }
        // Natural spline through a bump, against the closed form on the first interval:
        // knots y = [0, 1, 0] at 0, h, 2h; moments m = [0, −3/h², 0].
        let phi = interpolation_matrix(CubicKnots(3), 5).unwrap();
        let h = 2.0;
        let s = 1.0;
        let want = -3.0 / (h * h) * s * s * s / (6.0 * h) + (1.0 / h + 3.0 / (h * h) * h / 6.0) * s;
        assert!((row(&phi, 3, 1)[1] - want).abs() < 1e-14);
    }

    #[test]
    fn hold_blocks_are_contiguous_and_even() {
        let phi = interpolation_matrix(Hold(4), 10).unwrap();
        let mut sizes = [0usize; 4];
        let mut last = 0;
        for k in 0..10 {
            let r = row(&phi, 4, k);
            let j = r.iter().position(|&v| v == 1.0).unwrap();
            assert_eq!(r.iter().sum::<f64>(), 1.0);
            assert!(j >= last);
            last = j;
            sizes[j] += 1;
        }
        assert!(sizes.iter().all(|&s| s == 2 || s == 3), "{sizes:?}");
    }

    #[test]
    fn counts_that_do_not_fit_are_errors() {
        assert_eq!(interpolation_matrix(Full, 0), Err(ParameterizationError::EmptyHorizon));
        for bad in [LinearKnots(1), LinearKnots(6), CubicKnots(1), Hold(0), Hold(6)] {
            assert!(interpolation_matrix(bad, 5).is_err(), "{bad:?}");
        }
        assert_eq!(interpolation_matrix(LinearKnots(1), 1).unwrap(), vec![1.0]);
        assert_eq!(free_inputs(LinearKnots(3), 50), 3);
    }
}
