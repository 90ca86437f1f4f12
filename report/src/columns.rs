//! A run's CSV output (`timeseries.csv`, a header of names then numbers) read as columns by name.

use std::path::Path;

/// A CSV file as columns by name.
pub struct Columns {
    pub names: Vec<String>,
    pub cols: Vec<Vec<f64>>,
}

impl Columns {
    /// The column `name`; empty if the file has none of that name (a figure then shows nothing for it).
    pub fn get(&self, name: &str) -> Vec<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.cols[i].clone())
            .unwrap_or_default()
    }
}

/// Reads a CSV file written by a run. A cell that is not a number reads as NaN, which the figures leave out, so
/// that one odd value does not lose a whole figure.
pub fn read_csv(path: &Path) -> Result<Columns, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::to_owned)
        .collect();
    let mut cols = vec![Vec::new(); names.len()];
    for line in lines {
        for (c, x) in cols.iter_mut().zip(line.split(',')) {
            c.push(x.parse::<f64>().unwrap_or(f64::NAN));
        }
    }
    Ok(Columns { names, cols })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_by_name_with_odd_cells_as_nan() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("timeseries.csv");
        std::fs::write(&path, "time,soc\n0,0.6\n1,x\n").unwrap();
        let c = read_csv(&path).unwrap();
        assert_eq!(c.get("time"), vec![0.0, 1.0]);
        let soc = c.get("soc");
        assert_eq!(soc[0], 0.6);
        assert!(soc[1].is_nan());
        assert!(c.get("fuel_rate").is_empty());
    }

    #[test]
    fn a_missing_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("none.csv");
        let e = read_csv(&path).err().unwrap();
        assert!(e.contains("none.csv") && e.contains("cannot read"), "{e}");
    }
}
