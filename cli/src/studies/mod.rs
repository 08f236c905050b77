//! The closed-loop studies of `ocp experiment` (chapters 5 and 6): each runs controllers against
//! simulated plants through `ocp_backends::sim`, prints a table shaped like the dissertation's,
//! and writes plots, CSV and a JSON summary into its output folder.
//!
//! * [`linear`]: `knots` (Fig. 5.2), `horizon` (Fig. 5.3) and `robustness` (Tables 5.1, 5.2);
//! * [`scaling`]: `scaling` (Figs. 5.12–5.14);
//! * [`swingup`]: `swingup` (Table 6.1).

pub mod linear;
pub mod scaling;
pub mod swingup;

use std::path::PathBuf;

/// What every study takes.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// The dissertation's size instead of the quick one.
    pub full: bool,
    /// Output folder (created if missing).
    pub out: PathBuf,
    /// Print the JSON summary instead of the tables.
    pub json: bool,
}
