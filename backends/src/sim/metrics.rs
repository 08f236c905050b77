//! Performance metrics of closed-loop control runs: step-response figures (rise time, overshoot,
//! settling time, steady-state error, IAE, ITAE), their Table 4.3 aggregation over steps and joints,
//! solve-time statistics against the control period, and the cost ratios of eqs. 5.7 and 5.8.
//!
//! Everything here is a pure function on plain slices. Non-finite samples are skipped (a sample is
//! dropped when its time or its value is not finite, and its neighbours are joined across the gap);
//! where nothing usable is left the functions return `None` instead of panicking.

/// How a step response is judged.
#[derive(Clone, Debug, PartialEq)]
pub struct StepRules {
    /// Settling band as a fraction of the step size (default 0.02, i.e. 2 %).
    pub settling_band: f64,
    /// Steady-state error = mean |r − y| over the last `steady_fraction` of the window (default 0.1).
    pub steady_fraction: f64,
    /// Steps smaller than this (|r − y0|) have no rise time / overshoot / settling (default 1e-3).
    pub min_step: f64,
}

impl Default for StepRules {
    fn default() -> Self {
        Self { settling_band: 0.02, steady_fraction: 0.1, min_step: 1e-3 }
    }
}

/// The response of one signal to one step command held over a window.
#[derive(Clone, Debug, PartialEq)]
pub struct StepMetrics {
    /// The signal's value at the start of the window.
    pub initial: f64,
    /// The commanded value.
    pub target: f64,
    /// 10–90 % rise time in seconds (time from first reaching 10 % of the way from `initial` to `target`
    /// until first reaching 90 %); None when 90 % is never reached or the step is below `min_step`.
    pub rise_time: Option<f64>,
    /// Percent overshoot: 100 · max(0, max over the window of (y − target)·sign) / |target − initial|;
    /// 0 when there is none; None for a step below `min_step`.
    pub overshoot_percent: Option<f64>,
    /// Time from the window start after which |y − target| stays within the band; None when not settled by
    /// the end (or the step is below `min_step`).
    pub settling_time: Option<f64>,
    /// Mean |target − y| over the window's last `steady_fraction`.
    pub steady_state_error: f64,
    /// ITAE, eq. 5.27: ∫ (τ − t0) |target − y(τ)| dτ over the window (trapezoid rule).
    pub itae: f64,
    /// IAE: ∫ |target − y| dτ over the window.
    pub iae: f64,
    /// Window length in seconds.
    pub window: f64,
}

impl StepMetrics {
    /// Whether the step was large enough (≥ `min_step`) to have rise time, overshoot and settling time.
    /// A large step always has `overshoot_percent` set, so this is read from it.
    pub fn is_significant(&self) -> bool {
        self.overshoot_percent.is_some()
    }
}

/// Linear interpolation of the instant at which a quantity going from `a` (at `ta`) to `b` (at `tb`)
/// passes `level`; `level` must lie between `a` and `b` with `a != b`.
fn crossing(ta: f64, a: f64, tb: f64, b: f64, level: f64) -> f64 {
    let d = b - a;
    if d == 0.0 {
        return tb;
    }
    let frac = ((level - a) / d).clamp(0.0, 1.0);
    ta + frac * (tb - ta)
}

/// Trapezoid rule over `(t, f)` pairs; intervals that do not move forward in time contribute nothing.
fn trapezoid(points: impl Iterator<Item = (f64, f64)>) -> f64 {
    let mut sum = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    for (t, f) in points {
        if let Some((tp, fp)) = prev {
            let dt = t - tp;
            if dt > 0.0 {
                sum += 0.5 * dt * (f + fp);
            }
        }
        prev = Some((t, f));
    }
    sum
}

/// Metrics of signal `y` sampled at times `t` (increasing) for a step to `target` held over [t0, t1).
/// Samples outside the window are ignored; `initial` is y at the first sample ≥ t0.
/// Returns None when the window holds fewer than two finite samples.
///
/// Samples whose time or value is non-finite are skipped. `t1` may be `+∞` (held to the end of the run);
/// the window then ends at the last sample, and likewise it starts at the first sample when `t0` is `−∞`.
/// A non-finite `target` gives None. Rise and settling instants are interpolated linearly between samples.
pub fn step_metrics(t: &[f64], y: &[f64], target: f64, t0: f64, t1: f64, rules: &StepRules) -> Option<StepMetrics> {
    if !target.is_finite() || t0.is_nan() || t1.is_nan() {
        return None;
    }
    let samples: Vec<(f64, f64)> = t
        .iter()
        .zip(y)
        .map(|(&ti, &yi)| (ti, yi))
        .filter(|&(ti, yi)| ti.is_finite() && yi.is_finite() && ti >= t0 && ti < t1)
        .collect();
    if samples.len() < 2 {
        return None;
    }
    let (first_t, initial) = samples[0];
    let last_t = samples[samples.len() - 1].0;
    let t_start = if t0.is_finite() { t0 } else { first_t };
    let t_end = if t1.is_finite() { t1 } else { last_t };
    let window = t_end - t_start;

    // Integral errors.
    let iae = trapezoid(samples.iter().map(|&(ti, yi)| (ti, (target - yi).abs())));
    let itae = trapezoid(samples.iter().map(|&(ti, yi)| (ti, (ti - t_start) * (target - yi).abs())));

    // Steady-state error over the last fraction of the window (the last sample when that part is empty).
    let fraction = if rules.steady_fraction.is_finite() { rules.steady_fraction.clamp(0.0, 1.0) } else { 0.0 };
    let steady_from = t_end - fraction * window;
    let (sum, n) = samples
        .iter()
        .filter(|&&(ti, _)| ti >= steady_from)
        .fold((0.0, 0usize), |(s, n), &(_, yi)| (s + (target - yi).abs(), n + 1));
    let steady_state_error = if n > 0 { sum / n as f64 } else { (target - samples[samples.len() - 1].1).abs() };

    let step = target - initial;
    let significant = step != 0.0 && step.abs() >= rules.min_step;
    let (rise_time, overshoot_percent, settling_time) = if significant {
        let size = step.abs();
        let sign = step.signum();
        // Progress from `initial` (0) to `target` (1).
        let progress: Vec<(f64, f64)> = samples.iter().map(|&(ti, yi)| (ti, (yi - initial) / step)).collect();
        let first_reach = |level: f64, from: usize| -> Option<(usize, f64)> {
            let i = (from..progress.len()).find(|&i| progress[i].1 >= level)?;
            if i == 0 {
                return Some((0, progress[0].0));
            }
            let (ta, a) = progress[i - 1];
            let (tb, b) = progress[i];
            Some((i, crossing(ta, a, tb, b, level)))
        };
        let rise = first_reach(0.1, 0)
            .and_then(|(i10, t10)| first_reach(0.9, i10.saturating_sub(1)).map(|(_, t90)| (t90 - t10).max(0.0)));

        let peak = samples.iter().map(|&(_, yi)| (yi - target) * sign).fold(f64::NEG_INFINITY, f64::max);
        let overshoot = 100.0 * peak.max(0.0) / size;

        let band = if rules.settling_band.is_finite() { rules.settling_band.abs() * size } else { 0.0 };
        let outside = samples.iter().rposition(|&(_, yi)| (yi - target).abs() > band);
        let settling = match outside {
            None => Some(0.0),
            Some(k) if k + 1 == samples.len() => None,
            Some(k) => {
                let (ta, ya) = samples[k];
                let (tb, yb) = samples[k + 1];
                let ea = ya - target;
                let level = band * ea.signum();
                Some((crossing(ta, ea, tb, yb - target, level) - t_start).max(0.0))
            }
        };
        (rise, Some(overshoot), settling)
    } else {
        (None, None, None)
    };

    Some(StepMetrics {
        initial,
        target,
        rise_time,
        overshoot_percent,
        settling_time,
        steady_state_error,
        itae,
        iae,
        window,
    })
}

/// Per-channel summary over several steps, with Table 4.3's rules.
///
/// A field is NaN when no step contributes a finite value to it (e.g. the rise time when every step was
/// below `min_step`).
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelSummary {
    /// Median steady-state error over the steps.
    pub steady_state_error: f64,
    /// Median rise time, an unreached 90 % counting as the full window.
    pub rise_time: f64,
    /// Median percent overshoot (no overshoot counts as 0).
    pub overshoot_percent: f64,
    /// Median settling time, an unsettled step counting as the full window.
    pub settling_time: f64,
    /// Median ITAE.
    pub itae: f64,
    /// Steps counted (steps below min_step are skipped for rise/overshoot/settling but count for errors).
    pub steps: usize,
    /// Steps whose 90 % was never reached.
    pub unreached: usize,
}

/// Summary of one channel's steps with Table 4.3's rules: medians over the steps, an unreached 90 % or an
/// unsettled step counting as the full window, no overshoot as 0. Steps below `min_step` (recognised by
/// their `overshoot_percent` being None) are left out of rise time, overshoot and settling time.
/// None for no steps.
pub fn summarize_channel(steps: &[StepMetrics]) -> Option<ChannelSummary> {
    if steps.is_empty() {
        return None;
    }
    let nan_if_none = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let significant: Vec<&StepMetrics> = steps.iter().filter(|s| s.is_significant()).collect();
    let sse: Vec<f64> = steps.iter().map(|s| s.steady_state_error).collect();
    let itae: Vec<f64> = steps.iter().map(|s| s.itae).collect();
    let rise: Vec<f64> = significant.iter().map(|s| s.rise_time.unwrap_or(s.window)).collect();
    let over: Vec<f64> = significant.iter().map(|s| s.overshoot_percent.unwrap_or(0.0)).collect();
    let settle: Vec<f64> = significant.iter().map(|s| s.settling_time.unwrap_or(s.window)).collect();
    Some(ChannelSummary {
        steady_state_error: nan_if_none(median(&sse)),
        rise_time: nan_if_none(median(&rise)),
        overshoot_percent: nan_if_none(median(&over)),
        settling_time: nan_if_none(median(&settle)),
        itae: nan_if_none(median(&itae)),
        steps: steps.len(),
        unreached: significant.iter().filter(|s| s.rise_time.is_none()).count(),
    })
}

/// The average over channels of each field (the "Total Average" row).
///
/// Each real field is the mean of its finite values over the channels (NaN when none is finite); the
/// counts `steps` and `unreached` are totals over the channels. None for no channels.
pub fn average_summaries(s: &[ChannelSummary]) -> Option<ChannelSummary> {
    if s.is_empty() {
        return None;
    }
    let mean_of = |f: fn(&ChannelSummary) -> f64| -> f64 {
        let (sum, n) = s.iter().map(f).filter(|v| v.is_finite()).fold((0.0, 0usize), |(a, n), v| (a + v, n + 1));
        if n > 0 {
            sum / n as f64
        } else {
            f64::NAN
        }
    };
    Some(ChannelSummary {
        steady_state_error: mean_of(|c| c.steady_state_error),
        rise_time: mean_of(|c| c.rise_time),
        overshoot_percent: mean_of(|c| c.overshoot_percent),
        settling_time: mean_of(|c| c.settling_time),
        itae: mean_of(|c| c.itae),
        steps: s.iter().map(|c| c.steps).sum(),
        unreached: s.iter().map(|c| c.unreached).sum(),
    })
}

/// The finite values of `v`, sorted ascending.
fn sorted_finite(v: &[f64]) -> Vec<f64> {
    let mut w: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    w.sort_by(f64::total_cmp);
    w
}

/// Median of the finite values of `v` (the mean of the two middle ones for an even count); None if none.
pub fn median(v: &[f64]) -> Option<f64> {
    percentile(v, 50.0)
}

/// The `p`-th percentile (p in [0, 100]) of the finite values of `v`, interpolating linearly between
/// order statistics (rank p/100 · (n − 1), as NumPy's default). None when there are no finite values or
/// `p` is outside [0, 100] or NaN.
pub fn percentile(v: &[f64], p: f64) -> Option<f64> {
    if !(0.0..=100.0).contains(&p) {
        return None;
    }
    let w = sorted_finite(v);
    if w.is_empty() {
        return None;
    }
    let rank = p / 100.0 * (w.len() - 1) as f64;
    let lo = rank.floor() as usize;
    let hi = rank.ceil() as usize;
    if lo == hi {
        return Some(w[lo]);
    }
    let frac = rank - lo as f64;
    Some(w[lo] + frac * (w[hi] - w[lo]))
}

/// Statistics of per-step solve times against the control period.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveTimeStats {
    /// Number of finite solve times counted.
    pub count: usize,
    /// Median solve time.
    pub median: f64,
    /// 99th percentile (linear interpolation).
    pub p99: f64,
    /// Longest solve time.
    pub max: f64,
    /// Mean solve time.
    pub mean: f64,
    /// Steps whose solve took longer than the period.
    pub overruns: usize,
    /// The control period the times are judged against.
    pub period: f64,
}

/// Statistics of the finite solve times in `times` (same unit as `period`). None when there is no finite
/// time or `period` is not a finite positive number.
pub fn solve_time_stats(times: &[f64], period: f64) -> Option<SolveTimeStats> {
    if !(period > 0.0) || !period.is_finite() {
        return None;
    }
    let w = sorted_finite(times);
    if w.is_empty() {
        return None;
    }
    let count = w.len();
    Some(SolveTimeStats {
        count,
        median: percentile(&w, 50.0)?,
        p99: percentile(&w, 99.0)?,
        max: w[count - 1],
        mean: w.iter().sum::<f64>() / count as f64,
        overruns: w.iter().filter(|&&x| x > period).count(),
        period,
    })
}

/// Ratio of two costs with the rules shared by eqs. 5.7 and 5.8.
fn cost_ratio(num: f64, den: f64) -> Option<f64> {
    if num.is_finite() && den.is_finite() && den > 0.0 {
        Some(num / den)
    } else {
        None
    }
}

/// Eq. 5.7: actual cost of a run over that of a baseline run; None when either is non-finite or the baseline is ≤ 0.
pub fn actual_cost_ratio(cost: f64, baseline: f64) -> Option<f64> {
    cost_ratio(cost, baseline)
}

/// Eq. 5.8: actual cost with model error over the cost without; same rules.
pub fn normalized_cost(with_error: f64, without_error: f64) -> Option<f64> {
    cost_ratio(with_error, without_error)
}

/// Integrated tracking error ∫ |r(t) − y(t)| dt of a whole run with a time-varying reference (trapezoid).
///
/// Samples where any of `t`, `y`, `r` is non-finite are skipped; extra entries of a longer slice are
/// ignored. 0 with fewer than two usable samples.
pub fn integrated_abs_error(t: &[f64], y: &[f64], r: &[f64]) -> f64 {
    trapezoid(
        t.iter()
            .zip(y)
            .zip(r)
            .filter(|&((ti, yi), ri)| ti.is_finite() && yi.is_finite() && ri.is_finite())
            .map(|((&ti, &yi), &ri)| (ti, (ri - yi).abs())),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 1 kHz sample period (`grid` divides by 1000 so that whole-millisecond times are exact).
    const DT: f64 = 1e-3;

    fn rel_close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-12)
    }

    fn assert_rel(a: f64, b: f64, tol: f64, what: &str) {
        assert!(rel_close(a, b, tol), "{what}: got {a}, expected {b} (rel tol {tol})");
    }

    /// Times 0, DT, …, T (inclusive) and the window end just past T so the last sample is inside.
    fn grid(t_end: f64) -> (Vec<f64>, f64) {
        let n = (t_end / DT).round() as usize;
        ((0..=n).map(|i| i as f64 / 1000.0).collect(), t_end + 0.5 * DT)
    }

    fn second_order(t: f64, zeta: f64, omega: f64) -> f64 {
        let s = (1.0 - zeta * zeta).sqrt();
        let wd = omega * s;
        1.0 - (-zeta * omega * t).exp() * ((wd * t).cos() + zeta / s * (wd * t).sin())
    }

    #[test]
    fn first_order_response_matches_closed_forms() {
        let tau = 0.5;
        let big_t = 5.0;
        let (t, t1) = grid(big_t);
        let y: Vec<f64> = t.iter().map(|&ti| 1.0 - (-ti / tau).exp()).collect();
        let m = step_metrics(&t, &y, 1.0, 0.0, t1, &StepRules::default()).unwrap();
        assert_eq!(m.initial, 0.0);
        assert_eq!(m.target, 1.0);
        assert_rel(m.rise_time.unwrap(), tau * 9f64.ln(), 1e-3, "rise time");
        assert_eq!(m.overshoot_percent, Some(0.0));
        assert_rel(m.settling_time.unwrap(), tau * 50f64.ln(), 1e-3, "settling time");
        let e = (-big_t / tau).exp();
        assert_rel(m.iae, tau * (1.0 - e), 1e-4, "IAE");
        assert_rel(m.itae, tau * tau * (1.0 - e * (1.0 + big_t / tau)), 1e-4, "ITAE");
        // Mean of e^{−t/τ} over the last 10 % of [0, T].
        let from = 0.9 * big_t;
        let sse = tau * ((-from / tau).exp() - e) / (big_t - from);
        assert_rel(m.steady_state_error, sse, 1e-2, "steady-state error");
        assert_rel(m.window, big_t, 1e-3, "window");
    }

    #[test]
    fn rise_time_barely_depends_on_sample_rate() {
        let tau = 0.5;
        let t: Vec<f64> = (0..=100).map(|i| i as f64 * 0.05).collect();
        let y: Vec<f64> = t.iter().map(|&ti| 1.0 - (-ti / tau).exp()).collect();
        let m = step_metrics(&t, &y, 1.0, 0.0, 5.01, &StepRules::default()).unwrap();
        assert_rel(m.rise_time.unwrap(), tau * 9f64.ln(), 1e-2, "coarse rise time");
        assert_rel(m.settling_time.unwrap(), tau * 50f64.ln(), 2e-2, "coarse settling time");
    }

    #[test]
    fn underdamped_overshoot_and_mirrored_step() {
        let (zeta, omega) = (0.3, 4.0);
        let (t, t1) = grid(20.0);
        let up: Vec<f64> = t.iter().map(|&ti| second_order(ti, zeta, omega)).collect();
        let expected = 100.0 * (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
        let rules = StepRules::default();
        let mu = step_metrics(&t, &up, 1.0, 0.0, t1, &rules).unwrap();
        assert_rel(mu.overshoot_percent.unwrap(), expected, 1e-3, "overshoot up");

        // Downward step from 3 to 1: y = 3 − 2·(unit response).
        let down: Vec<f64> = up.iter().map(|&v| 3.0 - 2.0 * v).collect();
        let md = step_metrics(&t, &down, 1.0, 0.0, t1, &rules).unwrap();
        assert_eq!(md.initial, 3.0);
        assert_rel(md.overshoot_percent.unwrap(), expected, 1e-3, "overshoot down");
        assert_rel(md.rise_time.unwrap(), mu.rise_time.unwrap(), 1e-9, "rise mirrored");
        assert_rel(md.settling_time.unwrap(), mu.settling_time.unwrap(), 1e-9, "settling mirrored");
        assert_rel(md.iae, 2.0 * mu.iae, 1e-9, "IAE mirrored");
        assert_rel(md.itae, 2.0 * mu.itae, 1e-9, "ITAE mirrored");
        // Settling must lie before the envelope bound e^{−ζωt}/√(1−ζ²) = 0.02.
        let bound = (0.02 * (1.0 - zeta * zeta).sqrt()).ln() / (-zeta * omega);
        assert!(mu.settling_time.unwrap() <= bound + DT);
        assert!(mu.settling_time.unwrap() > 0.5 * bound);
    }

    #[test]
    fn window_selection_uses_samples_in_window_only() {
        // A step at t = 2 in a longer record: before it the signal sits at 0.
        let (t, _) = grid(7.0);
        let tau = 0.5;
        let y: Vec<f64> = t.iter().map(|&ti| if ti < 2.0 { 0.0 } else { 1.0 - (-(ti - 2.0) / tau).exp() }).collect();
        let m = step_metrics(&t, &y, 1.0, 2.0, 7.0 + 0.5 * DT, &StepRules::default()).unwrap();
        assert_eq!(m.initial, 0.0);
        assert_rel(m.rise_time.unwrap(), tau * 9f64.ln(), 1e-3, "rise time");
        assert_rel(m.settling_time.unwrap(), tau * 50f64.ln(), 1e-3, "settling from window start");
        let e = (-5.0 / tau).exp();
        assert_rel(m.itae, tau * tau * (1.0 - e * (1.0 + 5.0 / tau)), 1e-4, "ITAE from t0");
    }

    #[test]
    fn unreached_step_and_channel_summary() {
        let (t, _) = grid(20.0);
        // Only ever gets halfway: y = 0.5 (1 − e^{−t}).
        let y: Vec<f64> = t.iter().map(|&ti| 0.5 * (1.0 - (-ti).exp())).collect();
        let rules = StepRules::default();
        let m = step_metrics(&t, &y, 1.0, 0.0, 20.0, &rules).unwrap();
        assert_eq!(m.rise_time, None);
        assert_eq!(m.settling_time, None);
        assert_eq!(m.overshoot_percent, Some(0.0));
        assert_rel(m.window, 20.0, 1e-12, "window");
        assert_rel(m.steady_state_error, 0.5, 1e-6, "steady-state error");

        let reached = StepMetrics {
            initial: 0.0,
            target: 1.0,
            rise_time: Some(1.0),
            overshoot_percent: Some(10.0),
            settling_time: Some(3.0),
            steady_state_error: 0.01,
            itae: 2.0,
            iae: 1.0,
            window: 20.0,
        };
        let s = summarize_channel(&[m.clone(), m.clone(), reached.clone()]).unwrap();
        assert_eq!(s.rise_time, 20.0);
        assert_eq!(s.settling_time, 20.0);
        assert_eq!(s.overshoot_percent, 0.0);
        assert_eq!(s.steps, 3);
        assert_eq!(s.unreached, 2);
        assert_rel(s.steady_state_error, 0.5, 1e-6, "median sse");

        // Two reached, one unreached: the median is the reached ones' larger value.
        let other =
            StepMetrics { rise_time: Some(2.0), overshoot_percent: Some(30.0), settling_time: None, ..reached.clone() };
        let s2 = summarize_channel(&[m.clone(), reached.clone(), other]).unwrap();
        assert_eq!(s2.rise_time, 2.0);
        assert_eq!(s2.overshoot_percent, 10.0);
        assert_eq!(s2.settling_time, 20.0);
        assert_eq!(s2.unreached, 1);

        // A step below min_step counts for errors only.
        let small = StepMetrics {
            rise_time: None,
            overshoot_percent: None,
            settling_time: None,
            steady_state_error: 0.03,
            itae: 5.0,
            ..reached.clone()
        };
        let s3 = summarize_channel(&[reached.clone(), small]).unwrap();
        assert_eq!(s3.rise_time, 1.0);
        assert_eq!(s3.overshoot_percent, 10.0);
        assert_eq!(s3.unreached, 0);
        assert_eq!(s3.steps, 2);
        assert_rel(s3.steady_state_error, 0.02, 1e-12, "median of 0.01, 0.03");
        assert_rel(s3.itae, 3.5, 1e-12, "median of 2, 5");

        assert_eq!(summarize_channel(&[]), None);

        let avg = average_summaries(&[s.clone(), s3.clone()]).unwrap();
        assert_rel(avg.rise_time, 10.5, 1e-12, "average rise");
        assert_rel(avg.overshoot_percent, 5.0, 1e-12, "average overshoot");
        assert_eq!(avg.steps, 5);
        assert_eq!(avg.unreached, 2);
        assert_eq!(average_summaries(&[]), None);
    }

    #[test]
    fn median_and_percentile_hand_checked() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[f64::NAN, 1.0, f64::INFINITY]), Some(1.0));
        assert_eq!(median(&[]), None);
        assert_eq!(median(&[f64::NAN]), None);
        let v = [3.0, 1.0, 2.0, 4.0];
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 25.0), Some(1.75));
        assert_eq!(percentile(&v, 50.0), Some(2.5));
        assert_eq!(percentile(&v, 100.0), Some(4.0));
        assert_eq!(percentile(&[10.0, 20.0], 30.0), Some(13.0));
        assert_eq!(percentile(&v, 101.0), None);
        assert_eq!(percentile(&v, f64::NAN), None);
        assert_eq!(percentile(&[f64::NAN], 50.0), None);
    }

    #[test]
    fn nan_samples_do_not_panic() {
        let (t, t1) = grid(5.0);
        let tau = 0.5;
        let mut y: Vec<f64> = t.iter().map(|&ti| 1.0 - (-ti / tau).exp()).collect();
        for i in (7..y.len()).step_by(97) {
            y[i] = f64::NAN;
        }
        let mut tt = t.clone();
        tt[500] = f64::NAN;
        y[1000] = f64::INFINITY;
        let m = step_metrics(&tt, &y, 1.0, 0.0, t1, &StepRules::default()).unwrap();
        assert_rel(m.rise_time.unwrap(), tau * 9f64.ln(), 1e-3, "rise time with gaps");
        assert!(m.iae.is_finite() && m.itae.is_finite() && m.steady_state_error.is_finite());

        let all_nan = vec![f64::NAN; t.len()];
        assert_eq!(step_metrics(&t, &all_nan, 1.0, 0.0, t1, &StepRules::default()), None);
        assert_eq!(step_metrics(&t, &y, f64::NAN, 0.0, t1, &StepRules::default()), None);
        assert_eq!(step_metrics(&t, &y, 1.0, f64::NAN, t1, &StepRules::default()), None);
        assert_eq!(step_metrics(&t, &y, 1.0, 0.0, 0.0005, &StepRules::default()), None);
        assert_eq!(step_metrics(&[], &[], 1.0, 0.0, 1.0, &StepRules::default()), None);
        let weird = StepRules { settling_band: f64::NAN, steady_fraction: f64::NAN, min_step: f64::NAN };
        let _ = step_metrics(&t, &y, 1.0, 0.0, f64::INFINITY, &weird);
        let m_inf = step_metrics(&t, &y, 1.0, f64::NEG_INFINITY, f64::INFINITY, &StepRules::default()).unwrap();
        assert_rel(m_inf.window, 5.0, 1e-12, "open window");

        assert!(integrated_abs_error(&[0.0, f64::NAN, 1.0], &[0.0, 1.0, 0.0], &[1.0, 1.0, f64::NAN]).abs() < 1e-15);
        let _ = summarize_channel(&[StepMetrics {
            initial: f64::NAN,
            target: 1.0,
            rise_time: Some(f64::NAN),
            overshoot_percent: Some(f64::NAN),
            settling_time: None,
            steady_state_error: f64::NAN,
            itae: f64::INFINITY,
            iae: 0.0,
            window: f64::NAN,
        }]);
        assert_eq!(solve_time_stats(&[f64::NAN], 1.0), None);
        assert_eq!(solve_time_stats(&[1.0], f64::NAN), None);
    }

    #[test]
    fn small_steps_have_no_rise_overshoot_or_settling() {
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        let y = vec![0.0; t.len()];
        let m = step_metrics(&t, &y, 5e-4, 0.0, 1.0, &StepRules::default()).unwrap();
        assert_eq!(m.rise_time, None);
        assert_eq!(m.overshoot_percent, None);
        assert_eq!(m.settling_time, None);
        assert_rel(m.steady_state_error, 5e-4, 1e-12, "steady-state error");
        assert_rel(m.iae, 5e-4 * 0.99, 1e-9, "IAE");
        let s = summarize_channel(&[m]).unwrap();
        assert!(s.rise_time.is_nan() && s.overshoot_percent.is_nan() && s.settling_time.is_nan());
        assert_eq!(s.steps, 1);
        assert_eq!(s.unreached, 0);
    }

    #[test]
    fn solve_time_stats_hand_checked() {
        // 1, 2, …, 100 (ms) against a 95 ms period, with junk that must be skipped.
        let mut times: Vec<f64> = (1..=100).map(f64::from).collect();
        times.push(f64::NAN);
        times.insert(10, f64::INFINITY);
        let s = solve_time_stats(&times, 95.0).unwrap();
        assert_eq!(s.count, 100);
        assert_eq!(s.overruns, 5);
        assert_rel(s.p99, 99.01, 1e-12, "p99");
        assert_eq!(s.median, 50.5);
        assert_eq!(s.mean, 50.5);
        assert_eq!(s.max, 100.0);
        assert_eq!(s.period, 95.0);
        // A time equal to the period is not an overrun.
        let s2 = solve_time_stats(&[1.0, 2.0, 2.0, 3.0], 2.0).unwrap();
        assert_eq!(s2.overruns, 1);
        assert_rel(s2.p99, 2.97, 1e-12, "p99 small");
        assert_eq!(solve_time_stats(&[], 1.0), None);
        assert_eq!(solve_time_stats(&[1.0], 0.0), None);
    }

    #[test]
    fn cost_ratios_and_integrated_error() {
        assert_eq!(actual_cost_ratio(3.0, 2.0), Some(1.5));
        assert_eq!(actual_cost_ratio(3.0, 0.0), None);
        assert_eq!(actual_cost_ratio(3.0, -1.0), None);
        assert_eq!(actual_cost_ratio(f64::NAN, 1.0), None);
        assert_eq!(actual_cost_ratio(1.0, f64::INFINITY), None);
        assert_eq!(normalized_cost(5.0, 4.0), Some(1.25));
        assert_eq!(normalized_cost(5.0, f64::NAN), None);

        // r = sin t, y = 0 over [0, π]: ∫ |sin t| dt = 2.
        let n = 10_000;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 * std::f64::consts::PI / n as f64).collect();
        let r: Vec<f64> = t.iter().map(|&ti| ti.sin()).collect();
        let y = vec![0.0; t.len()];
        assert_rel(integrated_abs_error(&t, &y, &r), 2.0, 1e-6, "∫|sin|");
        // r = 1, y = t over [0, 2]: ∫ |1 − t| dt = 1 (the kink at 1 lies on a sample).
        let t2 = [0.0, 0.5, 1.0, 1.5, 2.0];
        assert_rel(integrated_abs_error(&t2, &t2, &[1.0; 5]), 1.0, 1e-12, "∫|1−t|");
        assert_eq!(integrated_abs_error(&[], &[], &[]), 0.0);
    }
}
