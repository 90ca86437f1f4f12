//! The Python module `hevsim._core`: thin classes over [`Vehicle`], [`VehicleBatch`] and [`Baseline`]. The
//! Gymnasium classes are the pure-Python layer of the package (`hevsim/__init__.py`); everything here is what it
//! calls. Every error raised here is a `ValueError` whose text names the argument and its value (an exception of a
//! Python callback passes through unchanged); nothing panics across the
//! boundary. Observations, rewards and flags come back as new numpy arrays (rust-numpy), made from the buffers the
//! Rust side filled, so Python code never holds memory that the next step overwrites.

use std::sync::{Arc, Mutex, PoisonError};

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use hevsim_optimal::charge_balance::{self, BalancePlan, BalanceRun, ChargeBalanceError};
use hevsim_optimal::economy::{FuelEconomy, DEFAULT_EQUIVALENCE_EFFICIENCY};
use hevsim_powertrain::params::PlantParams;
use hevsim_powertrain::Powertrain;

use crate::baselines::{self, Baseline, BaselineSpec};
use crate::batch::{BatchOut, VehicleBatch};
use crate::cycle_feed::{load_cycle, Feed};
use crate::plant_params::{self, ParamValue};
use crate::spaces::{ActionSpace, Feature};
use crate::vehicle::{reward_named, EpisodeInfo, Vehicle, VehicleSpec};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A Python value of a parameter: bool is refused (it is an int to Python), str, int and float are taken.
fn param_value(name: &str, v: &Bound<'_, PyAny>) -> PyResult<ParamValue> {
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(value_error(format!(
            "{name}: value {v} is not a number or a string"
        )));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(ParamValue::Text(s));
    }
    if v.is_instance_of::<pyo3::types::PyInt>() {
        if let Ok(i) = v.extract::<i64>() {
            return Ok(ParamValue::Integer(i));
        }
    }
    match v.extract::<f64>() {
        Ok(x) => Ok(ParamValue::Real(x)),
        Err(_) => Err(value_error(format!(
            "{name}: value {} is not a number or a string",
            v.repr().map(|r| r.to_string()).unwrap_or_default()
        ))),
    }
}

fn plant_params_of(params: Option<&Bound<'_, PyDict>>) -> PyResult<PlantParams> {
    let mut settings = Vec::new();
    if let Some(d) = params {
        for (k, v) in d.iter() {
            let name: String = k.extract().map_err(|_| {
                value_error(format!("params: key {k} is not a parameter name (str)"))
            })?;
            settings.push((name.clone(), param_value(&name, &v)?));
        }
    }
    plant_params::build(&settings).map_err(value_error)
}

fn spec_of(
    cycle: &str,
    params: Option<&Bound<'_, PyDict>>,
    action_space: &str,
    torque_range: Option<(f64, f64)>,
    reward: &str,
    observation: Vec<String>,
) -> PyResult<VehicleSpec> {
    let params = plant_params_of(params)?;
    let feed = Feed::new(load_cycle(cycle).map_err(value_error)?).map_err(value_error)?;
    let features = observation
        .iter()
        .map(|n| Feature::named(n))
        .collect::<Result<Vec<_>, _>>()
        .map_err(value_error)?;
    if features.is_empty() {
        return Err(value_error("observation: no feature"));
    }
    Ok(VehicleSpec {
        reward: reward_named(reward, &params).map_err(value_error)?,
        actions: ActionSpace::named(action_space, torque_range).map_err(value_error)?,
        feed: Arc::new(feed),
        features,
        params,
    })
}

fn info_dict<'py>(py: Python<'py>, info: &EpisodeInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in info.fields() {
        d.set_item(k, v)?;
    }
    d.set_item("steps", info.steps)?;
    d.set_item("trace_followed", info.trace_followed)?;
    d.set_item("nec_flag", info.economy.nec_flag)?;
    Ok(d)
}

/// A new `n x m` array of the observations `obs` (row-major, `m` per vehicle).
fn observations<'py>(
    py: Python<'py>,
    obs: &[f64],
    m: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, obs).reshape([obs.len() / m, m])
}

fn f64s_from(name: &str, b: &[u8]) -> PyResult<Vec<f64>> {
    if !b.len().is_multiple_of(8) {
        return Err(value_error(format!(
            "{name}: {} bytes is not a whole number of float64",
            b.len()
        )));
    }
    Ok(b.chunks_exact(8)
        .map(|c| f64::from_ne_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

fn spaces_info<'py>(py: Python<'py>, vehicle: &Vehicle) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let spec = vehicle.spec();
    let limits = vehicle.limits();
    let (lo, hi): (Vec<f64>, Vec<f64>) = spec.features.iter().map(|f| f.bounds(&limits)).unzip();
    d.set_item(
        "features",
        spec.features.iter().map(|f| f.name()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "units",
        spec.features.iter().map(|f| f.unit()).collect::<Vec<_>>(),
    )?;
    d.set_item("low", lo)?;
    d.set_item("high", hi)?;
    match &spec.actions {
        ActionSpace::Discrete { name, torques } => {
            d.set_item("action_space", *name)?;
            d.set_item("torques", torques.clone())?;
        }
        ActionSpace::Continuous { low, high } => {
            d.set_item("action_space", "continuous")?;
            d.set_item("torque_range", (*low, *high))?;
        }
    }
    d.set_item("steps", spec.feed.steps)?;
    d.set_item("step_s", spec.feed.h)?;
    d.set_item("cycle", spec.feed.cycle.name.clone())?;
    d.set_item("soc_init", spec.params.soc_init)?;
    d.set_item("soc_window", (limits.soc_min, limits.soc_max))?;
    d.set_item("torque_ref", limits.torque_ref)?;
    d.set_item("top_speed", limits.top_speed)?;
    d.set_item(
        "acceleration_range",
        (limits.min_acceleration, limits.max_acceleration),
    )?;
    Ok(d)
}

/// The value behind a class's mutex. Every method that reaches it holds `&mut self` (pyo3's borrow flag already
/// serialises them), so this takes no lock; the mutex only makes the classes `Sync`, so that Python threads may
/// share an object. No code here panics while holding it, and a poisoned value is still consistent.
fn inner<T>(m: &mut Mutex<T>) -> &mut T {
    m.get_mut().unwrap_or_else(PoisonError::into_inner)
}

/// One vehicle along its cycle.
#[pyclass(module = "hevsim._core")]
pub struct Env {
    vehicle: Mutex<Vehicle>,
    obs: Vec<f64>,
}

impl Env {
    fn v(&mut self) -> &mut Vehicle {
        inner(&mut self.vehicle)
    }
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (cycle, params=None, action_space="paper", torque_range=None, reward="paper", observation=vec!["vehicle_speed".to_string(), "torque_demand".to_string(), "soc".to_string()]))]
    fn new(
        cycle: &str,
        params: Option<&Bound<'_, PyDict>>,
        action_space: &str,
        torque_range: Option<(f64, f64)>,
        reward: &str,
        observation: Vec<String>,
    ) -> PyResult<Env> {
        let spec = spec_of(
            cycle,
            params,
            action_space,
            torque_range,
            reward,
            observation,
        )?;
        let n = spec.features.len();
        Ok(Env {
            vehicle: Mutex::new(Vehicle::new(spec).map_err(value_error)?),
            obs: vec![0.0; n],
        })
    }

    /// The spaces, units and sizes, as a dict.
    fn spaces<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spaces_info(py, self.v())
    }

    /// Back to the start of the cycle; returns the first observation.
    #[pyo3(signature = (soc_init=None))]
    fn reset(&mut self, soc_init: Option<f64>) -> PyResult<Vec<f64>> {
        let v = inner(&mut self.vehicle);
        v.reset(soc_init).map_err(value_error)?;
        v.observe(&mut self.obs);
        Ok(self.obs.clone())
    }

    /// One step: (observation, reward, terminated, fuel_rate g/s, battery_power W, em_torque_cmd N.m).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: f64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, f64, f64, f64)> {
        let v = inner(&mut self.vehicle);
        let s = v.step(action).map_err(value_error)?;
        v.observe(&mut self.obs);
        Ok((
            PyArray1::from_slice(py, &self.obs),
            s.reward,
            s.terminated,
            s.fuel_rate,
            s.battery_power,
            s.em_torque_cmd,
        ))
    }

    /// The figures of the episode so far.
    fn episode_info<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        info_dict(py, &self.v().episode_info())
    }

    /// Sum the tractive energy at the wheels by sign from the next reset on (episode info `tractive_positive_j`,
    /// `tractive_negative_j`).
    fn set_track_energy(&mut self, on: bool) {
        self.v().set_track_energy(on)
    }

    /// (vehicle speed m/s, SOC, engine torque N.m, EM torque N.m) at the current point, for the episode's picture.
    fn sample(&mut self) -> (f64, f64, f64, f64) {
        let v = self.v();
        let (engine, em) = v.torques();
        let o = v.outputs();
        (o.vehicle_speed, o.soc, engine, em)
    }

    /// The reference speed [m/s] at every communication point of the episode (steps + 1 values).
    fn reference(&mut self) -> Vec<f64> {
        self.v().spec().feed.at_point.clone()
    }

    /// Drives one whole episode from a reset with the EM torques in `torques` (float64 bytes, one per step, N.m),
    /// entirely in Rust without the GIL; returns the seconds the loop took (the no-FMI floor of the benchmark).
    fn run_torques(&mut self, py: Python<'_>, torques: &[u8]) -> PyResult<f64> {
        let t = f64s_from("torques", torques)?;
        let v = self.v();
        if t.len() != v.steps() {
            return Err(value_error(format!(
                "torques: {} values for an episode of {} steps",
                t.len(),
                v.steps()
            )));
        }
        py.detach(|| {
            v.reset(None)?;
            let mut obs = vec![0.0; v.spec().features.len()];
            let start = std::time::Instant::now();
            for &x in &t {
                v.step_torque(x)?;
                v.observe(&mut obs);
            }
            Ok::<f64, String>(start.elapsed().as_secs_f64())
        })
        .map_err(value_error)
    }
}

/// N vehicles stepped in one call.
#[pyclass(module = "hevsim._core")]
pub struct Batch {
    batch: Mutex<VehicleBatch>,
    obs: Vec<f64>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    reset: Vec<bool>,
}

#[pymethods]
impl Batch {
    #[new]
    #[pyo3(signature = (num_envs, cycle, params=None, action_space="paper", torque_range=None, reward="paper", observation=vec!["vehicle_speed".to_string(), "torque_demand".to_string(), "soc".to_string()]))]
    fn new(
        num_envs: usize,
        cycle: &str,
        params: Option<&Bound<'_, PyDict>>,
        action_space: &str,
        torque_range: Option<(f64, f64)>,
        reward: &str,
        observation: Vec<String>,
    ) -> PyResult<Batch> {
        let spec = spec_of(
            cycle,
            params,
            action_space,
            torque_range,
            reward,
            observation,
        )?;
        let m = spec.features.len();
        let vehicles = (0..num_envs)
            .map(|_| Vehicle::new(spec.clone()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(value_error)?;
        Ok(Batch {
            batch: Mutex::new(VehicleBatch::new(vehicles).map_err(value_error)?),
            obs: vec![0.0; num_envs * m],
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            reset: vec![false; num_envs],
        })
    }

    fn spaces<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spaces_info(py, inner(&mut self.batch).vehicle(0))
    }

    /// Resets every vehicle (vehicle i to `soc_init[i]`, None: the parameter); returns the observations.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        soc_init: Vec<Option<f64>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let b = inner(&mut self.batch);
        b.reset(&soc_init, &mut self.obs).map_err(value_error)?;
        let m = b.features();
        observations(py, &self.obs, m)
    }

    /// One step of every vehicle with `actions` (a contiguous float64 array, one per vehicle), without the GIL.
    /// Returns new arrays (observations `n x features`, rewards, terminated).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let a = actions
            .as_slice()
            .map_err(|e| value_error(format!("actions: {e}")))?;
        let Batch {
            batch,
            obs,
            rewards,
            terminated,
            reset,
        } = self;
        let batch = inner(batch);
        let m = batch.features();
        py.detach(|| {
            batch.step(
                a,
                BatchOut {
                    obs,
                    rewards,
                    terminated,
                    reset,
                },
            )
        })
        .map_err(value_error)?;
        Ok((
            observations(py, &self.obs, m)?,
            PyArray1::from_slice(py, &self.rewards),
            PyArray1::from_slice(py, &self.terminated),
        ))
    }

    /// The initial SOC of vehicle i's next autoreset (None: the parameter's).
    #[pyo3(signature = (i, soc_init=None))]
    fn set_reset_soc(&mut self, i: usize, soc_init: Option<f64>) -> PyResult<()> {
        inner(&mut self.batch)
            .set_reset_soc(i, soc_init)
            .map_err(value_error)
    }

    /// Ends vehicle i's episode here (a time limit truncated it): its next step resets it, as after the cycle's end.
    fn end_episode(&mut self, i: usize) -> PyResult<()> {
        inner(&mut self.batch).end_episode(i).map_err(value_error)
    }

    /// The figures of vehicle i's episode (so far; at the step that terminated it, the whole episode).
    fn episode_info<'py>(&mut self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let b = inner(&mut self.batch);
        if i >= b.len() {
            return Err(value_error(format!("vehicle {i} of {}", b.len())));
        }
        info_dict(py, &b.episode_info(i))
    }
}

/// One of the project's controllers, bound to an environment's vehicle.
#[pyclass(module = "hevsim._core", name = "Baseline")]
pub struct PyBaseline {
    baseline: Mutex<Baseline>,
}

#[pymethods]
impl PyBaseline {
    #[new]
    #[pyo3(signature = (env, strategy, warm_start="cold", learning="train", config="paper", seed=0, qtable_path=None))]
    fn new(
        env: &mut Env,
        strategy: &str,
        warm_start: &str,
        learning: &str,
        config: &str,
        seed: u64,
        qtable_path: Option<std::path::PathBuf>,
    ) -> PyResult<PyBaseline> {
        let spec = BaselineSpec {
            strategy: strategy.into(),
            warm_start: warm_start.into(),
            learning: learning.into(),
            config: config.into(),
            seed,
            qtable_path,
        };
        Ok(PyBaseline {
            baseline: Mutex::new(
                Baseline::new(&spec, &env.v().spec().params).map_err(value_error)?,
            ),
        })
    }

    /// One episode on `env` from `soc_init`: (info, run kind, commands).
    #[pyo3(signature = (env, soc_init=None))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        env: &mut Env,
        soc_init: Option<f64>,
    ) -> PyResult<(Bound<'py, PyDict>, String, Vec<f64>)> {
        let b = inner(&mut self.baseline);
        let v = env.v();
        let run = py.detach(|| b.run(v, soc_init)).map_err(value_error)?;
        let info = info_dict(py, &run.info)?;
        info.set_item("controller_return", run.summary.episode_return)?;
        info.set_item("iteration", run.summary.iteration)?;
        Ok((info, run.summary.run.as_str().to_string(), run.commands))
    }
}

/// The DP bound of the env's cycle and vehicle: (summary as JSON text, EM torque schedule).
#[pyfunction]
#[pyo3(signature = (env, soc_points=2001, soc_init=None, threads=0))]
fn dp_bound(
    py: Python<'_>,
    env: &mut Env,
    soc_points: usize,
    soc_init: Option<f64>,
    threads: usize,
) -> PyResult<(String, Vec<f64>)> {
    let spec = env.v().spec();
    let (params, cycle) = (&spec.params, &spec.feed.cycle);
    let sol = py
        .detach(|| baselines::dp_bound(params, cycle, soc_points, soc_init, threads))
        .map_err(value_error)?;
    let json = serde_json::to_string(&sol.summary()).map_err(value_error)?;
    Ok((json, sol.em_torque_schedule()))
}

enum BalanceError {
    Python(PyErr),
    Plan(ChargeBalanceError),
}

impl From<ChargeBalanceError> for BalanceError {
    fn from(e: ChargeBalanceError) -> Self {
        BalanceError::Plan(e)
    }
}

/// The charge-balanced economy (`optimal::charge_balance`) of a policy on the env's vehicle. `run(soc_init)` is
/// called once per run the rule needs and must drive one whole episode from that SOC and return its info dict
/// (`fuel_g`, `distance_m`, `soc_final`, `trace_followed`). Returns the result as JSON text.
#[pyfunction]
#[pyo3(signature = (env, run, soc_inits=None))]
fn charge_balanced(
    env: &Bound<'_, Env>,
    run: &Bound<'_, PyAny>,
    soc_inits: Option<Vec<f64>>,
) -> PyResult<String> {
    // The runs step this env through `run`: its borrow must end here.
    let params = env.borrow_mut().v().spec().params.clone();
    let mut plan = BalancePlan::default();
    if let Some(s) = soc_inits {
        plan.nominal = s.len() / 2;
        plan.soc_inits = s;
    }
    let pt = Powertrain::new(params, hevsim_powertrain::maps::Maps::embedded_arc());
    let one = |soc: f64| -> Result<BalanceRun, BalanceError> {
        let get = |d: &Bound<'_, PyAny>, k: &str| -> PyResult<f64> {
            d.get_item(k).and_then(|v| v.extract::<f64>()).map_err(|_| {
                value_error(format!(
                    "charge_balanced: the run's info has no number {k:?}"
                ))
            })
        };
        let info = run.call1((soc,)).map_err(BalanceError::Python)?;
        let (fuel, distance, soc_final) = (
            get(&info, "fuel_g").map_err(BalanceError::Python)?,
            get(&info, "distance_m").map_err(BalanceError::Python)?,
            get(&info, "soc_final").map_err(BalanceError::Python)?,
        );
        let trace_followed = info
            .get_item("trace_followed")
            .and_then(|v| v.extract::<bool>())
            .ok();
        Ok(BalanceRun {
            soc_initial: soc,
            soc_final,
            economy: FuelEconomy::from_soc(
                &pt,
                fuel,
                distance,
                soc,
                soc_final,
                DEFAULT_EQUIVALENCE_EFFICIENCY,
            ),
            trace_followed,
        })
    };
    match charge_balance::charge_balanced(&plan, one) {
        Ok(r) => serde_json::to_string(&r).map_err(value_error),
        Err(BalanceError::Python(e)) => Err(e),
        Err(BalanceError::Plan(e)) => Err(value_error(e)),
    }
}

/// Steps of one episode on `cycle` (a built-in name or a CSV path).
#[pyfunction]
fn cycle_steps(cycle: &str) -> PyResult<usize> {
    let feed = Feed::new(load_cycle(cycle).map_err(value_error)?).map_err(value_error)?;
    Ok(feed.steps)
}

/// Names of the plant parameters `params=` takes.
#[pyfunction]
fn parameter_names() -> Vec<&'static str> {
    plant_params::names()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<Batch>()?;
    m.add_class::<PyBaseline>()?;
    m.add_function(wrap_pyfunction!(dp_bound, m)?)?;
    m.add_function(wrap_pyfunction!(charge_balanced, m)?)?;
    m.add_function(wrap_pyfunction!(parameter_names, m)?)?;
    m.add_function(wrap_pyfunction!(cycle_steps, m)?)?;
    Ok(())
}
