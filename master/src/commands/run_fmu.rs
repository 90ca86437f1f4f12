//! `hevsim run-fmu FMU --in IN.csv --stop T --out OUT.csv`: one FMU alone, its inputs from a CSV file, the way the
//! FMI cross-check runs an FMU (`<model>_in.csv` in, `<model>_out.csv` out).
//!
//! Fixed step from the start time: at each communication point `t` the inputs get their values at `t` (linear
//! interpolation between the file's rows; the last row is held), then `doStep(t, h)`. The outputs are recorded after
//! initialisation and after every step. The FMU's parameters keep their start values unless `--set` assigns
//! them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;

use crate::bail;
use crate::error::{io_error, Error, Result};
use crate::fmi::{Causality, Fmu, FmuInstance, ScalarType};
use crate::system::params::{self, split_assignment};

#[derive(Debug, Clone, Args)]
pub struct RunFmuArgs {
    /// The FMU to run
    #[arg(value_name = "FILE.fmu")]
    pub fmu: PathBuf,
    /// Inputs: a CSV file with `time` first and one column per input variable (by the FMU's names)
    #[arg(long = "in", value_name = "IN.csv")]
    pub input: Option<PathBuf>,
    #[arg(long, default_value_t = 0.0)]
    pub start: f64,
    #[arg(long)]
    pub stop: f64,
    /// Communication step [s]
    #[arg(long, default_value_t = 1.0)]
    pub step: f64,
    /// Output variables to record (comma-separated); default: every output
    #[arg(long, value_delimiter = ',')]
    pub outputs: Vec<String>,
    /// Set a parameter before initialisation: NAME=VALUE. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    #[arg(long, value_name = "OUT.csv")]
    pub out: PathBuf,
}

/// A CSV of numbers with a header: `time` first.
struct Table {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn read_table(path: &Path) -> Result<Table> {
    let text = std::fs::read_to_string(path).map_err(|e| io_error(path, "cannot read", e))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines
        .next()
        .ok_or_else(|| Error::new(format!("{}: empty file", path.display())))?;
    let names: Vec<String> = header
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_string())
        .collect();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (i, l) in lines.enumerate() {
        let row = l
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| Error::new(format!("{}, line {}: {e}", path.display(), i + 2)))?;
        if row.len() != names.len() {
            bail!(
                "{}, line {}: {} values for {} columns",
                path.display(),
                i + 2,
                row.len(),
                names.len()
            );
        }
        if rows.last().is_some_and(|p| row[0] < p[0]) {
            bail!("{}, line {}: time goes backwards", path.display(), i + 2);
        }
        rows.push(row);
    }
    if rows.is_empty() {
        bail!("{}: no rows", path.display());
    }
    Ok(Table { names, rows })
}

impl Table {
    /// Column `j` at time `t`: linear between rows, held before the first and after the last.
    fn at(&self, j: usize, t: f64) -> f64 {
        let r = &self.rows;
        let i = r.partition_point(|row| row[0] <= t);
        if i == 0 {
            return r[0][j];
        }
        if i == r.len() {
            return r[i - 1][j];
        }
        let (a, b) = (&r[i - 1], &r[i]);
        if a[0] == t || b[0] == a[0] {
            return a[j];
        }
        a[j] + (b[j] - a[j]) * (t - a[0]) / (b[0] - a[0])
    }
}

/// A variable to read or write: value reference and type.
#[derive(Clone, Copy)]
struct Var {
    vr: u32,
    ty: ScalarType,
}

fn set(inst: &mut FmuInstance, v: Var, x: f64) -> Result<(), crate::fmi::FmiError> {
    match v.ty {
        ScalarType::Real => inst.set_real(&[v.vr], &[x]),
        ScalarType::Integer | ScalarType::Enumeration => {
            inst.set_integer(&[v.vr], &[x.round() as i32])
        }
        ScalarType::Boolean => inst.set_boolean(&[v.vr], &[x != 0.0]),
        ScalarType::String => unreachable!("refused when the columns are resolved"),
    }
}

fn get(inst: &FmuInstance, v: Var) -> Result<f64, crate::fmi::FmiError> {
    Ok(match v.ty {
        ScalarType::Real => inst.get_real_value(v.vr)?,
        ScalarType::Integer | ScalarType::Enumeration => {
            let mut x = [0];
            inst.get_integer(&[v.vr], &mut x)?;
            x[0] as f64
        }
        ScalarType::Boolean => {
            let mut x = [false];
            inst.get_boolean(&[v.vr], &mut x)?;
            f64::from(u8::from(x[0]))
        }
        ScalarType::String => unreachable!("refused when the columns are resolved"),
    })
}

/// Run the FMU; returns the number of steps.
pub fn run(args: &RunFmuArgs) -> Result<usize> {
    if !(args.step > 0.0 && args.step.is_finite()) {
        bail!("--step {}: must be a positive number of seconds", args.step);
    }
    if args.stop.partial_cmp(&args.start) != Some(std::cmp::Ordering::Greater) {
        bail!("--stop {} must be after --start {}", args.stop, args.start);
    }
    let fmu = Fmu::load(&args.fmu)?;
    let md = fmu.description();
    let name = args.fmu.display().to_string();
    let var = |n: &str, what: &str, causality: &[Causality]| -> Result<Var> {
        let v = md
            .variable(n)
            .ok_or_else(|| Error::new(format!("{name}: no variable {n:?} (the {what})")))?;
        if !causality.contains(&v.causality) {
            bail!("{name}: {n:?} ({:?}) cannot be the {what}", v.causality);
        }
        if v.ty == ScalarType::String {
            bail!("{name}: {n:?} is a String variable: not supported as the {what}");
        }
        Ok(Var {
            vr: v.value_reference,
            ty: v.ty,
        })
    };
    let table = args.input.as_deref().map(read_table).transpose()?;
    let mut inputs = Vec::new();
    if let (Some(t), Some(p)) = (&table, &args.input) {
        for (j, n) in t.names.iter().enumerate().skip(1) {
            let what = format!("input column of {}", p.display());
            inputs.push((j, var(n, &what, &[Causality::Input, Causality::Parameter])?));
        }
    }
    let out_names: Vec<String> = if args.outputs.is_empty() {
        md.model_variables
            .iter()
            .filter(|v| v.causality == Causality::Output && v.ty != ScalarType::String)
            .map(|v| v.name.clone())
            .collect()
    } else {
        args.outputs.clone()
    };
    let outputs = out_names
        .iter()
        .map(|n| var(n, "output", &[Causality::Output]))
        .collect::<Result<Vec<_>>>()?;
    let assignments = args
        .set
        .iter()
        .map(|s| {
            let (n, v) = split_assignment(s, "--set")?;
            params::resolve(md, &n, &v, &format!("FMU {name}"))
        })
        .collect::<Result<Vec<_>>>()?;

    let steps = ((args.stop - args.start) / args.step - 1e-9).ceil() as usize;
    let mut inst = fmu
        .instantiate("run")
        .map_err(|e| Error::from(e).context(format!("FMU {name}")))?;
    let fail = |t: f64, e: crate::fmi::FmiError| {
        Error::new(format!("FMU {name} failed at t = {t} s: {e}"))
    };
    let mut csv = String::from("time");
    for n in &out_names {
        csv.push(',');
        csv.push_str(n);
    }
    csv.push('\n');
    let record = |csv: &mut String, inst: &FmuInstance, t: f64| -> Result<()> {
        write!(csv, "{t}").expect("writing to a String");
        for &v in &outputs {
            let x = get(inst, v).map_err(|e| fail(t, e))?;
            write!(csv, ",{x:?}").expect("writing to a String");
        }
        csv.push('\n');
        Ok(())
    };
    let apply_inputs = |inst: &mut FmuInstance, t: f64| -> Result<(), crate::fmi::FmiError> {
        if let Some(tab) = &table {
            for &(j, v) in &inputs {
                set(inst, v, tab.at(j, t))?;
            }
        }
        Ok(())
    };
    let t0 = args.start;
    params::apply(&mut inst, &assignments).map_err(|e| fail(t0, e))?;
    inst.setup_experiment(None, t0, Some(args.stop))
        .and_then(|()| inst.enter_initialization_mode())
        .and_then(|()| apply_inputs(&mut inst, t0))
        .and_then(|()| inst.exit_initialization_mode())
        .map_err(|e| fail(t0, e))?;
    record(&mut csv, &inst, t0)?;
    for k in 0..steps {
        let t = t0 + k as f64 * args.step;
        let h = args.step.min(args.stop - t);
        apply_inputs(&mut inst, t)
            .and_then(|()| inst.do_step(t, h))
            .map_err(|e| fail(t, e))?;
        record(&mut csv, &inst, t + h)?;
    }
    inst.terminate().map_err(|e| fail(args.stop, e))?;
    let mut tmp = args.out.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, csv).map_err(|e| io_error(&args.out, "cannot write", e))?;
    std::fs::rename(&tmp, &args.out).map_err(|e| io_error(&args.out, "cannot write", e))?;
    Ok(steps)
}
