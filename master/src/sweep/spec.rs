//! The sweep file (TOML or JSON, told apart by the extension): a base and axes, read into a [`Sweep`] whose points
//! are checked against the FMUs' variable tables before any work starts.
//!
//! ```toml
//! [base]
//! strategy = "qlearning"      # qlearning and supervisor train; ecms, aecms and pecms are only evaluated
//! warm_start = "ecms"
//! learning_config = "learning"
//! cycle = "udds"              # the training cycle
//! iterations = 200
//! seed = 1
//! evaluate = ["udds", "hwfet"]
//! set = { "plant.arbitration" = "hold" }
//!
//! [axes]
//! "controller.epsilon" = [0.1, 0.2]
//! seed = [1, 2]
//!
//! [variants]                  # optional: the axis `variant`, named sets of settings (e.g. plants)
//! nominal = {}
//! aged_pack = { "plant.cell_capacity" = 4.0, "plant.battery_resistance_scale" = 1.5 }
//!
//! [sample]                    # optional: a seeded random sample instead of the grid
//! points = 8
//! seed = 7
//! ```
//!
//! An axis is a protocol setting (`strategy`, `warm_start`, `learning_config`, `cycle`, `seed`) or any parameter
//! of either FMU (`plant.NAME`, `controller.NAME`). The evaluation cycles are a list of the base, not an axis:
//! every point is evaluated on each of them, so the economy per evaluation cycle is a column of the results, which
//! keeps every row of `results.csv` comparable with every other.
//!
//! `[variants]` is one more axis, `variant`, whose values are the variants' names: a point of a variant gets its
//! settings (`plant.NAME`, `controller.NAME`), so that a variant may change several parameters together (an aged
//! pack: capacity and resistance).
//!
//! A grid is every combination of the axes' values. A sample draws `points` settings: a list axis draws one of its
//! values, a range axis (`{ min = .., max = .., log = true }`, only in a sample) a value uniformly (in log space
//! with `log`), a Real (an Integer parameter's values are listed: a range is drawn before the FMUs, whose tables
//! give the types, are read). The `seed` and `cycle` axes stay a grid in a sample, every drawn setting run on each
//! of them: they are replications of a setting, not settings to search.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand_core::{Rng, SeedableRng};
use rand_xorshift::XorShiftRng;
use serde::{Deserialize, Serialize};

use crate::bail;
use crate::error::{io_error, Error, Result};
use crate::fmi::connections::close_matches;
use crate::fmi::{ParsedModelDescription, ScalarType};
use crate::system::params;
use crate::system::reference;

/// The axes that are not FMU parameters.
pub const PROTOCOL_AXES: [&str; 5] = ["strategy", "warm_start", "learning_config", "cycle", "seed"];

const WARM_STARTS: [&str; 3] = ["cold", "ecms", "heuristic"];

/// A value as the file writes it.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Scalar {
    Bool(bool),
    Int(i64),
    Float(f64),
    Text(String),
}

impl Scalar {
    /// The text a `--set NAME=VALUE` would carry.
    pub fn text(&self) -> String {
        match self {
            Scalar::Bool(b) => b.to_string(),
            Scalar::Int(i) => i.to_string(),
            Scalar::Float(x) => format!("{x:?}"),
            Scalar::Text(s) => s.clone(),
        }
    }
}

/// An axis as the file writes it: values, or a range to draw from.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum AxisFile {
    Values(Vec<Scalar>),
    Range {
        min: f64,
        max: f64,
        #[serde(default)]
        log: bool,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct BaseFile {
    #[serde(default = "default_strategy")]
    strategy: String,
    #[serde(default = "default_warm_start")]
    warm_start: String,
    #[serde(default = "default_learning_config")]
    learning_config: String,
    #[serde(default = "default_cycle")]
    cycle: String,
    #[serde(default = "default_iterations")]
    iterations: u64,
    #[serde(default = "default_seed")]
    seed: u64,
    /// Default: the training cycle.
    #[serde(default)]
    evaluate: Option<Vec<String>>,
    #[serde(default)]
    set: BTreeMap<String, Scalar>,
}

/// Whether the strategy called `name` trains (else a point only evaluates it).
fn learns(name: &str) -> bool {
    crate::commands::learning_strategies().contains(&name)
}

fn default_strategy() -> String {
    "qlearning".into()
}
fn default_warm_start() -> String {
    "cold".into()
}
fn default_learning_config() -> String {
    "paper".into()
}
fn default_cycle() -> String {
    "udds".into()
}
fn default_iterations() -> u64 {
    5000
}
fn default_seed() -> u64 {
    1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SampleFile {
    points: usize,
    #[serde(default = "default_seed")]
    seed: u64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    base: BaseFile,
    #[serde(default)]
    axes: BTreeMap<String, AxisFile>,
    #[serde(default)]
    sample: Option<SampleFile>,
    #[serde(default)]
    variants: BTreeMap<String, BTreeMap<String, Scalar>>,
}

/// The axis of `[variants]`.
pub const VARIANT_AXIS: &str = "variant";

/// Every setting of one point: the base with the point's axis values applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub strategy: String,
    pub warm_start: String,
    pub learning_config: String,
    /// The training cycle, as the file names it.
    pub cycle: String,
    pub iterations: u64,
    pub seed: u64,
    pub evaluate: Vec<String>,
    /// `plant.NAME=VALUE` / `controller.NAME=VALUE`, the base's then the point's, in that order.
    pub set: Vec<String>,
}

impl Settings {
    /// Whether the point trains (Q-learning) or is only evaluated.
    pub fn trains(&self) -> bool {
        learns(&self.strategy)
    }
}

/// One point of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Its folder under DIR: `p` and the hash of its settings, so that a rerun finds it whatever its position.
    pub name: String,
    /// The axis values, in axis order.
    pub values: Vec<(String, String)>,
    pub settings: Settings,
}

/// A sweep read from its file.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub file: PathBuf,
    /// The axis names, in the order of the file's keys sorted (a TOML table has no order a reader keeps).
    pub axes: Vec<String>,
    pub points: Vec<Point>,
}

impl Sweep {
    /// Reads `file`; `extra_set` are the command line's `--set` assignments (applied to every point before the
    /// file's, and part of every point's identity).
    pub fn read(file: &Path, extra_set: &[String]) -> Result<Sweep> {
        let text = std::fs::read_to_string(file).map_err(|e| io_error(file, "cannot read", e))?;
        let ext = file
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let parsed: SweepFile = match ext.as_deref() {
            Some("toml") => {
                toml::from_str(&text).map_err(|e| Error::new(format!("{}: {e}", file.display())))?
            }
            Some("json") => serde_json::from_str(&text)
                .map_err(|e| Error::new(format!("{}: {e}", file.display())))?,
            _ => bail!(
                "{}: a sweep file is .toml or .json (told apart by its extension)",
                file.display()
            ),
        };
        build(file, parsed, extra_set).map_err(|e| e.context(file.display()))
    }

    /// The point named `name`.
    pub fn point(&self, name: &str) -> Result<&Point> {
        self.points.iter().find(|p| p.name == name).ok_or_else(|| {
            Error::new(format!(
                "{}: no point named {name} in this sweep",
                self.file.display()
            ))
        })
    }

    /// A cycle as the master loads it: as the file writes it. A file is relative to the working folder, which
    /// `hevsim sweep` sets to the sweep file's folder, so that the name reaches `hevsim train` and `evaluate`
    /// (and the files they write) unchanged on every machine.
    pub fn cycle_path(&self, cycle: &str) -> String {
        cycle.to_string()
    }

    /// Checks every point against the FMUs' variable tables (names, with close matches; types; declared ranges)
    /// and every cycle, so that bad input stops the sweep before any work.
    pub fn validate(
        &self,
        plant: &ParsedModelDescription,
        controller: &ParsedModelDescription,
    ) -> Result<()> {
        let mut cycles: Vec<&str> = Vec::new();
        for p in &self.points {
            let s = &p.settings;
            cycles.push(&s.cycle);
            cycles.extend(s.evaluate.iter().map(String::as_str));
            for a in &s.set {
                check_parameter(a, plant, controller)
                    .map_err(|e| e.context(self.file.display()))?;
            }
        }
        cycles.sort();
        cycles.dedup();
        for c in cycles {
            reference::load_cycle(&self.cycle_path(c))
                .map_err(|e| e.context(format!("{}: cycle {c:?}", self.file.display())))?;
        }
        Ok(())
    }
}

/// The folder of a point's evaluation on `cycle`: `evaluate_` and the cycle's name (a file's stem).
pub fn eval_folder(cycle: &str) -> String {
    let stem = Path::new(cycle)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(cycle);
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("evaluate_{clean}")
}

/// `plant.NAME=VALUE` or `controller.NAME=VALUE` against its FMU: known (close matches otherwise), settable, of the
/// right type, within the declared min and max.
fn check_parameter(
    assignment: &str,
    plant: &ParsedModelDescription,
    controller: &ParsedModelDescription,
) -> Result<()> {
    let (name, value) = params::split_assignment(assignment, "setting")?;
    let (md, fmu, short) = if let Some(n) = name.strip_prefix("plant.") {
        (plant, "plant", n)
    } else if let Some(n) = name.strip_prefix("controller.") {
        (controller, "controller", n)
    } else {
        bail!("{name}: name the FMU, as plant.{name} or controller.{name}");
    };
    if fmu == "controller" && crate::system::PROTOCOL_PARAMETERS.contains(&short) {
        bail!(
            "{name}: the sweep sets it from the point (use the `{}` axis or base entry)",
            if short == "learning" {
                "strategy"
            } else {
                short
            }
        );
    }
    params::resolve(md, short, &value, &format!("{fmu} FMU"))?;
    let v = md
        .variable(short)
        .ok_or_else(|| Error::new(format!("{name}: not a variable of the {fmu} FMU")))?;
    if matches!(v.ty, ScalarType::Real | ScalarType::Integer) {
        let x: f64 = value.trim().parse().unwrap_or(f64::NAN);
        let below = v.min.is_some_and(|m| x < m);
        let above = v.max.is_some_and(|m| x > m);
        if below || above {
            bail!(
                "{name} = {value}: outside the range the {fmu} FMU declares for it, [{}, {}]",
                v.min.map_or("-inf".to_string(), |m| format!("{m}")),
                v.max.map_or("inf".to_string(), |m| format!("{m}"))
            );
        }
    }
    Ok(())
}

/// A protocol axis value checked against what the controller knows.
fn check_protocol(axis: &str, value: &str) -> Result<()> {
    let bad = |known: Vec<&str>| -> Result<()> {
        bail!(
            "{axis} = {value:?}: not one of {}{}",
            known.join(", "),
            hint(&known, value)
        )
    };
    match axis {
        "strategy" => {
            let known: Vec<&str> = hevsim_control::REGISTRY.iter().map(|e| e.name).collect();
            if !known.contains(&value) {
                return bad(known);
            }
        }
        "warm_start" if !WARM_STARTS.contains(&value) => return bad(WARM_STARTS.to_vec()),
        "learning_config" if hevsim_control::QConfig::named(value).is_err() => {
            return bad(hevsim_control::QConfig::PRESETS.to_vec());
        }
        "seed" if value.parse::<i32>().map_or(true, |s| s < 0) => {
            bail!(
                "seed = {value}: a seed is an integer from 0 to {}",
                i32::MAX
            );
        }
        _ => {}
    }
    Ok(())
}

fn hint(known: &[&str], name: &str) -> String {
    let close = close_matches(known.iter().copied(), name, 3);
    if close.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", close.join(", "))
    }
}

/// An axis's values, checked for what can be checked without the FMUs.
enum Axis {
    Values(Vec<String>),
    Range { min: f64, max: f64, log: bool },
}

fn build(file: &Path, f: SweepFile, extra_set: &[String]) -> Result<Sweep> {
    let b = f.base;
    if b.iterations == 0 && learns(&b.strategy) {
        bail!("base.iterations must be at least 1");
    }
    let mut base_set: Vec<String> = extra_set.to_vec();
    for (k, v) in &b.set {
        if !(k.starts_with("plant.") || k.starts_with("controller.")) {
            bail!("base.set.{k}: name the FMU, as plant.{k} or controller.{k}");
        }
        base_set.push(format!("{k}={}", v.text()));
    }
    let base = Settings {
        strategy: b.strategy,
        warm_start: b.warm_start,
        learning_config: b.learning_config,
        evaluate: b.evaluate.unwrap_or_else(|| vec![b.cycle.clone()]),
        cycle: b.cycle,
        iterations: b.iterations,
        seed: b.seed,
        set: base_set,
    };
    if base.evaluate.is_empty() {
        bail!("base.evaluate has no cycles");
    }
    for (i, c) in base.evaluate.iter().enumerate() {
        if let Some(d) = base.evaluate[..i]
            .iter()
            .find(|d| eval_folder(d) == eval_folder(c))
        {
            bail!(
                "base.evaluate: {d:?} and {c:?} would share the folder {}",
                eval_folder(c)
            );
        }
    }
    for (axis, v) in [
        ("strategy", &base.strategy),
        ("warm_start", &base.warm_start),
        ("learning_config", &base.learning_config),
    ] {
        check_protocol(axis, v).map_err(|e| e.context("base"))?;
    }
    check_protocol("seed", &base.seed.to_string()).map_err(|e| e.context("base"))?;

    let mut axes: Vec<(String, Axis)> = Vec::new();
    for (name, a) in f.axes {
        let is_param = name.starts_with("plant.") || name.starts_with("controller.");
        if !is_param && !PROTOCOL_AXES.contains(&name.as_str()) {
            bail!(
                "axis {name:?}: not a sweep setting ({}) nor an FMU parameter (plant.NAME, controller.NAME){}",
                PROTOCOL_AXES.join(", "),
                hint(&PROTOCOL_AXES, &name)
            );
        }
        if is_param && b.set.contains_key(&name) {
            bail!("{name} is both an axis and in base.set: keep one");
        }
        let axis = match a {
            AxisFile::Values(v) if v.is_empty() => bail!("axis {name:?} has no values"),
            AxisFile::Values(v) => {
                let texts: Vec<String> = v.iter().map(Scalar::text).collect();
                if !is_param {
                    for t in &texts {
                        check_protocol(&name, t).map_err(|e| e.context(format!("axis {name}")))?;
                    }
                }
                let mut seen = texts.clone();
                seen.sort();
                seen.dedup();
                if seen.len() != texts.len() {
                    bail!("axis {name:?} lists a value twice");
                }
                Axis::Values(texts)
            }
            AxisFile::Range { min, max, log } => {
                if !is_param {
                    bail!("axis {name:?}: a range is for a numeric FMU parameter; list the values");
                }
                if f.sample.is_none() {
                    bail!(
                        "axis {name:?}: a range needs a [sample] section (a grid needs the values listed)"
                    );
                }
                if !(min.is_finite() && max.is_finite() && min <= max) || (log && min <= 0.0) {
                    bail!(
                        "axis {name:?}: range min = {min}, max = {max}{} is empty or not finite",
                        if log { " (log: both positive)" } else { "" }
                    );
                }
                Axis::Range { min, max, log }
            }
        };
        axes.push((name, axis));
    }

    if !f.variants.is_empty() {
        let mut names = Vec::new();
        for (v, sets) in &f.variants {
            for k in sets.keys() {
                if !(k.starts_with("plant.") || k.starts_with("controller.")) {
                    bail!("variants.{v}.{k}: name the FMU, as plant.{k} or controller.{k}");
                }
                if b.set.contains_key(k) || axes.iter().any(|(a, _)| a == k) {
                    bail!("variants.{v}.{k}: {k} is also in base.set or an axis: keep one");
                }
            }
            names.push(v.clone());
        }
        axes.push((VARIANT_AXIS.to_string(), Axis::Values(names)));
    }
    let combos: Vec<Vec<(String, String)>> = match &f.sample {
        None => grid(&axes),
        Some(s) => sample(&axes, s)?,
    };
    let mut points: Vec<Point> = Vec::new();
    for values in combos {
        let mut st = base.clone();
        for (k, v) in &values {
            match k.as_str() {
                "strategy" => st.strategy = v.clone(),
                "warm_start" => st.warm_start = v.clone(),
                "learning_config" => st.learning_config = v.clone(),
                "cycle" => st.cycle = v.clone(),
                VARIANT_AXIS => {
                    for (name, value) in &f.variants[v] {
                        st.set.push(format!("{name}={}", value.text()));
                    }
                }
                "seed" => {
                    st.seed = v
                        .parse()
                        .map_err(|_| Error::new(format!("seed = {v}: not an integer")))?
                }
                _ => st.set.push(format!("{k}={v}")),
            }
        }
        let name = format!("p{:016x}", fnv1a(&identity(&st)));
        if points.iter().any(|p| p.name == name) {
            // A sample may draw the same setting twice: it is one point.
            continue;
        }
        points.push(Point {
            name,
            values,
            settings: st,
        });
    }
    Ok(Sweep {
        file: file.to_path_buf(),
        axes: axes.into_iter().map(|(n, _)| n).collect(),
        points,
    })
}

fn grid(axes: &[(String, Axis)]) -> Vec<Vec<(String, String)>> {
    let mut out: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for (name, a) in axes {
        let Axis::Values(vals) = a else { continue };
        out = out
            .into_iter()
            .flat_map(|c| {
                vals.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((name.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    out
}

/// Uniform in [0, 1) from the top 53 bits.
fn unit(rng: &mut XorShiftRng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn sample(axes: &[(String, Axis)], s: &SampleFile) -> Result<Vec<Vec<(String, String)>>> {
    if s.points == 0 {
        bail!("sample.points must be at least 1");
    }
    let replicated = |n: &str| n == "seed" || n == "cycle";
    let reps: Vec<(String, Axis)> = axes
        .iter()
        .filter(|(n, _)| replicated(n))
        .map(|(n, a)| {
            let Axis::Values(v) = a else {
                unreachable!("protocol axes are lists")
            };
            (n.clone(), Axis::Values(v.clone()))
        })
        .collect();
    let mut rng = XorShiftRng::seed_from_u64(s.seed);
    let mut out = Vec::new();
    for _ in 0..s.points {
        let mut drawn = Vec::new();
        for (name, a) in axes.iter().filter(|(n, _)| !replicated(n)) {
            let u = unit(&mut rng);
            let v = match a {
                Axis::Values(v) => v[((u * v.len() as f64) as usize).min(v.len() - 1)].clone(),
                Axis::Range { min, max, log } => {
                    let x = if *log {
                        (min.ln() + u * (max.ln() - min.ln())).exp()
                    } else {
                        min + u * (max - min)
                    };
                    format!("{x:?}")
                }
            };
            drawn.push((name.clone(), v));
        }
        for rep in grid(&reps) {
            let mut c = drawn.clone();
            c.extend(rep);
            // in axis order
            c.sort_by_key(|(n, _)| axes.iter().position(|(a, _)| a == n));
            out.push(c);
        }
    }
    Ok(out)
}

/// The text a point's identity is hashed from: every setting that decides its result.
fn identity(s: &Settings) -> String {
    serde_json::to_string(s).unwrap_or_default()
}

/// FNV-1a, 64 bits: a hash whose value no library version can change, for folder names that must survive releases.
fn fnv1a(text: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Sweep> {
        let f: SweepFile = toml::from_str(text).map_err(|e| Error::new(e.to_string()))?;
        build(Path::new("s.toml"), f, &[])
    }

    #[test]
    fn a_grid_is_every_combination_with_stable_names() {
        let s = read(
            "[base]\niterations = 20\n[axes]\n\"controller.epsilon\" = [0.1, 0.2]\nseed = [1, 2, 3]\n",
        )
        .unwrap();
        assert_eq!(s.points.len(), 6);
        assert_eq!(s.axes, ["controller.epsilon", "seed"]);
        let p = &s.points[1];
        assert_eq!(p.settings.seed, 2);
        assert_eq!(p.settings.set, ["controller.epsilon=0.1"]);
        let again = read(
            "[base]\niterations = 20\n[axes]\nseed = [3, 2, 1]\n\"controller.epsilon\" = [0.2, 0.1]\n",
        )
        .unwrap();
        assert!(
            again.points.iter().any(|q| q.name == p.name),
            "the name depends on the settings only"
        );
        let other =
            read("[base]\niterations = 21\n[axes]\nseed = [2]\n\"controller.epsilon\" = [0.1]\n")
                .unwrap();
        assert_ne!(other.points[0].name, p.name);
    }

    #[test]
    fn a_sample_is_seeded_and_replicates_seeds() {
        let text = "[base]\niterations = 20\n[sample]\npoints = 4\nseed = 9\n[axes]\n\
                    \"controller.epsilon\" = { min = 0.01, max = 0.5, log = true }\nseed = [1, 2]\n";
        let a = read(text).unwrap();
        let b = read(text).unwrap();
        assert_eq!(a.points, b.points);
        assert_eq!(a.points.len(), 8);
        for pair in a.points.chunks(2) {
            assert_eq!(pair[0].settings.set, pair[1].settings.set);
            assert_ne!(pair[0].settings.seed, pair[1].settings.seed);
            let eps: f64 = pair[0].values[0].1.parse().unwrap();
            assert!((0.01..=0.5).contains(&eps), "{eps}");
        }
    }

    #[test]
    fn a_variant_sets_its_settings_together() {
        let s = read(
            "[base]\niterations = 20\n[axes]\nseed = [1, 2]\n[variants]\nnominal = {}\n\
             aged = { \"plant.cell_capacity\" = 4.0, \"plant.battery_resistance_scale\" = 1.5 }\n",
        )
        .unwrap();
        assert_eq!(s.axes, ["seed", VARIANT_AXIS]);
        assert_eq!(s.points.len(), 4);
        let aged: Vec<&Point> = s
            .points
            .iter()
            .filter(|p| p.values.contains(&(VARIANT_AXIS.into(), "aged".into())))
            .collect();
        assert_eq!(aged.len(), 2);
        assert_eq!(
            aged[0].settings.set,
            [
                "plant.battery_resistance_scale=1.5",
                "plant.cell_capacity=4.0"
            ]
        );
        let e = read("[base]\n[variants]\nv = { mass = 1.0 }\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("variants.v.mass") && e.contains("plant.mass"),
            "{e}"
        );
        let e = read(
            "[base]\nset = { \"plant.mass\" = 1.0 }\n[variants]\nv = { \"plant.mass\" = 2.0 }\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("plant.mass") && e.contains("keep one"), "{e}");
    }

    #[test]
    fn bad_axes_are_named() {
        let e = read("[base]\n[axes]\nsed = [1]\n").unwrap_err().to_string();
        assert!(e.contains("\"sed\"") && e.contains("seed"), "{e}");
        let e = read("[base]\n[axes]\n\"plant.mass\" = []\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("plant.mass") && e.contains("no values"), "{e}");
        let e = read("[base]\n[axes]\nwarm_start = [\"ecm\"]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"ecm\"") && e.contains("ecms"), "{e}");
        let e = read("[base]\n[axes]\n\"plant.mass\" = { min = 1, max = 2 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("[sample]"), "{e}");
    }
}
