//! The charge-balanced economy of a system on a cycle: [`hevsim_optimal::charge_balance`]'s rule (J1711's
//! regression over initial SOCs, else back-to-back repeats until charge-sustaining) driven through the FMUs.
//!
//! [`charge_balanced`] takes any way to run the evaluation from an initial SOC, so the rule does not depend on how
//! a run is made. [`SocRunner`] is the way for a loaded system whose plant has our `soc_init` parameter (under its
//! own name or mapped, [`super::mapping`]): one plant and one controller instance, the cycle run again and again
//! (fmi2Reset between runs, as for training episodes) with the initial SOC written before each initialisation,
//! over every other parameter the user set, so each run differs from the system's own runs by the initial SOC
//! alone. Runs are not recorded (no timeseries): only their totals count.
//!
//! A plant whose initial SOC cannot be set gets [`BackToBack`]: the cycle driven again and again in one continuous
//! simulation, each repeat starting where the previous ended ([`hevsim_optimal::charge_balance::back_to_back`]).
//! Continuing the simulation (no fmi2Reset, no fmi2Terminate between repeats, time running on) needs nothing of
//! the FMU beyond fmi2DoStep, unlike fmi2GetFMUstate / fmi2SetFMUstate (an optional capability most exported
//! plants lack), and it carries over every state of both FMUs, the SOC and whatever else the plant keeps (its
//! driver, thermal states), as a dynamometer's back-to-back test does; it is one long concatenated reference
//! driven only as far as needed. The cycle should end at the speed it starts at (the shipped cycles start and end
//! at rest); otherwise the reference jumps where repeats meet, which the summary names.
//!
//! [`not_checked`] lists what a figure of the system cannot check (a plant without our totals, its pack unknown to
//! the master, its initial SOC not settable), for the summary and the terminal line.

use std::sync::Arc;

use hevsim_optimal::charge_balance::{
    self as cb, BalancePlan, BalanceRun, ChargeBalanceError, ChargeBalanced,
};
use hevsim_optimal::economy::FuelEconomy;

use super::mapping::ParameterLink;
use super::metrics::{Accumulator, Metrics};
use super::params::{self, Value};
use super::reference::ReferenceFeed;
use super::{ControllerSetup, LoadedSystem, System, Wiring};
use crate::error::{Error, Result};

/// The plant parameter that sets the initial state of charge.
pub const SOC_INIT_PARAMETER: &str = "soc_init";

/// How far the SOC a run starts at may differ from the one written: the plant's SOC output at t0 is the parameter
/// itself, up to its own rounding.
const SOC_START_TOLERANCE: f64 = 1e-9;

/// How far inside the plant's SOC window (`soc_min`, `soc_max`) a run starts at the least. Our plant refuses an
/// initial SOC on a limit (it requires `soc_min < soc_init < soc_max`), and a repeat after one that drained the pack
/// ends on `soc_min` exactly; 1e-6 of SOC is about 20 J of the shipped pack, nothing against the 1 % tolerance.
pub const SOC_LIMIT_MARGIN: f64 = 1e-6;

impl From<ChargeBalanceError> for Error {
    fn from(e: ChargeBalanceError) -> Error {
        Error::new(e.to_string())
    }
}

/// Apply `plan`: `run(soc_init)` drives the evaluation once from that initial SOC and returns its totals, `economy`
/// prices a run (its NEC, fuel energy, raw and 0.30-corrected mpg). Errors: a run's error, a bad plan.
pub fn charge_balanced(
    plan: &BalancePlan,
    mut run: impl FnMut(f64) -> Result<Metrics>,
    economy: impl Fn(&Metrics) -> FuelEconomy,
) -> Result<ChargeBalanced> {
    cb::charge_balanced(plan, |soc: f64| -> Result<BalanceRun> {
        let m = run(soc).map_err(|e| e.context(format!("charge balance: run from SOC {soc}")))?;
        Ok(BalanceRun {
            trace_followed: Some(m.trace_followed()),
            soc_initial: m.soc_initial,
            soc_final: m.soc_final,
            economy: economy(&m),
        })
    })
}

/// Runs of one system on one cycle from any initial SOC.
pub struct SocRunner {
    system: System,
    base: Arc<Wiring>,
    /// Our `soc_init` on the plant.
    link: ParameterLink,
    plant: String,
    feed: ReferenceFeed,
    setup: ControllerSetup,
    /// The plant's `soc_min` and `soc_max` (set by the user, else their start values), when it has them.
    window: Option<(f64, f64)>,
}

/// Our parameter `ours` as the system sets it, in our units: the user's assignment to the plant variable it is
/// linked to, else that variable's start value.
fn our_parameter(sys: &LoadedSystem, ours: &str) -> Option<f64> {
    let link = sys.wiring.plant.parameter(ours)?;
    let set = sys
        .wiring
        .plant_params
        .iter()
        .rev()
        .find(|a| a.vr == link.vr)
        .map(|a| &a.value);
    match set {
        Some(Value::Real(x)) => Some(link.scale.invert(*x)),
        _ => link.start,
    }
}

/// Whether the system's plant has a settable initial SOC (our `soc_init`, by name or mapped).
pub fn soc_settable(sys: &LoadedSystem) -> bool {
    sys.wiring.plant.parameter(SOC_INIT_PARAMETER).is_some()
}

impl SocRunner {
    /// One instance pair of `sys` for runs of `feed` with `setup`. Errors when the plant has no settable initial
    /// SOC (the error says why).
    pub fn new(
        sys: &LoadedSystem,
        feed: ReferenceFeed,
        setup: ControllerSetup,
    ) -> Result<SocRunner> {
        let Some(link) = sys.wiring.plant.parameter(SOC_INIT_PARAMETER).cloned() else {
            let why = sys
                .wiring
                .plant
                .missing_parameter(SOC_INIT_PARAMETER)
                .unwrap_or("no soc_init parameter");
            return Err(Error::new(format!(
                "charge balance needs the plant's initial SOC parameter: {why}"
            )));
        };
        Ok(SocRunner {
            system: sys.instantiate("_charge_balance")?,
            base: sys.wiring.clone(),
            link,
            plant: format!("plant FMU {}", sys.plant_path().display()),
            feed,
            setup,
            window: our_parameter(sys, "soc_min").zip(our_parameter(sys, "soc_max")),
        })
    }

    /// One run of the cycle from `soc_init` (moved [`SOC_LIMIT_MARGIN`] inside the plant's SOC window when it is on
    /// or beyond a limit), its totals. Errors: the run's, or a run that did not start at the SOC written (the
    /// plant's `soc_init` does not set its initial state of charge).
    pub fn run(&mut self, soc_init: f64) -> Result<Metrics> {
        let soc_init = match self.window {
            Some((lo, hi)) if lo + SOC_LIMIT_MARGIN < hi - SOC_LIMIT_MARGIN => {
                soc_init.clamp(lo + SOC_LIMIT_MARGIN, hi - SOC_LIMIT_MARGIN)
            }
            _ => soc_init,
        };
        let mut w: Wiring = (*self.base).clone();
        w.plant_params.retain(|a| a.vr != self.link.vr);
        w.plant_params
            .push(params::mapped(&self.link, soc_init, &self.plant)?);
        self.system.w = Arc::new(w);
        let result = self.system.run_episode(&self.feed, &self.setup, None);
        self.system.w = self.base.clone();
        match result {
            Ok(ep) if (ep.metrics.soc_initial - soc_init).abs() > SOC_START_TOLERANCE => {
                Err(Error::new(format!(
                    "charge balance: the run with {SOC_INIT_PARAMETER} = {soc_init} (plant parameter {}) started at \
                     SOC {}: the plant's {} does not set its initial state of charge (check the --map factor)",
                    self.link.theirs, ep.metrics.soc_initial, self.link.theirs
                )))
            }
            Ok(ep) => Ok(ep.metrics),
            Err(f) => Err(f.error.context(format!(
                "run stopped after {} of {} steps",
                f.steps, self.feed.steps
            ))),
        }
    }
}

/// Back-to-back repeats of one system on one cycle in one continuous simulation (see the module).
pub struct BackToBack {
    system: System,
    feed: ReferenceFeed,
    setup: ControllerSetup,
    /// Start time of the next repeat.
    next_t0: f64,
    repeats: usize,
    /// Both instances are initialised and not terminated.
    open: bool,
}

impl BackToBack {
    /// One instance pair of `sys` for repeats of `feed` with `setup`.
    pub fn new(
        sys: &LoadedSystem,
        feed: ReferenceFeed,
        setup: ControllerSetup,
    ) -> Result<BackToBack> {
        Ok(BackToBack {
            system: sys.instantiate("_back_to_back")?,
            next_t0: feed.t0,
            feed,
            setup,
            repeats: 0,
            open: false,
        })
    }

    /// Drive the next repeat from the state the previous one left (the first from the plant's initial state);
    /// its totals. An error abandons the simulation.
    pub fn next_repeat(&mut self) -> Result<Metrics> {
        let mut feed = self.feed.clone();
        feed.t0 = self.next_t0;
        let n = self.repeats + 1;
        let result = (|| -> Result<Metrics> {
            if !self.open {
                self.system.start_until(&feed, &self.setup, None)?;
                self.open = true;
            }
            let w = self.system.w.clone();
            let mut acc = Accumulator::new(w.has_fuel_mass, w.has_distance, feed.steps + 1, w.road);
            let mut done = 0;
            self.system
                .run_steps(&feed, &mut acc, &mut None, &mut done)
                .map_err(|e| e.context(format!("stopped after {done} of {} steps", feed.steps)))?;
            let t = feed.end_time();
            self.system
                .read_plant(true)
                .map_err(|e| self.system.fail(super::Who::Plant, t, e))?;
            acc.observe(
                feed.steps,
                t,
                feed.at_point[feed.steps],
                &self.system.values,
                feed.h,
                true,
            );
            Ok(acc.summary())
        })();
        match result {
            Ok(m) => {
                self.repeats = n;
                self.next_t0 = feed.end_time();
                Ok(m)
            }
            Err(e) => {
                self.abandon();
                Err(e.context(format!("back-to-back repeat {n}")))
            }
        }
    }

    /// End the simulation: the controller's inputs set from the final outputs, both instances terminated (the
    /// controller, learning off, writes nothing).
    pub fn finish(&mut self) -> Result<()> {
        if !self.open {
            return Ok(());
        }
        self.open = false;
        let t = self.next_t0;
        let s = &mut self.system;
        s.set_controller_inputs()
            .and_then(|()| s.controller.terminate())
            .map_err(|e| s.fail(super::Who::Controller, t, e))?;
        s.plant
            .terminate()
            .map_err(|e| s.fail(super::Who::Plant, t, e))
    }

    fn abandon(&mut self) {
        if self.open {
            self.system.abandon();
            self.open = false;
        }
    }
}

impl Drop for BackToBack {
    fn drop(&mut self) {
        self.abandon();
    }
}

/// The charge-balanced economy by back-to-back repeats (`why`: why this method), each repeat priced by `economy`.
pub fn back_to_back(
    runner: &mut BackToBack,
    why: &str,
    economy: impl Fn(&Metrics) -> FuelEconomy,
) -> Result<ChargeBalanced> {
    let out = cb::back_to_back(cb::MAX_REPEATS, why, || -> Result<BalanceRun> {
        let m = runner.next_repeat()?;
        Ok(BalanceRun {
            trace_followed: Some(m.trace_followed()),
            soc_initial: m.soc_initial,
            soc_final: m.soc_final,
            economy: economy(&m),
        })
    })?;
    runner.finish()?;
    Ok(out)
}

/// What a figure of `sys` cannot check, each with why: the plant's totals the master integrates itself, a pack it
/// does not know, and (for the charge balance, `balanced`) an initial SOC it cannot set or a SOC window it cannot
/// read, and a cycle whose repeats do not join (`feed`).
pub fn not_checked(sys: &LoadedSystem, balanced: Option<&ReferenceFeed>) -> Vec<String> {
    use super::signals::idx;
    let w = &sys.wiring;
    let ours = sys.plant.description().model_name == "HevPlant";
    let mut out = Vec::new();
    if w.plant.get(idx::FUEL_MASS).is_none() {
        out.push(
            "fuel mass: the plant has no fuel_mass output (fuel integrated from fuel_rate)"
                .to_string(),
        );
    }
    if w.plant.get(idx::DISTANCE).is_none() {
        out.push(
            "distance: the plant has no distance output (integrated from vehicle_speed, trapezoidal)".to_string(),
        );
    }
    if !ours {
        out.push(
            "battery energy: the plant's pack is unknown to the master (NEC is the integral of battery_power, the \
             terminal energy)"
                .to_string(),
        );
    }
    if let Some(feed) = balanced {
        match w.plant.missing_parameter(SOC_INIT_PARAMETER) {
            Some(why) => {
                out.push(format!(
                    "initial SOC not settable ({why}): back-to-back repeats from the plant's own initial state"
                ));
                let (a, b) = (feed.at_point[0], feed.at_point[feed.steps]);
                if (a - b).abs() > super::metrics::TRACKING_TOLERANCE_MPS {
                    out.push(format!(
                        "cycle {}: it ends at {b} m/s and starts at {a} m/s, so the reference jumps where repeats meet",
                        feed.cycle
                    ));
                }
            }
            None => {
                if our_parameter(sys, "soc_min")
                    .zip(our_parameter(sys, "soc_max"))
                    .is_none()
                {
                    out.push(
                        "SOC window: the plant has no soc_min / soc_max parameters (none mapped), so initial SOCs are \
                         not kept inside its window"
                            .to_string(),
                    );
                }
            }
        }
    }
    out
}
