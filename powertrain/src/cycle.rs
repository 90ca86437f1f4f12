//! Drive cycles (`time_s,speed_mps` CSV; provenance in data/cycles/SOURCES.md).

use std::fmt;
use std::path::Path;

/// Names accepted by [`DriveCycle::builtin`] ("wltc" is WLTC Class 3b).
pub const BUILTIN_CYCLES: &[&str] = &["udds", "hwfet", "wltc", "wltc_class3b"];

/// A cycle that cannot be used: names the source and, where known, the line and the offending value.
#[derive(Clone, Debug, PartialEq)]
pub struct CycleError {
    pub source: String,
    /// 1-based line (the header is line 1).
    pub line: Option<u64>,
    pub message: String,
}

impl fmt::Display for CycleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "drive cycle {}", self.source)?;
        if let Some(l) = self.line {
            write!(f, ", line {l}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for CycleError {}

#[derive(Clone, Debug, PartialEq)]
pub struct DriveCycle {
    pub name: String,
    /// s, strictly increasing.
    pub time_s: Vec<f64>,
    /// m/s, finite and >= 0.
    pub speed_mps: Vec<f64>,
}

impl DriveCycle {
    /// A shipped cycle: "udds", "hwfet", "wltc" or "wltc_class3b".
    pub fn builtin(name: &str) -> Result<DriveCycle, CycleError> {
        let text = match name {
            "udds" => include_str!("../../data/cycles/udds.csv"),
            "hwfet" => include_str!("../../data/cycles/hwfet.csv"),
            "wltc" | "wltc_class3b" => include_str!("../../data/cycles/wltc_class3b.csv"),
            _ => {
                return Err(CycleError {
                    source: name.to_string(),
                    line: None,
                    message: format!(
                        "unknown built-in cycle (known: {})",
                        BUILTIN_CYCLES.join(", ")
                    ),
                })
            }
        };
        DriveCycle::from_csv_str(name, text)
    }

    /// Reads a CSV file; the cycle is named after the file stem.
    pub fn from_csv_path(path: &Path) -> Result<DriveCycle, CycleError> {
        let text = std::fs::read_to_string(path).map_err(|e| CycleError {
            source: path.display().to_string(),
            line: None,
            message: format!("cannot read: {e}"),
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        DriveCycle::from_csv_str(&name, &text).map_err(|mut e| {
            e.source = path.display().to_string();
            e
        })
    }

    /// Parses `time_s,speed_mps` text; errors name `name`.
    pub fn from_csv_str(name: &str, text: &str) -> Result<DriveCycle, CycleError> {
        let err = |line: Option<u64>, message: String| CycleError {
            source: name.to_string(),
            line,
            message,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| err(Some(1), format!("bad header: {e}")))?
            .iter()
            .map(|s| s.trim_start_matches('\u{feff}').to_string())
            .collect();
        if header != ["time_s", "speed_mps"] {
            return Err(err(
                Some(1),
                format!(
                    "bad header {:?}: expected \"time_s,speed_mps\"",
                    header.join(",")
                ),
            ));
        }
        let (mut time_s, mut speed_mps) = (Vec::new(), Vec::<f64>::new());
        for rec in rdr.records() {
            let rec =
                rec.map_err(|e| err(e.position().map(|p| p.line()), format!("bad CSV: {e}")))?;
            let line = rec.position().map(|p| p.line());
            if rec.iter().all(|s| s.is_empty()) {
                continue;
            }
            if rec.len() != 2 {
                return Err(err(line, format!("{} fields, expected 2", rec.len())));
            }
            let num = |i: usize, what: &str| -> Result<f64, CycleError> {
                match rec[i].parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(err(
                        line,
                        format!("{what} {:?} is not a finite number", &rec[i]),
                    )),
                }
            };
            let t = num(0, "time_s")?;
            let v = num(1, "speed_mps")?;
            if let Some(&t0) = time_s.last() {
                if t <= t0 {
                    return Err(err(
                        line,
                        format!("time_s {t} does not increase (previous {t0})"),
                    ));
                }
            }
            if v < 0.0 {
                return Err(err(line, format!("negative speed_mps {v}")));
            }
            time_s.push(t);
            speed_mps.push(v);
        }
        match time_s.len() {
            0 => Err(err(None, "no rows".into())),
            1 => Err(err(
                None,
                "only one row: a cycle needs at least two samples".into(),
            )),
            _ => Ok(DriveCycle {
                name: name.to_string(),
                time_s,
                speed_mps,
            }),
        }
    }

    pub fn len(&self) -> usize {
        self.time_s.len()
    }
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
    pub fn start_time(&self) -> f64 {
        self.time_s[0]
    }
    pub fn end_time(&self) -> f64 {
        self.time_s[self.time_s.len() - 1]
    }
    /// s, last time minus first.
    pub fn duration(&self) -> f64 {
        self.end_time() - self.start_time()
    }

    /// Index of the segment `[t_i, t_{i+1})` containing `t` (clamped to the first/last segment).
    fn segment(&self, t: f64) -> usize {
        let n = self.time_s.len();
        self.time_s
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(n - 2)
    }

    /// m/s, linear interpolation; the end values outside the cycle.
    pub fn speed_at(&self, t: f64) -> f64 {
        if t <= self.start_time() {
            return self.speed_mps[0];
        }
        if t >= self.end_time() {
            return self.speed_mps[self.len() - 1];
        }
        let i = self.segment(t);
        let (t0, t1) = (self.time_s[i], self.time_s[i + 1]);
        let (v0, v1) = (self.speed_mps[i], self.speed_mps[i + 1]);
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// m/s², slope of the segment starting at or containing `t` (0 before the start and from the last sample on):
    /// the input derivative to give a plant over the step `[t, t+1]` of a 1 Hz cycle.
    pub fn slope_at(&self, t: f64) -> f64 {
        if t < self.start_time() || t >= self.end_time() {
            return 0.0;
        }
        let i = self.segment(t);
        (self.speed_mps[i + 1] - self.speed_mps[i]) / (self.time_s[i + 1] - self.time_s[i])
    }

    /// m, trapezoidal integral of speed.
    pub fn distance(&self) -> f64 {
        (1..self.len())
            .map(|i| {
                0.5 * (self.speed_mps[i] + self.speed_mps[i - 1])
                    * (self.time_s[i] - self.time_s[i - 1])
            })
            .sum()
    }

    /// m/s, highest speed.
    pub fn max_speed(&self) -> f64 {
        self.speed_mps.iter().copied().fold(0.0, f64::max)
    }
}
