//! Figures and tables for hevsim's reports: SVG through plotters (no fonts or system libraries needed) and Markdown
//! tables. Each function writes one figure; the data come in plain vectors so the report code stays free of plotting.

pub mod figures;
pub mod stats;
pub mod table;

pub use figures::{
    heatmap, line_chart, operating_points, time_series, Band, Heatmap, Panel, Series,
};
pub use table::Table;
