//! The public API from outside the crate: every entry point writes `<stem>.svg` and `<stem>.png`
//! for awkward data (NaN, infinities, empty input, log axes of non-positive values) without
//! panicking, and the only warning a machine may add is the missing-font one.

use ocp_plots::{box_plot, histogram, line_panels, xy_plot, BoxGroup, Panel, PlotOutcome, Series, NO_FONT_WARNING};
use std::path::{Path, PathBuf};

fn tmp_dir(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let dir = std::env::temp_dir().join(format!("ocp-plots-api-{name}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `<stem>.<ext>` (the stem may contain dots of its own).
fn file(stem: &Path, ext: &str) -> PathBuf {
    PathBuf::from(format!("{}.{ext}", stem.display()))
}

/// Both files were written, reported, and non-empty; the SVG is an SVG; no warning but the font one.
fn assert_written(out: &PlotOutcome, stem: &Path) -> String {
    for ext in ["svg", "png"] {
        let path = file(stem, ext);
        assert!(out.written.contains(&path), "{path:?} not in {out:?}");
        assert!(std::fs::metadata(&path).unwrap().len() > 0, "{path:?} is empty");
    }
    assert_eq!(out.written.len(), 2, "{out:?}");
    assert!(out.warnings.iter().all(|w| w == NO_FONT_WARNING), "{:?}", out.warnings);
    let svg = std::fs::read_to_string(file(stem, "svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(100)]);
    svg
}

#[test]
fn histogram_with_nan_values_writes_its_files() {
    let dir = tmp_dir("hist-nan");
    let mut values: Vec<f64> = (0..200).map(|k| (k % 17) as f64 * 0.1).collect();
    values.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::NAN]);
    let stem = dir.join("solve.times");
    let out = histogram(&stem, "Solve times", "solve time [ms]", &values, 20, Some((1.0, "period")));
    let svg = assert_written(&out, &stem);
    // Only the finite values are counted.
    assert!(svg.contains("n = 200"), "legend lacks the finite count");

    let stem = dir.join("all_nan");
    let out = histogram(&stem, "", "", &[f64::NAN; 5], 10, Some((f64::NAN, "nan marker")));
    let svg = assert_written(&out, &stem);
    assert!(!svg.contains("nan marker"), "a non-finite marker is not drawn");
}

#[test]
fn box_plot_of_empty_and_non_positive_groups_writes_its_files() {
    let dir = tmp_dir("box");
    let series = vec![
        ("a".to_string(), vec![BoxGroup { label: "1".into(), values: vec![] }]),
        ("b".to_string(), vec![BoxGroup { label: "2".into(), values: vec![-1.0, 0.0, f64::NAN] }]),
        ("c".to_string(), vec![BoxGroup { label: "2".into(), values: vec![0.5, 1.0, 2.0, 50.0] }]),
    ];
    for log_y in [false, true] {
        let stem = dir.join(if log_y { "log" } else { "lin" });
        let svg = assert_written(&box_plot(&stem, "B", "x", "y", &series, Some(0.0), log_y), &stem);
        assert!(svg.contains("\na\n"), "legend lacks series a");
    }
    let stem = dir.join("none");
    assert_written(&box_plot(&stem, "", "", "", &[], None, true), &stem);
}

#[test]
fn line_and_xy_plots_of_degenerate_series_write_their_files() {
    let dir = tmp_dir("lines");
    let flat = Series { name: "flat".into(), x: vec![0.0, 1.0, 2.0], y: vec![3.0; 3], dashed: false };
    let gaps =
        Series { name: "gaps".into(), x: vec![0.0, 1.0, 2.0, 3.0], y: vec![1.0, f64::NAN, -2.0, 4.0], dashed: true };
    let one = Series { name: "one point".into(), x: vec![5.0], y: vec![5.0], dashed: false };
    let series = vec![flat, gaps, one];
    let panel = Panel { title: "p".into(), y_label: "y".into(), series: series.clone() };
    let stem = dir.join("v1.2.panels");
    let svg = assert_written(&line_panels(&stem, "Panels", "t [s]", &[panel.clone(), panel]), &stem);
    assert!(svg.contains("t [s]") && svg.contains("one point"));
    for log_y in [false, true] {
        let stem = dir.join(if log_y { "xy_log" } else { "xy_lin" });
        assert_written(&xy_plot(&stem, "XY", "n", "t", &series, log_y), &stem);
    }
}

#[test]
fn merge_keeps_files_and_drops_repeated_warnings() {
    let mut all = PlotOutcome::default();
    for k in 0..3 {
        all.merge(PlotOutcome { written: vec![format!("{k}.svg").into()], warnings: vec!["w".into()] });
    }
    assert_eq!(all.written.len(), 3);
    assert_eq!(all.warnings, ["w"]);
}
