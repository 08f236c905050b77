//! Numeric axes: the y transform (linear or log10), data extents, padded axis ranges, and "nice"
//! ticks with their labels for linear and log10 axes.

/// The y transform of an axis: identity, or log10 with non-positive values dropped (NaN).
pub(crate) fn y_map(log_y: bool) -> impl Fn(f64) -> f64 {
    move |y| {
        if !log_y {
            y
        } else if y > 0.0 {
            y.log10()
        } else {
            f64::NAN
        }
    }
}

/// Min and max of the finite values.
pub(crate) fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// An axis range from a data extent: padded by `pad` of the span, widened if degenerate,
/// `default` without data.
pub(crate) fn axis_range(ext: Option<(f64, f64)>, pad: f64, default: (f64, f64)) -> (f64, f64) {
    let Some((lo, hi)) = ext else { return default };
    let span = hi - lo;
    let (lo, hi) = if !span.is_finite() {
        (lo.max(-f64::MAX / 4.0), hi.min(f64::MAX / 4.0))
    } else if span <= f64::EPSILON * lo.abs().max(hi.abs()) || span == 0.0 {
        let d = if lo == 0.0 { 0.5 } else { 0.05 * lo.abs() };
        (lo - d, hi + d)
    } else {
        (lo - pad * span, hi + pad * span)
    };
    if lo < hi && (hi - lo).is_finite() {
        (lo, hi)
    } else {
        default
    }
}

/// A log10 axis range from an extent of log10 values.
pub(crate) fn log_axis_range(ext: Option<(f64, f64)>) -> (f64, f64) {
    match ext {
        Some((lo, hi)) if hi - lo < 1e-9 => (lo - 0.5, hi + 0.5),
        Some((lo, hi)) => {
            let pad = 0.05 * (hi - lo).max(0.5);
            (lo - pad, hi + pad)
        }
        None => (0.0, 1.0),
    }
}

/// "Nice" tick positions (1, 2, 5 × 10^k steps) in `lo..=hi`, about `target` of them, with labels.
/// `min_step` bounds the step from below (1 for counts).
pub(crate) fn linear_ticks(lo: f64, hi: f64, target: usize, min_step: f64) -> Vec<(f64, String)> {
    let span = hi - lo;
    if !(span > 0.0) || !span.is_finite() {
        return Vec::new();
    }
    let raw = (span / target.max(1) as f64).max(min_step);
    let exp = raw.log10().floor();
    let base = 10f64.powf(exp);
    let mult = [1.0, 2.0, 5.0, 10.0].into_iter().find(|m| m * base >= raw * (1.0 - 1e-9)).unwrap_or(10.0);
    let step = mult * base;
    if !(step > 0.0) || !step.is_finite() {
        return Vec::new();
    }
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    if last < first || last - first > 200 {
        return Vec::new();
    }
    let step_exp = step.log10().floor() as i32;
    let mag = lo.abs().max(hi.abs());
    let scientific = !(1e-3..1e5).contains(&mag);
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            let v = if (v / step).abs() < 1e-9 { 0.0 } else { v };
            let label = if v == 0.0 && scientific {
                "0".to_string()
            } else if scientific {
                let digits = (v.abs().log10().floor() as i32 - step_exp).clamp(0, 6) as usize;
                fmt_sci(v, digits)
            } else {
                format!("{:.*}", (-step_exp).max(0) as usize, v)
            };
            (v, label)
        })
        .collect()
}

/// `v` in scientific notation with `digits` decimals, trailing zeros dropped: "2.5e-4", "1e6".
pub(crate) fn fmt_sci(v: f64, digits: usize) -> String {
    let s = format!("{:.*e}", digits, v);
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => format!("{}e{}", m.trim_end_matches('0').trim_end_matches('.'), e),
        _ => s,
    }
}

/// A compact label for a value of a log axis.
pub(crate) fn fmt_compact(v: f64) -> String {
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{:.6}", v);
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        fmt_sci(v, 3)
    }
}

/// Major (labelled) and minor ticks of a log10 axis spanning `lo..=hi` (in log10 units).
pub(crate) fn log_ticks(lo: f64, hi: f64) -> (Vec<(f64, String)>, Vec<f64>) {
    let (mut major, mut minor) = (Vec::new(), Vec::new());
    let span = hi - lo;
    if !(span > 0.0) || !span.is_finite() || span > 400.0 {
        return (major, minor);
    }
    let mults: &[f64] = if span <= 1.2 {
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    } else if span <= 3.5 {
        &[1.0, 2.0, 5.0]
    } else {
        &[1.0]
    };
    let decade_step = ((span / 8.0).ceil() as i64).max(1);
    let (e0, e1) = (lo.floor() as i64, hi.ceil() as i64);
    for e in e0..=e1 {
        for m in 1..10 {
            let m = m as f64;
            let t = e as f64 + m.log10();
            if !(lo - 1e-9..=hi + 1e-9).contains(&t) {
                continue;
            }
            if mults.contains(&m) && (m != 1.0 || e.rem_euclid(decade_step) == 0) {
                major.push((t, fmt_compact(m * 10f64.powi(e as i32))));
            } else if span <= 8.0 {
                minor.push(t);
            }
        }
    }
    (major, minor)
}

/// Ticks for a y axis, linear or log.
pub(crate) fn y_ticks(range: (f64, f64), log_y: bool, target: usize) -> (Vec<(f64, String)>, Vec<f64>) {
    if log_y {
        log_ticks(range.0, range.1)
    } else {
        (linear_ticks(range.0, range.1, target, 0.0), Vec::new())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice() {
        let t = linear_ticks(0.0, 1.0, 5, 0.0);
        let labels: Vec<&str> = t.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(labels, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let t = linear_ticks(0.0, 4e-4, 4, 0.0);
        assert_eq!(t[1].1, "1e-4");
        let (major, _) = log_ticks(-5.0, -1.0);
        let labels: Vec<&str> = major.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(labels, ["1e-5", "1e-4", "0.001", "0.01", "0.1"]);
    }
}
