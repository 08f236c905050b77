//! Gauss–Legendre quadrature: nodes and weights on `[−1, 1]`, and a numeric integrator.
//!
//! The `n` nodes are the roots of the Legendre polynomial `P_n`, found by Newton's method on the
//! three-term recurrence `k P_k = (2k−1) x P_{k−1} − (k−1) P_{k−2}` from Tricomi's initial guess
//! `x_i ≈ (1 − (n−1)/(8n³)) cos(π (i − 1/4)/(n + 1/2))`; the weights are
//! `w_i = 2 (1 − x_i²) / (n P_{n−1}(x_i))²`.
//!
//! Plain `f64` gets the nodes to within an ulp but not the weights near `±1`: there the weight is
//! sensitive to the root's position (`d ln w/dx = −2x/(1−x²)`), and `P_n` near a root is only known
//! to an absolute error of a few ulp of `P_{n−1}`, which costs up to `~1e-13` relative at
//! `n = 256`. So each `f64` root is polished by a Newton step in double-double arithmetic (an
//! unevaluated sum of two `f64`s, ~106 bits), and the weight is evaluated at the polished root in
//! double-double too: nodes come out correctly rounded (or within an ulp) and weights within a
//! few ulp for `n` up to several hundred. Only the non-negative half is computed; the other half
//! is mirrored, so the rule is exactly symmetric (and the middle node of an odd rule is exactly
//! 0). An `n`-point rule integrates polynomials of degree up to `2n − 1` exactly.

/// Nodes (ascending, on `[−1, 1]`) and weights of the `n`-point Gauss–Legendre rule (`O(n²)`
/// work); `n = 0`
/// gives two empty vectors.
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    if n == 0 {
        return (nodes, weights);
    }
    let nf = n as f64;
    let scale = 1.0 - (nf - 1.0) / (8.0 * nf * nf * nf);
    for i in 0..n / 2 {
        // Root i+1 counted from the right end (largest first).
        let mut x = scale * (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        for _ in 0..100 {
            let (p, d) = legendre_with_derivative(n, x);
            let dx = p / d;
            x -= dx;
            if dx.abs() <= 1e-15 * x.abs().max(1e-3) {
                break;
            }
        }
        let (x, w) = polish(n, x);
        nodes[n - 1 - i] = x;
        nodes[i] = -x;
        weights[n - 1 - i] = w;
        weights[i] = w;
    }
    if n % 2 == 1 {
        nodes[n / 2] = 0.0;
        weights[n / 2] = polish(n, 0.0).1;
    }
    (nodes, weights)
}

/// `(P_n(x), P_n'(x))` by the three-term recurrence (`n ≥ 1`, `|x| < 1`).
fn legendre_with_derivative(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0f64, x);
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    // (1−x)(1+x) instead of 1−x² avoids cancellation near ±1 (1−x is exact there).
    let d = n as f64 * (p0 - x * p1) / ((1.0 - x) * (1.0 + x));
    (p1, d)
}

/// Polishes an `f64` root `x` of `P_n` in double-double and returns the rounded root and its
/// weight `2 (1 − x²) / (n P_{n−1}(x))²`.
fn polish(n: usize, x: f64) -> (f64, f64) {
    let nf = n as f64;
    let mut xd = Dd::from(x);
    for _ in 0..2 {
        let (q0, q1) = legendre_dd(n, xd);
        let xh = xd.hi;
        let d = nf * (q0.hi - xh * q1.hi) / ((1.0 - xh) * (1.0 + xh));
        if d == 0.0 || !d.is_finite() {
            break;
        }
        xd = xd.add(Dd::from(-q1.hi / d));
    }
    let (q0, _) = legendre_dd(n, xd);
    let one = Dd::from(1.0);
    let omx2 = one.add(xd.neg()).mul(one.add(xd));
    let np = q0.mul(Dd::from(nf));
    let w = omx2.mul(Dd::from(2.0)).div(np.mul(np));
    (xd.hi, w.hi)
}

/// `(P_{n−1}(x), P_n(x))` by the three-term recurrence in double-double (`n ≥ 1`).
fn legendre_dd(n: usize, x: Dd) -> (Dd, Dd) {
    let (mut p0, mut p1) = (Dd::from(1.0), x);
    for k in 2..=n {
        let kf = k as f64;
        let a = x.mul(p1).mul(Dd::from(2.0 * kf - 1.0));
        let b = p0.mul(Dd::from(kf - 1.0));
        let p2 = a.add(b.neg()).div(Dd::from(kf));
        p0 = p1;
        p1 = p2;
    }
    (p0, p1)
}

/// A double-double number `hi + lo` with `|lo| ≤ ulp(hi)/2` (about 106 significant bits).
#[derive(Clone, Copy, Debug)]
struct Dd {
    hi: f64,
    lo: f64,
}

impl Dd {
    fn from(x: f64) -> Dd {
        Dd { hi: x, lo: 0.0 }
    }

    /// Exact `a + b` as a double-double (Knuth's two-sum).
    fn two_sum(a: f64, b: f64) -> Dd {
        let s = a + b;
        let bb = s - a;
        Dd { hi: s, lo: (a - (s - bb)) + (b - bb) }
    }

    /// Exact `a + b` when `|a| ≥ |b|`.
    fn quick_two_sum(a: f64, b: f64) -> Dd {
        let s = a + b;
        Dd { hi: s, lo: b - (s - a) }
    }

    fn neg(self) -> Dd {
        Dd { hi: -self.hi, lo: -self.lo }
    }

    fn add(self, o: Dd) -> Dd {
        let s = Dd::two_sum(self.hi, o.hi);
        let t = Dd::two_sum(self.lo, o.lo);
        let u = Dd::quick_two_sum(s.hi, s.lo + t.hi);
        Dd::quick_two_sum(u.hi, u.lo + t.lo)
    }

    fn mul(self, o: Dd) -> Dd {
        let p = self.hi * o.hi;
        let e = self.hi.mul_add(o.hi, -p) + (self.hi * o.lo + self.lo * o.hi);
        Dd::quick_two_sum(p, e)
    }

    fn div(self, o: Dd) -> Dd {
        let q1 = self.hi / o.hi;
        let r = self.add(o.mul(Dd::from(q1)).neg());
        let q2 = r.hi / o.hi;
        let r = r.add(o.mul(Dd::from(q2)).neg());
        let q3 = r.hi / o.hi;
        Dd::quick_two_sum(q1, q2).add(Dd::from(q3))
    }
}

/// `∫_lo^hi f(t) dt` by the `n`-point Gauss–Legendre rule (0 for `n = 0`). Computes the rule on
/// each call; use [`GaussLegendre`] to reuse it.
pub fn integrate_numeric(f: impl Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> f64 {
    GaussLegendre::new(n).integrate(f, lo, hi)
}

/// A cached `n`-point Gauss–Legendre rule.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussLegendre {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl GaussLegendre {
    /// The `n`-point rule (see [`gauss_legendre`]).
    pub fn new(n: usize) -> GaussLegendre {
        let (nodes, weights) = gauss_legendre(n);
        GaussLegendre { nodes, weights }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True for the empty (0-point) rule.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Nodes on `[−1, 1]`, ascending.
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// Weights, in node order (they sum to 2).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// `∫_lo^hi f(t) dt ≈ (hi−lo)/2 Σ w_i f((lo+hi)/2 + (hi−lo)/2 t_i)`.
    pub fn integrate(&self, f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
        let mid = 0.5 * (lo + hi);
        let half = 0.5 * (hi - lo);
        let s: f64 = self.nodes.iter().zip(&self.weights).map(|(&t, &w)| w * f(mid + half * t)).sum();
        half * s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIZES: [usize; 13] = [1, 2, 3, 4, 5, 7, 8, 16, 33, 64, 100, 256, 1000];

    #[test]
    fn empty_rule() {
        let (x, w) = gauss_legendre(0);
        assert!(x.is_empty() && w.is_empty());
        assert_eq!(integrate_numeric(|t| t, 0.0, 1.0, 0), 0.0);
        assert!(GaussLegendre::new(0).is_empty());
    }

    #[test]
    fn known_small_rules() {
        let (x, w) = gauss_legendre(1);
        assert_eq!((x[0], w[0]), (0.0, 2.0));
        let (x, w) = gauss_legendre(2);
        let r = 1.0 / 3f64.sqrt();
        assert!((x[0] + r).abs() < 2e-16 && (x[1] - r).abs() < 2e-16, "{x:?}");
        assert!((w[0] - 1.0).abs() < 1e-15 && (w[1] - 1.0).abs() < 1e-15);
        let (x, w) = gauss_legendre(3);
        let r = (0.6f64).sqrt();
        assert!((x[0] + r).abs() < 2e-16 && x[1] == 0.0 && (x[2] - r).abs() < 2e-16);
        assert!((w[0] - 5.0 / 9.0).abs() < 1e-15 && (w[1] - 8.0 / 9.0).abs() < 1e-15);
    }

    #[test]
    fn weights_sum_to_two_and_nodes_are_symmetric_and_ascending() {
        for n in SIZES {
            let (x, w) = gauss_legendre(n);
            assert_eq!(x.len(), n);
            let s: f64 = w.iter().sum();
            assert!((s - 2.0).abs() < 1e-14, "n = {n}: Σw = {s}");
            for i in 0..n {
                assert_eq!(x[i], -x[n - 1 - i]);
                assert_eq!(w[i], w[n - 1 - i]);
                assert!(w[i] > 0.0);
                assert!(x[i].abs() < 1.0);
            }
            assert!(x.windows(2).all(|p| p[0] < p[1]), "n = {n}: not ascending");
        }
    }

    #[test]
    fn exact_on_monomials_up_to_degree_2n_minus_1() {
        for n in SIZES {
            let (x, w) = gauss_legendre(n);
            for d in 0..2 * n {
                let q: f64 = x.iter().zip(&w).map(|(&t, &wi)| wi * t.powi(d as i32)).sum();
                let exact = if d % 2 == 1 { 0.0 } else { 2.0 / (d as f64 + 1.0) };
                assert!(
                    (q - exact).abs() <= 1e-14 * (1.0 + exact.abs()) + 1e-13 * exact.abs(),
                    "n = {n}, degree {d}: {q} vs {exact}"
                );
            }
            // And not exact at degree 2n.
            let d = 2 * n;
            let q: f64 = x.iter().zip(&w).map(|(&t, &wi)| wi * t.powi(d as i32)).sum();
            assert!((q - 2.0 / (d as f64 + 1.0)).abs() > 1e-15 || n > 16);
        }
    }

    #[test]
    fn nodes_are_roots() {
        for n in SIZES {
            let (x, _) = gauss_legendre(n);
            for &t in &x {
                let (p, d) = legendre_with_derivative(n, t);
                // |P_n(t)| / |P_n'(t)| is the remaining Newton step.
                assert!((p / d).abs() < 4e-16, "n = {n}: residual step {}", p / d);
            }
        }
    }

    #[test]
    fn smooth_integrands() {
        let gl = GaussLegendre::new(64);
        let v = gl.integrate(f64::sin, 0.0, std::f64::consts::PI);
        assert!((v - 2.0).abs() < 1e-15);
        let v = integrate_numeric(f64::exp, -1.0, 2.0, 30);
        assert!((v - (2f64.exp() - (-1f64).exp())).abs() < 1e-14);
        let v = integrate_numeric(|t| (20.0 * t).cos(), 0.0, 1.0, 64);
        assert!((v - 20f64.sin() / 20.0).abs() < 1e-15);
        let gl = GaussLegendre::new(256);
        let v = gl.integrate(|t| 1.0 / (1.0 + t * t), 0.0, 1.0);
        assert!((v - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    }
}
