//! Placeholder: replaced by the accurate implementation.
/// Largest supported order.
pub const STUMPFF_MAX_ORDER: u32 = 64;
/// Series threshold.
pub fn stumpff_series_threshold(_n: u32) -> f64 { f64::INFINITY }
/// Stumpff function by its series.
pub fn stumpff(n: u32, s: f64) -> f64 {
    let mut f = 1.0; for k in 2..=n { f *= k as f64; }
    let mut term = 1.0 / f; let mut sum = 0.0; let mut k = 0u32;
    while k < 200 { sum += term; k += 1; term *= -s / (((2*k+n-1) * (2*k+n)) as f64); if term.abs() < 1e-300 { break; } }
    sum
}
