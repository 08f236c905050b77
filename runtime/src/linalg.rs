//! Small dense linear algebra for the control loop: Cholesky factorization of a symmetric
//! positive-definite matrix (the mass matrix) and solves with its factor. Row-major, in place,
//! allocation-free, generic over [`Real`]; shared by the interpreted and the generated paths so
//! both round alike.

use crate::real::Real;

/// Factors the row-major `n × n` SPD matrix `a` in place into its lower Cholesky factor `L`
/// (`a = L Lᵀ`; the strict upper triangle is left as it was). The diagonal holds the
/// reciprocals `1 / L_jj`, so that [`cholesky_solve`] multiplies instead of dividing (divisions
/// on the dependency chain dominate small solves). Fails when a pivot is not positive
/// and finite (the matrix is not positive definite, or holds NaN).
#[inline(always)]
pub fn cholesky_in_place<R: Real>(a: &mut [R], n: usize) -> Result<(), NotPositiveDefinite> {
    if a.len() != n * n {
        return Err(NotPositiveDefinite { pivot: 0 });
    }
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !(d > R::ZERO) || !d.is_finite() {
            return Err(NotPositiveDefinite { pivot: j });
        }
        // One division per column: the column below the pivot is scaled by 1/d.
        let inv = R::ONE / d.sqrt();
        a[j * n + j] = inv;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s * inv;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place (`b` becomes `x`) with the factor from [`cholesky_in_place`]
/// (reciprocal diagonal).
#[inline(always)]
pub fn cholesky_solve<R: Real>(l: &[R], n: usize, b: &mut [R]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s * l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s * l[i * n + i];
    }
}

/// A Cholesky pivot was not positive: the matrix is not positive definite (or not finite).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NotPositiveDefinite {
    /// The failing column.
    pub pivot: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_an_spd_system_and_rejects_an_indefinite_one() {
        // A = B Bᵀ + I for a fixed B; x known, b = A x.
        let n = 4;
        let bm = [0.3, -1.2, 0.5, 2.0, 0.1, 0.7, -0.4, 0.9, 1.5, 0.2, 0.3, -0.6, -0.8, 0.4, 1.1, 0.05];
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] =
                    (0..n).map(|k| bm[i * n + k] * bm[j * n + k]).sum::<f64>() + if i == j { 1.0 } else { 0.0 };
            }
        }
        let x = [1.0, -2.0, 0.5, 3.0];
        let mut b: Vec<f64> = (0..n).map(|i| (0..n).map(|j| a[i * n + j] * x[j]).sum()).collect();
        cholesky_in_place(&mut a, n).unwrap();
        cholesky_solve(&a, n, &mut b);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-13, "{b:?}");
        }
        let mut bad = vec![1.0, 2.0, 2.0, 1.0];
        assert_eq!(cholesky_in_place(&mut bad, 2), Err(NotPositiveDefinite { pivot: 1 }));
        let mut nan = vec![f64::NAN];
        assert!(cholesky_in_place(&mut [f32::INFINITY], 1).is_err());
        assert!(cholesky_in_place(&mut nan, 1).is_err());
    }
}
