//! `hevsim sweep`: trainings and evaluations over settings x seeds x cycles, on this machine's threads or on a Ray
//! cluster.
//!
//! - [`spec`]: the sweep file (TOML or JSON), its points as a grid or a seeded sample, checked against the FMUs.
//! - [`point`]: one point (a training and its charge-balanced evaluations), committed into DIR whole.
//! - [`local`]: the thread pool over points, with resumption (a finished point is never redone).
//! - [`ray`]: the same points as Ray tasks, through the `hevsim_ray` driver.
//! - [`results`]: DIR/results.csv, DIR/report.md and the figures, from the points' files.

pub mod local;
pub mod point;
pub mod progress;
pub mod ray;
pub mod results;
pub mod spec;

pub use point::PointResult;
pub use spec::{Point, Sweep};
