//! Tests that write files: every plot kind to SVG and PNG, with and without a font, and data that
//! must not make a plot panic.

use crate::fonts::{FontChoice, NO_FONT_WARNING};
use crate::kinds::{boxes::box_plot_figure, histogram::histogram_figure, lines::line_panels_figure, xy::xy_figure};
use crate::write::{with_ext, write_figure};
use crate::{box_plot, histogram, line_panels, xy_plot, BoxGroup, Panel, PlotOutcome, Series};
use std::path::{Path, PathBuf};

fn tmp_dir(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let dir = std::env::temp_dir().join(format!("ocp-plots-{name}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.len() > 24, "PNG too short");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

fn check_files(out: &PlotOutcome, stem: &Path, size: (u32, u32), names: &[&str]) -> String {
    let svg = with_ext(stem, "svg");
    let png = with_ext(stem, "png");
    assert!(out.written.contains(&svg), "{:?}", out);
    assert!(out.written.contains(&png), "{:?}", out);
    assert_eq!(png_size(&png), size);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..text.len().min(100)]);
    for n in names {
        assert!(text.contains(n), "SVG lacks {n}");
    }
    text
}

fn sine(name: &str, phase: f64, dashed: bool) -> Series {
    let x: Vec<f64> = (0..=500).map(|k| k as f64 * 0.01).collect();
    let y = x.iter().map(|t| (2.0 * t + phase).sin() * 0.8).collect();
    Series { name: name.to_string(), x, y, dashed }
}

fn panels() -> Vec<Panel> {
    vec![
        Panel {
            title: "Joint angles".into(),
            y_label: "q [rad]".into(),
            series: vec![sine("q1", 0.0, false), sine("q1 cmd", 0.3, true), sine("q2", 1.0, false)],
        },
        Panel { title: "Inputs".into(), y_label: "τ [N m]".into(), series: vec![sine("tau1", 2.0, false)] },
    ]
}

#[test]
fn line_panels_write_svg_and_png() {
    let dir = tmp_dir("lines");
    let stem = dir.join("tracking");
    let out = line_panels(&stem, "Tracking <test> & co", "time [s]", &panels());
    assert!(out.warnings.is_empty(), "{:?}", out.warnings);
    let svg = check_files(&out, &stem, (1000, 50 + 2 * 250), &["q1 cmd", "tau1", "time [s]", "Joint angles"]);
    assert!(svg.contains("&lt;test&gt; &amp; co"));
}

#[test]
fn histogram_writes_both() {
    let dir = tmp_dir("hist");
    let stem = dir.join("solve.times");
    let values: Vec<f64> = (0..500).map(|k| 1.0 + ((k * 37 % 101) as f64 / 40.0).powi(2)).collect();
    let out = histogram(&stem, "Solve times", "solve time [ms]", &values, 30, Some((5.0, "control period")));
    assert!(out.warnings.is_empty(), "{:?}", out.warnings);
    check_files(&out, &stem, (900, 550), &["control period", "n = 500", "count"]);
}

#[test]
fn box_plot_writes_both() {
    let dir = tmp_dir("box");
    let stem = dir.join("speedup");
    let group = |label: &str, scale: f64| BoxGroup {
        label: label.into(),
        values: (0..40).map(|k| scale * (1.0 + (k as f64 * 0.77).sin() * 0.3)).chain([scale * 3.0]).collect(),
    };
    let series = vec![
        ("panda".to_string(), vec![group("5", 1.0), group("10", 2.0), group("20", 4.0)]),
        ("snake".to_string(), vec![group("5", 0.5), group("10", 1.2), group("40", 8.0)]),
    ];
    for log_y in [false, true] {
        let stem = with_ext(&stem, if log_y { "log" } else { "lin" });
        let out = box_plot(&stem, "Speed-up", "knots", "speed-up [-]", &series, Some(1.0), log_y);
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
        check_files(&out, &stem, (900, 550), &["panda", "snake", "40"]);
    }
}

#[test]
fn xy_plot_writes_both() {
    let dir = tmp_dir("xy");
    let stem = dir.join("scaling");
    let n: Vec<f64> = (1..=10).map(|k| k as f64 * 2.0).collect();
    let s = |name: &str, p: f64, dashed| Series {
        name: name.into(),
        x: n.clone(),
        y: n.iter().map(|k| 1e-5 * k.powf(p)).collect(),
        dashed,
    };
    let series = vec![s("dense", 3.0, false), s("sparse", 1.5, false), s("O(n)", 1.0, true)];
    for log_y in [false, true] {
        let stem = with_ext(&stem, if log_y { "log" } else { "lin" });
        let out = xy_plot(&stem, "QP solve time", "links", "time [s]", &series, log_y);
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
        check_files(&out, &stem, (900, 550), &["dense", "sparse", "O(n)"]);
    }
}

#[test]
fn no_font_writes_png_without_text_and_warns() {
    let dir = tmp_dir("nofont");
    let figs = [
        ("lines", line_panels_figure("T", "t", &panels()), (1000, 550)),
        ("hist", histogram_figure("H", "x", &[1.0, 2.0, 2.5, 3.0], 4, Some((2.0, "m"))), (900, 550)),
        (
            "box",
            box_plot_figure(
                "B",
                "x",
                "y",
                &[("a".into(), vec![BoxGroup { label: "1".into(), values: vec![1.0, 2.0, 3.0] }])],
                Some(1.0),
                true,
            ),
            (900, 550),
        ),
        ("xy", xy_figure("X", "x", "y", &[sine("s", 0.0, false)], false), (900, 550)),
    ];
    for (name, fig, size) in figs {
        let stem = dir.join(name);
        let out = write_figure(&stem, &fig, FontChoice::NoFont);
        assert!(out.warnings.iter().any(|w| w == NO_FONT_WARNING), "{:?}", out.warnings);
        assert_eq!(out.warnings.len(), 1, "{:?}", out.warnings);
        check_files(&out, &stem, size, &[]);
    }
}

#[test]
fn nan_and_empty_data_do_not_panic() {
    let dir = tmp_dir("nan");
    let nan = Series {
        name: "nan".into(),
        x: vec![f64::NAN, 1.0, 2.0, f64::INFINITY],
        y: vec![1.0, f64::NAN, 3.0, 4.0],
        dashed: true,
    };
    let all_nan = Series { name: "all nan".into(), x: vec![f64::NAN; 3], y: vec![f64::NAN; 3], dashed: false };
    let empty = Series { name: String::new(), x: vec![], y: vec![], dashed: false };
    let short = Series { name: "short".into(), x: vec![0.0, 1.0, 2.0], y: vec![5.0], dashed: false };
    let huge = Series { name: "huge".into(), x: vec![-1e308, 1e308], y: vec![-1e308, 1e308], dashed: false };
    let series = vec![nan, all_nan, empty, short, huge];
    for choice in [FontChoice::System, FontChoice::NoFont] {
        let outs = vec![
            write_figure(&dir.join("l0"), &line_panels_figure("", "", &[]), choice),
            write_figure(
                &dir.join("l1"),
                &line_panels_figure(
                    "t",
                    "x",
                    &[Panel { title: String::new(), y_label: String::new(), series: series.clone() }],
                ),
                choice,
            ),
            write_figure(&dir.join("h0"), &histogram_figure("h", "x", &[], 0, Some((f64::NAN, ""))), choice),
            write_figure(&dir.join("h1"), &histogram_figure("h", "x", &[f64::NAN, 2.0, 2.0], 10, None), choice),
            write_figure(
                &dir.join("h2"),
                &histogram_figure("h", "x", &[1e300, -1e300, 0.0], 3, Some((0.0, "z"))),
                choice,
            ),
            write_figure(&dir.join("b0"), &box_plot_figure("b", "x", "y", &[], None, true), choice),
            write_figure(
                &dir.join("b1"),
                &box_plot_figure(
                    "b",
                    "x",
                    "y",
                    &[("s".into(), vec![BoxGroup { label: "g".into(), values: vec![f64::NAN, -1.0, 0.0] }])],
                    Some(-1.0),
                    true,
                ),
                choice,
            ),
            write_figure(&dir.join("x0"), &xy_figure("x", "x", "y", &series, true), choice),
            write_figure(&dir.join("x1"), &xy_figure("x", "x", "y", &series, false), choice),
            write_figure(&dir.join("x2"), &xy_figure("x", "x", "y", &[], false), choice),
        ];
        for out in outs {
            assert_eq!(out.written.len(), 2, "{:?}", out);
        }
    }
    let out = line_panels(&dir.join("empty"), "", "", &[]);
    assert_eq!(png_size(&with_ext(&dir.join("empty"), "png")), (1000, 300));
    assert_eq!(out.written.len(), 2);
}

#[test]
fn missing_directory_is_a_warning() {
    let stem = std::env::temp_dir().join("ocp-plots-no-such-dir-4711").join("x").join("plot");
    let out = xy_plot(&stem, "t", "x", "y", &[sine("s", 0.0, false)], false);
    assert!(out.written.is_empty());
    assert_eq!(out.warnings.len(), 2, "{:?}", out.warnings);
}
