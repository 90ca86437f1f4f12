//! `learning_curve.csv`: one row per completed iteration per seed, appended and fsynced as each iteration
//! completes, so that the file is never behind the committed Q tables (see [`super::checkpoint`]).
//!
//! The last column, `greedy_trace_followed` (1, 0, or empty when unknown), says whether the greedy run of the row
//! followed the drive cycle's trace (40 CFR 86.115(c), see `hevsim_powertrain::drive_quality`). A file written before
//! that column existed ([`HEADER_WITHOUT_TRACE`]) is still read, its rows with the trace unknown; resuming a
//! training rewrites it with the current header. Readers that look columns up by name read both.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::bail;
use crate::error::{io_error, Result};

/// The header (columns in order).
pub const HEADER: &str =
    "iteration,seed,exploration_return,accepted,greedy_return,greedy_mpg,greedy_fuel_g,\
greedy_soc_final,greedy_battery_energy_j,greedy_distance_m,updates,greedy_trace_followed";

/// The header of the files written before `greedy_trace_followed`: the same columns without the last.
pub const HEADER_WITHOUT_TRACE: &str =
    "iteration,seed,exploration_return,accepted,greedy_return,greedy_mpg,greedy_fuel_g,\
greedy_soc_final,greedy_battery_energy_j,greedy_distance_m,updates";

const FIELDS: usize = 12;

/// The plant metrics of the greedy run that set R_tot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Greedy {
    pub mpg: f64,
    pub fuel_g: f64,
    pub soc_final: f64,
    pub battery_energy_j: f64,
    pub distance_m: f64,
    /// Whether the run followed the trace (`None`: not known, a row of a file without the column).
    pub trace_followed: Option<bool>,
}

/// One completed iteration of one seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub iteration: u64,
    pub seed: u64,
    /// Sum of rewards of the iteration's exploration run (the warm-start run in iteration 1 of an ECMS start).
    pub exploration_return: f64,
    /// Whether the experience evaluation accepted it (Q updated, a greedy run followed).
    pub accepted: bool,
    /// R_tot after the iteration: the return of the last greedy run.
    pub greedy_return: f64,
    /// Of the last greedy run, carried forward over iterations without one (`None` before the first).
    pub greedy: Option<Greedy>,
    /// Accepted experiences so far.
    pub updates: u64,
}

fn opt(x: Option<f64>) -> String {
    x.map(|v| v.to_string()).unwrap_or_default()
}

impl Row {
    /// The CSV line, newline included (shortest round-trip numbers: a resumed run compares bit for bit).
    pub fn to_line(&self) -> String {
        let g = self.greedy;
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
            self.iteration,
            self.seed,
            self.exploration_return,
            self.accepted as u8,
            self.greedy_return,
            opt(g.map(|g| g.mpg)),
            opt(g.map(|g| g.fuel_g)),
            opt(g.map(|g| g.soc_final)),
            opt(g.map(|g| g.battery_energy_j)),
            opt(g.map(|g| g.distance_m)),
            self.updates,
            match g.and_then(|g| g.trace_followed) {
                Some(true) => "1",
                Some(false) => "0",
                None => "",
            }
        )
    }

    /// Parse a data line of the current format; errors name the file and line.
    pub fn parse(line: &str, path: &Path, lineno: usize) -> Result<Row> {
        Row::parse_fields(line, path, lineno, FIELDS)
    }

    /// Parse a data line with `fields` columns: 12 (current) or 11 (without `greedy_trace_followed`).
    fn parse_fields(line: &str, path: &Path, lineno: usize, fields: usize) -> Result<Row> {
        let mut f: Vec<&str> = line.trim_end().split(',').collect();
        let err = |what: String| {
            crate::Error::new(format!(
                "{}, line {lineno}: {what} (expected the columns {HEADER})",
                path.display()
            ))
        };
        if f.len() != fields {
            return Err(err(format!("{} fields, expected {fields}", f.len())));
        }
        if fields == 11 {
            f.push("");
        }
        let int = |i: usize| {
            f[i].parse::<u64>()
                .map_err(|_| err(format!("{:?} is not an integer", f[i])))
        };
        let num = |i: usize| {
            f[i].parse::<f64>()
                .map_err(|_| err(format!("{:?} is not a number", f[i])))
        };
        let greedy = if f[5].is_empty() {
            None
        } else {
            Some(Greedy {
                mpg: num(5)?,
                fuel_g: num(6)?,
                soc_final: num(7)?,
                battery_energy_j: num(8)?,
                distance_m: num(9)?,
                trace_followed: match f[11] {
                    "1" => Some(true),
                    "0" => Some(false),
                    "" => None,
                    other => {
                        return Err(err(format!(
                            "greedy_trace_followed {other:?} is not 0, 1 or empty"
                        )))
                    }
                },
            })
        };
        Ok(Row {
            iteration: int(0)?,
            seed: int(1)?,
            exploration_return: num(2)?,
            accepted: match f[3] {
                "1" => true,
                "0" => false,
                other => return Err(err(format!("accepted {other:?} is not 0 or 1"))),
            },
            greedy_return: num(4)?,
            greedy,
            updates: int(10)?,
        })
    }
}

/// Read every row. A last line without its newline (a write cut short by a kill) is dropped.
pub fn read(path: &Path) -> Result<Vec<Row>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_error(path, "cannot read the learning curve", e)),
    };
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let mut lines = complete.lines().enumerate();
    let fields = match lines.next() {
        None => return Ok(Vec::new()),
        Some((_, h)) if h.trim() == HEADER => FIELDS,
        Some((_, h)) if h.trim() == HEADER_WITHOUT_TRACE => FIELDS - 1,
        Some((_, h)) => bail!(
            "{}, line 1: header {h:?} is not that of a hevsim learning curve ({HEADER})",
            path.display()
        ),
    };
    lines
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| Row::parse_fields(l, path, i + 1, fields))
        .collect()
}

/// Replace the file with `rows` atomically (temporary file, fsync, rename).
pub fn rewrite(path: &Path, rows: &[Row]) -> Result<()> {
    let mut text = String::with_capacity(64 * (rows.len() + 1));
    text.push_str(HEADER);
    text.push('\n');
    for r in rows {
        text.push_str(&r.to_line());
    }
    let tmp = path.with_extension("csv.tmp");
    let err = |e| io_error(path, "cannot write the learning curve", e);
    let mut f = File::create(&tmp).map_err(err)?;
    f.write_all(text.as_bytes()).map_err(err)?;
    f.sync_all().map_err(err)?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(err)
}

/// The learning curve open for appending.
#[derive(Debug)]
pub struct CurveWriter {
    path: PathBuf,
    file: File,
}

impl CurveWriter {
    /// Open `path` (which must exist with its header, see [`rewrite`]) for appending.
    pub fn open(path: &Path) -> Result<CurveWriter> {
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| io_error(path, "cannot open the learning curve", e))?;
        Ok(CurveWriter {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Append rows in a single write and fsync them.
    pub fn append(&mut self, rows: &[Row]) -> Result<()> {
        let err = |e| io_error(&self.path, "cannot append to the learning curve", e);
        let text: String = rows.iter().map(Row::to_line).collect();
        self.file.write_all(text.as_bytes()).map_err(err)?;
        self.file.sync_data().map_err(err)
    }
}

impl Row {
    /// What the report (hevsim-report) reads of a learning-curve row.
    pub fn report_row(&self) -> hevsim_report::results::CurveRow {
        hevsim_report::results::CurveRow {
            seed: self.seed,
            exploration_return: self.exploration_return,
            greedy_return: self.greedy_return,
            greedy: self.greedy.map(|g| hevsim_report::results::GreedyRun {
                fuel_g: g.fuel_g,
                distance_m: g.distance_m,
                soc_final: g.soc_final,
                trace_followed: g.trace_followed,
            }),
            updates: self.updates,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let r = Row {
            iteration: 3,
            seed: 2,
            exploration_return: 1234.5678901234567,
            accepted: true,
            greedy_return: -0.1,
            greedy: Some(Greedy {
                mpg: 55.5,
                fuel_g: 400.25,
                soc_final: 0.59,
                battery_energy_j: -1e5,
                distance_m: 11990.0,
                trace_followed: Some(false),
            }),
            updates: 7,
        };
        let p = Path::new("x.csv");
        assert_eq!(Row::parse(&r.to_line(), p, 2).unwrap(), r);
        assert!(r.to_line().ends_with(",7,0\n"), "{}", r.to_line());
        let r2 = Row { greedy: None, ..r };
        assert_eq!(Row::parse(&r2.to_line(), p, 2).unwrap(), r2);
        let e = Row::parse("1,2,3", p, 5).unwrap_err().to_string();
        assert!(e.contains("line 5") && e.contains("3 fields"), "{e}");
        let e = Row::parse("1,2,3,1,4,50,400,0.6,0,12000,1,yes", p, 6)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 6") && e.contains("\"yes\""), "{e}");
    }

    #[test]
    fn a_file_without_the_trace_column_is_read_with_the_trace_unknown() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("learning_curve.csv");
        std::fs::write(
            &path,
            format!("{HEADER_WITHOUT_TRACE}\n1,1,1368.5,1,1368.6,56.8,400.5,0.41,1e6,11990,1\n2,1,1368.4,0,1368.6,,,,,,1\n"),
        )
        .unwrap();
        let rows = read(&path).unwrap();
        assert_eq!(rows.len(), 2);
        let g = rows[0].greedy.unwrap();
        assert_eq!((g.mpg, g.trace_followed), (56.8, None));
        assert_eq!(rows[1].greedy, None);
        // A current line in an old file is refused: the header decides the format.
        std::fs::write(
            &path,
            format!("{HEADER_WITHOUT_TRACE}\n1,1,1368.5,1,1368.6,56.8,400.5,0.41,1e6,11990,1,1\n"),
        )
        .unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(
            e.contains("line 2") && e.contains("12 fields, expected 11"),
            "{e}"
        );
        // Rewritten, it carries the column.
        rewrite(&path, &rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with(HEADER) && text.contains(",1,\n"), "{text}");
        assert_eq!(read(&path).unwrap(), rows);
    }
}
