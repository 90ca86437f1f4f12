//! The timeseries of a run: one row per communication point, kept in one preallocated buffer (the step loop only
//! copies numbers) and written at the end as CSV that fmpy's `read_csv` (and pandas) read: a header of plain
//! variable names with `time` first, then one number per column, shortest round-trip formatting.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::{io_error, Result};

/// A column-named table of f64 rows.
#[derive(Debug, Clone)]
pub struct Timeseries {
    names: Vec<String>,
    /// Columns printed as integers (e.g. `gear`).
    integer: Vec<bool>,
    data: Vec<f64>,
}

impl Timeseries {
    /// An empty table with room for `rows` rows.
    pub fn new(names: Vec<String>, integer: Vec<bool>, rows: usize) -> Timeseries {
        let n = names.len();
        Timeseries {
            names,
            integer,
            data: Vec::with_capacity(n * rows),
        }
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    pub fn rows(&self) -> usize {
        self.data.len() / self.names.len().max(1)
    }

    /// Row i.
    pub fn row(&self, i: usize) -> &[f64] {
        let n = self.names.len();
        &self.data[i * n..(i + 1) * n]
    }

    /// The column named `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.names.iter().position(|n| n == name)?;
        Some((0..self.rows()).map(|i| self.row(i)[j]).collect())
    }

    /// Append a row (no allocation within the capacity given at construction).
    #[inline]
    pub fn push(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.names.len());
        self.data.extend_from_slice(row);
    }

    pub fn clear(&mut self) {
        self.data.clear();
    }

    /// Write as CSV.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let err = |e| io_error(path, "cannot write the timeseries", e);
        let f = std::fs::File::create(path).map_err(err)?;
        let mut w = BufWriter::new(f);
        writeln!(w, "{}", self.names.join(",")).map_err(err)?;
        let n = self.names.len();
        for row in self.data.chunks(n) {
            for (j, x) in row.iter().enumerate() {
                if j > 0 {
                    w.write_all(b",").map_err(err)?;
                }
                if self.integer[j] && x.is_finite() {
                    write!(w, "{}", *x as i64).map_err(err)?;
                } else {
                    write!(w, "{x}").map_err(err)?;
                }
            }
            w.write_all(b"\n").map_err(err)?;
        }
        w.flush().map_err(err)
    }
}
