//! The public data types: what a caller plots ([`Series`], [`Panel`], [`BoxGroup`]) and what a
//! plot call returns ([`PlotOutcome`]).

use std::path::PathBuf;

/// One line of a plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label (an empty name leaves the series out of the legend).
    pub name: String,
    /// x values (paired with `y`; extra values of the longer one are ignored).
    pub x: Vec<f64>,
    /// y values.
    pub y: Vec<f64>,
    /// dashed (commands, references)
    pub dashed: bool,
}

/// One panel (own y axis) of a stacked figure sharing the x axis.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Panel title, shown above the panel (may be empty).
    pub title: String,
    /// y-axis label, with units.
    pub y_label: String,
    /// The lines of the panel.
    pub series: Vec<Series>,
}

/// Files written and warnings.
#[derive(Clone, Debug, Default)]
pub struct PlotOutcome {
    /// The files written, SVG and PNG.
    pub written: Vec<PathBuf>,
    /// Problems that did not stop the run (a missing font, a failed write), each once.
    pub warnings: Vec<String>,
}

impl PlotOutcome {
    /// Appends another outcome's files and its warnings not already present.
    pub fn merge(&mut self, other: PlotOutcome) {
        self.written.extend(other.written);
        for w in other.warnings {
            self.warn(w);
        }
    }

    /// Adds a warning unless it is already there.
    pub(crate) fn warn(&mut self, w: String) {
        if !self.warnings.contains(&w) {
            self.warnings.push(w);
        }
    }
}

/// One box of a box plot: label and values (quartiles box, median marker, whiskers to the furthest
/// points within 1.5 IQR, outliers as points — the dissertation's convention).
#[derive(Clone, Debug)]
pub struct BoxGroup {
    /// Category label on the x axis (groups with the same label in different series share a slot).
    pub label: String,
    /// The sample; non-finite values are ignored.
    pub values: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::NO_FONT_WARNING;

    #[test]
    fn merge_dedups_warnings() {
        let mut a = PlotOutcome { written: vec!["a.svg".into()], warnings: vec![NO_FONT_WARNING.into()] };
        a.merge(PlotOutcome { written: vec!["b.svg".into()], warnings: vec![NO_FONT_WARNING.into(), "other".into()] });
        assert_eq!(a.written.len(), 2);
        assert_eq!(a.warnings, vec![NO_FONT_WARNING.to_string(), "other".to_string()]);
    }
}
