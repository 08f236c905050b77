//! The layout of the rollout shader's data buffer (binding 3, see the [module docs](super)).

/// Offsets into the data buffer (binding 3), in `f32` elements.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DataLayout {
    /// x_0.
    pub x0: usize,
    /// u_{−1}.
    pub u_prev: usize,
    /// Parameters.
    pub params: usize,
    /// References.
    pub references: usize,
    /// Lower input bounds.
    pub u_lo: usize,
    /// Upper input bounds.
    pub u_hi: usize,
    /// Lower state bounds.
    pub x_lo: usize,
    /// Upper state bounds.
    pub x_hi: usize,
    /// A (row-major `nx × nx`).
    pub a: usize,
    /// B (row-major `nx × nu`).
    pub b: usize,
    /// w.
    pub w: usize,
    /// Total length of the fixed part (feedback rollouts append x̄ and K from here).
    pub len: usize,
}

/// The data buffer's layout for the given sizes (see the [module docs](super)).
pub fn data_layout(nx: usize, nu: usize, np: usize, nr: usize) -> DataLayout {
    let x0 = 0;
    let u_prev = x0 + nx;
    let params = u_prev + nu;
    let references = params + np;
    let u_lo = references + nr;
    let u_hi = u_lo + nu;
    let x_lo = u_hi + nu;
    let x_hi = x_lo + nx;
    let a = x_hi + nx;
    let b = a + nx * nx;
    let w = b + nx * nu;
    DataLayout { x0, u_prev, params, references, u_lo, u_hi, x_lo, x_hi, a, b, w, len: w + nx }
}
