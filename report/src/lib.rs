//! Figures and tables for hevsim's reports: SVG through plotters (no fonts or system libraries needed) and Markdown
//! tables. Each function writes one figure; the data come in plain vectors, a run's CSV columns or a Q-table, so the
//! report code stays free of plotting and this crate stays free of FMI: whatever must run a model (a training, a
//! simulation) is done by the caller, which passes the files or numbers in. The same holds for the report of
//! `hevsim reproduce`: the master runs the experiments and hands over their [`results::Results`]; the means,
//! rankings, convergence, targets and the report's text are computed here.

pub mod cells;
pub mod columns;
pub mod comparison;
pub mod figure_list;
pub mod figures;
pub mod learning_stats;
pub mod paper;
pub mod qtable_figures;
pub mod reproduce_report;
pub mod results;
pub mod run_figures;
pub mod stats;
pub mod table;
pub mod targets;
#[cfg(test)]
mod test_data;

pub use columns::{read_csv, Columns};
pub use figure_list::{Figure, FigureList};
pub use figures::{
    finite_series, heatmap, line_chart, operating_points, time_series, Band, Heatmap, Panel, Series,
};
pub use table::Table;
