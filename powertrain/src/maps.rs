//! Component maps (data/maps, provenance in data/maps/SOURCES.md) as clamped 1-D linear and 2-D bilinear tables.
//!
//! Lookups are on the sub-step hot path, so an [`Axis`] guesses the cell from the mean spacing (the shipped axes are
//! uniform up to rounding) and corrects by at most a step or two; any strictly increasing axis still gives the exact
//! cell. Inverse cell widths are precomputed, so a lookup has no division. Outside an axis the edge value is used.

use crate::float;
use crate::params::EmNoLoadLoss;
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// File names read by [`Maps::from_dir`] (and embedded by [`Maps::embedded`]).
pub const MAP_FILES: &[&str] = &[
    ENGINE_FUEL_GRID,
    ENGINE_FULL_LOAD,
    EM_EFFICIENCY,
    EM_MAX_TORQUE,
    BATTERY_CELL,
];

const ENGINE_FUEL_GRID: &str = "engine_fuel_map_grid.csv";
const ENGINE_FULL_LOAD: &str = "engine_full_load.csv";
const EM_EFFICIENCY: &str = "em_efficiency_map.csv";
const EM_MAX_TORQUE: &str = "em_max_torque.csv";
const BATTERY_CELL: &str = "battery_cell.csv";

/// Resistance columns used (SOURCES.md recommends the Saft HEV power-cell values).
pub const BATTERY_R_DIS_COLUMN: &str = "r_dis_ohm_6p5Ah_hev_saft_scaled";
pub const BATTERY_R_CHG_COLUMN: &str = "r_chg_ohm_6p5Ah_hev_saft_scaled";

/// A map file that cannot be used: names the file and, where known, the line, column and offending value.
#[derive(Clone, Debug, PartialEq)]
pub struct MapError {
    pub file: String,
    /// 1-based line in the file (the header is line 1).
    pub line: Option<u64>,
    pub column: Option<String>,
    pub message: String,
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "map file {}", self.file)?;
        if let Some(l) = self.line {
            write!(f, ", line {l}")?;
        }
        if let Some(c) = &self.column {
            write!(f, ", column `{c}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for MapError {}

/// Position on an axis: the cell index `i` (cell `[x_i, x_{i+1}]`) and the fraction `f` in `[0, 1]` inside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisPos {
    pub i: usize,
    pub f: f64,
}

/// A strictly increasing breakpoint vector with at least two points.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pts: Vec<f64>,
    inv_width: Vec<f64>,
    inv_mean_step: f64,
    /// Breakpoints equally spaced (to 1e-12 of a step): the cell follows from one multiplication.
    uniform: bool,
}

impl Axis {
    /// `Err((index, message))` when the points are fewer than two, not finite or not strictly increasing.
    pub fn new(pts: Vec<f64>) -> Result<Axis, (usize, String)> {
        if pts.len() < 2 {
            return Err((
                0,
                format!("an axis needs at least 2 points, got {}", pts.len()),
            ));
        }
        for (i, &p) in pts.iter().enumerate() {
            if !p.is_finite() {
                return Err((i, format!("axis value {p} is not finite")));
            }
            if i > 0 && p <= pts[i - 1] {
                return Err((
                    i,
                    format!(
                        "axis is not strictly increasing: {} after {}",
                        p,
                        pts[i - 1]
                    ),
                ));
            }
        }
        let inv_width = pts.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        let inv_mean_step = (pts.len() - 1) as f64 / (pts[pts.len() - 1] - pts[0]);
        let step = 1.0 / inv_mean_step;
        let uniform = pts
            .iter()
            .enumerate()
            .all(|(i, &p)| (p - (pts[0] + i as f64 * step)).abs() <= 1e-12 * step);
        Ok(Axis {
            pts,
            inv_width,
            inv_mean_step,
            uniform,
        })
    }

    pub fn points(&self) -> &[f64] {
        &self.pts
    }
    pub fn len(&self) -> usize {
        self.pts.len()
    }
    pub fn is_empty(&self) -> bool {
        false
    }
    pub fn first(&self) -> f64 {
        self.pts[0]
    }
    pub fn last(&self) -> f64 {
        self.pts[self.pts.len() - 1]
    }

    /// [`Self::locate`] starting from the cell `hint` (updated to the result): two comparisons when `x` is still in
    /// that cell, as it mostly is from one plant sub-step to the next. Same result as `locate`, bit for bit.
    #[inline(always)]
    pub fn locate_from(&self, x: f64, hint: &mut usize) -> AxisPos {
        let (pts, i) = (&self.pts[..], *hint);
        let n = pts.len();
        if self.uniform {
            // The same fraction as `locate`, without the float-to-integer conversion: the cell is confirmed on `u`.
            let u = (x - pts[0]) * self.inv_mean_step;
            let fi = i as f64;
            if i + 2 <= n && x < pts[n - 1] && u >= fi && u < fi + 1.0 {
                return AxisPos {
                    i,
                    f: float::min(u - fi, 1.0),
                };
            }
        } else if i + 1 < n && x >= pts[i] && x < pts[i + 1] {
            return AxisPos {
                i,
                f: (x - pts[i]) * self.inv_width[i],
            };
        }
        let p = self.locate(x);
        *hint = p.i;
        p
    }

    /// Cell and fraction of `x`, clamped to the axis ends (fraction 0 at the first point, 1 at the last).
    #[inline(always)]
    pub fn locate(&self, x: f64) -> AxisPos {
        let pts = &self.pts[..];
        let n = pts.len();
        if x <= pts[0] {
            return AxisPos { i: 0, f: 0.0 };
        }
        if x >= pts[n - 1] {
            return AxisPos { i: n - 2, f: 1.0 };
        }
        // pts[0] < x < pts[n-1] (or x is NaN, which falls through to cell 0 and propagates).
        let u = (x - pts[0]) * self.inv_mean_step;
        let mut i = (u as usize).min(n - 2);
        if self.uniform {
            return AxisPos {
                i,
                f: float::min(u - i as f64, 1.0),
            };
        }
        while i > 0 && x < pts[i] {
            i -= 1;
        }
        while i + 2 < n && x >= pts[i + 1] {
            i += 1;
        }
        AxisPos {
            i,
            f: (x - pts[i]) * self.inv_width[i],
        }
    }
}

/// `y(x)`, linear between breakpoints, clamped outside.
#[derive(Clone, Debug, PartialEq)]
pub struct Table1D {
    pub x: Axis,
    pub y: Vec<f64>,
}

impl Table1D {
    #[inline(always)]
    pub fn eval(&self, x: f64) -> f64 {
        self.eval_at(self.x.locate(x))
    }
    #[inline(always)]
    pub fn eval_at(&self, p: AxisPos) -> f64 {
        let y0 = self.y[p.i];
        y0 + (self.y[p.i + 1] - y0) * p.f
    }
    pub fn max_value(&self) -> f64 {
        self.y.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// `z(x, y)`, bilinear inside each cell, clamped outside; `z` is row-major (`z[i * ny + j]` at `x_i`, `y_j`).
#[derive(Clone, Debug, PartialEq)]
pub struct Table2D {
    pub x: Axis,
    pub y: Axis,
    pub z: Vec<f64>,
}

impl Table2D {
    #[inline(always)]
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        self.eval_at(self.x.locate(x), self.y.locate(y))
    }
    #[inline(always)]
    pub fn eval_at(&self, px: AxisPos, py: AxisPos) -> f64 {
        let ny = self.y.len();
        let a = px.i * ny + py.i;
        let b = a + ny;
        let z0 = self.z[a] + (self.z[a + 1] - self.z[a]) * py.f;
        let z1 = self.z[b] + (self.z[b + 1] - self.z[b]) * py.f;
        z0 + (z1 - z0) * px.f
    }
    /// The value at grid node `(x_px, y_j)` interpolated along x only (the function of y at fixed x is linear between
    /// these nodes).
    #[inline(always)]
    pub fn node_along_x(&self, px: AxisPos, j: usize) -> f64 {
        let ny = self.y.len();
        let a = px.i * ny + j;
        self.z[a] + (self.z[a + ny] - self.z[a]) * px.f
    }
}

/// Cell tables of the battery (per cell), sharing one SOC axis.
#[derive(Clone, Debug, PartialEq)]
pub struct BatteryTable {
    pub soc: Axis,
    /// V per cell.
    pub ocv: Vec<f64>,
    /// Ω per cell, discharging.
    pub r_dis: Vec<f64>,
    /// Ω per cell, charging.
    pub r_chg: Vec<f64>,
}

impl BatteryTable {
    /// (OCV, R_dis, R_chg) per cell at `soc`.
    #[inline(always)]
    pub fn eval(&self, soc: f64) -> (f64, f64, f64) {
        self.eval_from(soc, &mut 0)
    }

    /// [`Self::eval`] with a cell hint on the SOC axis ([`Axis::locate_from`]).
    #[inline(always)]
    pub fn eval_from(&self, soc: f64, hint: &mut usize) -> (f64, f64, f64) {
        let p = self.soc.locate_from(soc, hint);
        let l = |v: &[f64]| v[p.i] + (v[p.i + 1] - v[p.i]) * p.f;
        (l(&self.ocv), l(&self.r_dis), l(&self.r_chg))
    }
}

/// All component maps, in the units of the files (speeds in rpm).
#[derive(Clone, Debug, PartialEq)]
pub struct Maps {
    /// Engine fuel rate [g/s] over speed \[rpm\] x brake torque [N.m] (0..115 N.m).
    pub engine_fuel: Table2D,
    /// Engine full-load torque [N.m] over speed \[rpm\] (`max_torque_nm`).
    pub engine_max_torque: Table1D,
    /// EM + inverter loss \[W\] over speed \[rpm\] x torque [N.m], negative torque included; electrical power is
    /// `w*T + loss`, which is `w*T/eta` when motoring and `w*T*eta` when generating.
    pub em_loss: Table2D,
    /// EM peak torque [N.m] over speed \[rpm\] (its 143 kW power limit is in this curve).
    pub em_peak_torque: Table1D,
    pub battery: BatteryTable,
    /// The full-load curve and the fuel map have the same speed axis (one lookup serves both).
    pub engine_axes_shared: bool,
    /// The peak-torque curve and the loss map have the same speed axis.
    pub em_axes_shared: bool,
    /// What `em_loss` holds at zero torque: the file's values, or zeros ([`Maps::with_em_no_load_loss`]).
    pub em_no_load_loss: EmNoLoadLoss,
    /// The file's zero-torque column of `em_loss` (one value per speed; empty when the torque axis has no 0 N.m),
    /// so that either mode can be derived from any `Maps`.
    em_no_load_column: Vec<f64>,
}

fn embedded_text(file: &str) -> &'static str {
    match file {
        ENGINE_FUEL_GRID => include_str!("../../data/maps/engine_fuel_map_grid.csv"),
        ENGINE_FULL_LOAD => include_str!("../../data/maps/engine_full_load.csv"),
        EM_EFFICIENCY => include_str!("../../data/maps/em_efficiency_map.csv"),
        EM_MAX_TORQUE => include_str!("../../data/maps/em_max_torque.csv"),
        BATTERY_CELL => include_str!("../../data/maps/battery_cell.csv"),
        _ => unreachable!("unknown map file {file}"),
    }
}

impl Maps {
    /// The maps shipped in data/maps, compiled into the binary.
    pub fn embedded() -> Maps {
        Maps::from_texts(|f| Ok(embedded_text(f).to_string()))
            .expect("the shipped maps parse (tested)")
    }

    /// A shared, parsed-once copy of [`Maps::embedded`].
    pub fn embedded_arc() -> Arc<Maps> {
        static CELL: OnceLock<Arc<Maps>> = OnceLock::new();
        CELL.get_or_init(|| Arc::new(Maps::embedded())).clone()
    }

    /// [`Maps::from_dir`], parsed once per folder and process: maps are immutable, and FMU instances are created
    /// and reset many times (every training episode) from the same resources folder.
    pub fn cached_from_dir(dir: &Path) -> Result<Arc<Maps>, MapError> {
        static CACHE: OnceLock<Mutex<HashMap<PathBuf, Arc<Maps>>>> = OnceLock::new();
        let cache = CACHE.get_or_init(Default::default);
        let lock = || {
            cache
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())
        };
        if let Some(m) = lock().get(dir) {
            return Ok(m.clone());
        }
        let maps = Arc::new(Maps::from_dir(dir)?);
        lock().insert(dir.to_owned(), maps.clone());
        Ok(maps)
    }

    /// Reads the files of [`MAP_FILES`] from `dir` (same names and formats as data/maps).
    pub fn from_dir(dir: &Path) -> Result<Maps, MapError> {
        let named = |mut e: MapError| {
            if MAP_FILES.contains(&e.file.as_str()) {
                e.file = dir.join(&e.file).display().to_string();
            }
            e
        };
        Maps::from_texts(|f| {
            let path = dir.join(f);
            std::fs::read_to_string(&path).map_err(|e| MapError {
                file: path.display().to_string(),
                line: None,
                column: None,
                message: format!("cannot read: {e}"),
            })
        })
        .map_err(named)
    }

    /// Builds the maps from the text of each file of [`MAP_FILES`], supplied by `get(file_name)`.
    pub fn from_texts(
        mut get: impl FnMut(&str) -> Result<String, MapError>,
    ) -> Result<Maps, MapError> {
        let engine_fuel = parse_grid(ENGINE_FUEL_GRID, &get(ENGINE_FUEL_GRID)?)?;
        let engine_max_torque = parse_curve(
            ENGINE_FULL_LOAD,
            &get(ENGINE_FULL_LOAD)?,
            "speed_rpm",
            "max_torque_nm",
        )?;
        let em_loss = parse_em_loss(EM_EFFICIENCY, &get(EM_EFFICIENCY)?)?;
        let em_peak_torque = parse_curve(
            EM_MAX_TORQUE,
            &get(EM_MAX_TORQUE)?,
            "speed_rpm",
            "peak_torque_nm",
        )?;
        let em_no_load_column = match em_loss.y.points().iter().position(|&t| t == 0.0) {
            Some(j0) => em_loss
                .z
                .chunks_exact(em_loss.y.len())
                .map(|row| row[j0])
                .collect(),
            None => Vec::new(),
        };
        Ok(Maps {
            em_no_load_column,
            engine_axes_shared: engine_fuel.x == engine_max_torque.x,
            em_axes_shared: em_loss.x == em_peak_torque.x,
            engine_fuel,
            engine_max_torque,
            em_loss,
            em_peak_torque,
            battery: parse_battery(BATTERY_CELL, &get(BATTERY_CELL)?)?,
            em_no_load_loss: EmNoLoadLoss::Map,
        })
    }

    /// These maps with the EM's zero-torque losses as `mode` asks (the plant parameter `em_no_load_loss`):
    /// `None` sets the loss map's 0 N.m column to zero, `Map` restores the file's values.
    pub fn with_em_no_load_loss(&self, mode: EmNoLoadLoss) -> Maps {
        let mut m = self.clone();
        let ny = m.em_loss.y.len();
        if let Some(j0) = m.em_loss.y.points().iter().position(|&t| t == 0.0) {
            for (row, &file) in m
                .em_loss
                .z
                .chunks_exact_mut(ny)
                .zip(&self.em_no_load_column)
            {
                row[j0] = match mode {
                    EmNoLoadLoss::Map => file,
                    EmNoLoadLoss::None => 0.0,
                };
            }
        }
        m.em_no_load_loss = mode;
        m
    }

    /// [`Maps::with_em_no_load_loss`], sharing `maps` itself when it already has that mode.
    pub fn arc_with_em_no_load_loss(maps: &Arc<Maps>, mode: EmNoLoadLoss) -> Arc<Maps> {
        if maps.em_no_load_loss == mode {
            maps.clone()
        } else {
            Arc::new(maps.with_em_no_load_loss(mode))
        }
    }
}

/// A CSV file read into records, with error helpers naming the file, line and column.
struct Csv<'a> {
    file: &'a str,
    headers: Vec<String>,
    rows: Vec<(u64, csv::StringRecord)>,
}

impl<'a> Csv<'a> {
    fn read(file: &'a str, text: &str) -> Result<Csv<'a>, MapError> {
        // The csv crate numbers the records of a CRLF file one line early: read it as LF, so errors name the right
        // line.
        let lf;
        let text = if text.contains('\r') {
            lf = text.replace("\r\n", "\n");
            lf.as_str()
        } else {
            text
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let e = |line: Option<u64>, m: String| MapError {
            file: file.to_string(),
            line,
            column: None,
            message: m,
        };
        let headers: Vec<String> = rdr
            .headers()
            .map_err(|x| e(Some(1), format!("bad header: {x}")))?
            .iter()
            .map(|s| s.trim_start_matches('\u{feff}').to_string())
            .collect();
        let mut rows = Vec::new();
        for rec in rdr.records() {
            let rec =
                rec.map_err(|x| e(x.position().map(|p| p.line()), format!("bad CSV: {x}")))?;
            let line = rec.position().map(|p| p.line()).unwrap_or(0);
            if rec.iter().all(|s| s.is_empty()) {
                continue;
            }
            if rec.len() != headers.len() {
                return Err(e(
                    Some(line),
                    format!("{} fields, the header has {}", rec.len(), headers.len()),
                ));
            }
            rows.push((line, rec));
        }
        if rows.is_empty() {
            return Err(e(None, "no data rows".into()));
        }
        Ok(Csv {
            file,
            headers,
            rows,
        })
    }

    fn err(&self, line: Option<u64>, col: Option<&str>, m: String) -> MapError {
        MapError {
            file: self.file.to_string(),
            line,
            column: col.map(str::to_string),
            message: m,
        }
    }

    fn col(&self, name: &str) -> Result<usize, MapError> {
        self.headers.iter().position(|h| h == name).ok_or_else(|| {
            self.err(
                Some(1),
                Some(name),
                format!(
                    "wrong header: missing column (header is {:?})",
                    self.headers.join(",")
                ),
            )
        })
    }

    /// The finite number in row `r`, column `c`.
    fn num(&self, r: usize, c: usize) -> Result<f64, MapError> {
        let (line, rec) = &self.rows[r];
        let s = &rec[c];
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(v) => Err(self.err(
                Some(*line),
                Some(&self.headers[c]),
                format!("value {v} is not finite"),
            )),
            Err(_) => Err(self.err(
                Some(*line),
                Some(&self.headers[c]),
                format!("bad number {s:?}"),
            )),
        }
    }

    fn column(&self, name: &str, min: Option<f64>) -> Result<Vec<f64>, MapError> {
        let c = self.col(name)?;
        (0..self.rows.len())
            .map(|r| {
                let v = self.num(r, c)?;
                match min {
                    Some(m) if v < m => Err(self.err(
                        Some(self.rows[r].0),
                        Some(name),
                        format!("value {v} is below {m}"),
                    )),
                    _ => Ok(v),
                }
            })
            .collect()
    }

    /// An axis from a column, reporting a non-increasing value at its line.
    fn axis(&self, name: &str, pts: Vec<f64>, lines: &[u64]) -> Result<Axis, MapError> {
        Axis::new(pts).map_err(|(i, m)| self.err(lines.get(i).copied(), Some(name), m))
    }

    fn lines(&self) -> Vec<u64> {
        self.rows.iter().map(|r| r.0).collect()
    }
}

fn parse_curve(file: &str, text: &str, xcol: &str, ycol: &str) -> Result<Table1D, MapError> {
    let csv = Csv::read(file, text)?;
    let x = csv.column(xcol, None)?;
    let y = csv.column(ycol, Some(0.0))?;
    Ok(Table1D {
        x: csv.axis(xcol, x, &csv.lines())?,
        y,
    })
}

fn parse_grid(file: &str, text: &str) -> Result<Table2D, MapError> {
    let csv = Csv::read(file, text)?;
    let corner = "speed_rpm\\torque_nm";
    if csv.headers.first().map(String::as_str) != Some(corner) {
        return Err(csv.err(
            Some(1),
            None,
            format!(
                "wrong header: first cell must be {corner:?}, found {:?}",
                csv.headers.first().map(String::as_str).unwrap_or("")
            ),
        ));
    }
    let mut torque = Vec::new();
    for h in &csv.headers[1..] {
        match h.parse::<f64>() {
            Ok(v) if v.is_finite() => torque.push(v),
            _ => {
                return Err(csv.err(
                    Some(1),
                    Some(h),
                    format!("wrong header: torque {h:?} is not a finite number"),
                ))
            }
        }
    }
    let torque = Axis::new(torque).map_err(|(i, m)| {
        csv.err(
            Some(1),
            Some(&csv.headers[i + 1]),
            format!("torque header: {m}"),
        )
    })?;
    let speed = csv.column(&csv.headers[0], None)?;
    let speed = csv.axis(corner, speed, &csv.lines())?;
    let mut z = Vec::with_capacity(speed.len() * torque.len());
    for r in 0..csv.rows.len() {
        for c in 1..csv.headers.len() {
            let v = csv.num(r, c)?;
            if v < 0.0 {
                return Err(csv.err(
                    Some(csv.rows[r].0),
                    Some(&csv.headers[c]),
                    format!("negative fuel rate {v}"),
                ));
            }
            z.push(v);
        }
    }
    Ok(Table2D {
        x: speed,
        y: torque,
        z,
    })
}

fn parse_em_loss(file: &str, text: &str) -> Result<Table2D, MapError> {
    let csv = Csv::read(file, text)?;
    let w = csv.column("speed_rpm", None)?;
    let t = csv.column("torque_nm", None)?;
    let loss = csv.column("p_loss_w", Some(0.0))?;
    let lines = csv.lines();
    let uniq = |v: &[f64]| {
        let mut u = v.to_vec();
        u.sort_by(f64::total_cmp);
        u.dedup();
        u
    };
    let speed = Axis::new(uniq(&w)).map_err(|(_, m)| csv.err(None, Some("speed_rpm"), m))?;
    let torque = Axis::new(uniq(&t)).map_err(|(_, m)| csv.err(None, Some("torque_nm"), m))?;
    let (nx, ny) = (speed.len(), torque.len());
    let mut z = vec![f64::NAN; nx * ny];
    for r in 0..w.len() {
        let i = speed
            .points()
            .binary_search_by(|p| p.total_cmp(&w[r]))
            .expect("value is on its own axis");
        let j = torque
            .points()
            .binary_search_by(|p| p.total_cmp(&t[r]))
            .expect("value is on its own axis");
        if !z[i * ny + j].is_nan() {
            return Err(csv.err(
                Some(lines[r]),
                None,
                format!(
                    "duplicate grid point speed {} rpm, torque {} N.m",
                    w[r], t[r]
                ),
            ));
        }
        z[i * ny + j] = loss[r];
    }
    if let Some(k) = z.iter().position(|v| v.is_nan()) {
        return Err(csv.err(
            None,
            None,
            format!(
                "incomplete grid: no row for speed {} rpm, torque {} N.m",
                speed.points()[k / ny],
                torque.points()[k % ny]
            ),
        ));
    }
    Ok(Table2D {
        x: speed,
        y: torque,
        z,
    })
}

fn parse_battery(file: &str, text: &str) -> Result<BatteryTable, MapError> {
    let csv = Csv::read(file, text)?;
    let soc = csv.column("soc", None)?;
    let soc = csv.axis("soc", soc, &csv.lines())?;
    let positive = |name: &str| -> Result<Vec<f64>, MapError> {
        let v = csv.column(name, None)?;
        if let Some(r) = v.iter().position(|&x| x <= 0.0) {
            return Err(csv.err(
                Some(csv.rows[r].0),
                Some(name),
                format!("value {} must be > 0", v[r]),
            ));
        }
        Ok(v)
    };
    Ok(BatteryTable {
        soc,
        ocv: positive("ocv_v")?,
        r_dis: positive(BATTERY_R_DIS_COLUMN)?,
        r_chg: positive(BATTERY_R_CHG_COLUMN)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `locate_from` gives `locate`'s result bit for bit whatever the hint, on every map axis and on a uniform and an
    /// irregular axis, at and around every breakpoint, outside the axis, and for NaN.
    #[test]
    fn locate_from_equals_locate_for_any_hint() {
        let m = Maps::embedded();
        let uniform = Axis::new((0..=200).map(|i| i as f64 * 0.005).collect()).unwrap();
        let irregular = Axis::new(vec![0.0, 1.0, 1.5, 4.0, 4.1, 10.0]).unwrap();
        assert!(uniform.uniform && !irregular.uniform);
        let axes = [
            &m.engine_fuel.x,
            &m.engine_fuel.y,
            &m.em_loss.x,
            &m.em_loss.y,
            &m.battery.soc,
            &uniform,
            &irregular,
        ];
        for a in axes {
            let p = a.points();
            let (lo, hi) = (p[0], p[p.len() - 1]);
            let mut xs = vec![
                lo - 1.0,
                hi + 1.0,
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ];
            for w in p.windows(2) {
                for x in [
                    w[0],
                    w[0].next_up(),
                    w[0].next_down(),
                    0.5 * (w[0] + w[1]),
                    w[1].next_down(),
                ] {
                    xs.push(x);
                }
            }
            xs.push(hi);
            for x in xs {
                let want = a.locate(x);
                for h in 0..p.len() + 2 {
                    let mut hint = h;
                    let got = a.locate_from(x, &mut hint);
                    assert_eq!(got.i, want.i, "x = {x}, hint {h}");
                    assert_eq!(got.f.to_bits(), want.f.to_bits(), "x = {x}, hint {h}");
                }
            }
        }
    }

    #[test]
    fn axis_locate_exact_on_any_increasing_axis() {
        let a = Axis::new(vec![0.0, 1.0, 1.5, 4.0, 4.1, 10.0]).unwrap();
        for (x, i, f) in [
            (-1.0, 0, 0.0),
            (0.0, 0, 0.0),
            (0.5, 0, 0.5),
            (1.0, 1, 0.0),
            (1.25, 1, 0.5),
            (3.0, 2, 0.6),
            (4.05, 3, 0.5),
            (4.1, 4, 0.0),
            (9.0, 4, 4.9 / 5.9),
            (10.0, 4, 1.0),
            (11.0, 4, 1.0),
        ] {
            let p = a.locate(x);
            assert_eq!(p.i, i, "x={x}");
            assert!((p.f - f).abs() < 1e-12, "x={x}: {p:?}");
        }
        assert!(Axis::new(vec![0.0, 1.0, 1.0]).is_err());
        assert!(Axis::new(vec![0.0]).is_err());
    }

    #[test]
    fn table2d_bilinear_midpoint_and_clamp() {
        let t = Table2D {
            x: Axis::new(vec![0.0, 2.0]).unwrap(),
            y: Axis::new(vec![0.0, 1.0, 3.0]).unwrap(),
            z: vec![0.0, 1.0, 5.0, 2.0, 3.0, 11.0],
        };
        assert_eq!(t.eval(0.0, 1.0), 1.0);
        assert_eq!(t.eval(2.0, 3.0), 11.0);
        assert!((t.eval(1.0, 0.5) - 1.5).abs() < 1e-12);
        assert!((t.eval(1.0, 2.0) - 5.0).abs() < 1e-12);
        assert_eq!(t.eval(-5.0, 10.0), 5.0);
    }
}
