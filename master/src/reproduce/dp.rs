//! The DP bound of `hevsim reproduce` and `hevsim optimal`: the DP solved on the quasi-static model, and its
//! decisions replayed through the plant FMU with the driver in the loop.

use std::path::Path;

use super::economy_of;
use crate::error::{Error, Result};
use crate::system::metrics::Metrics;
use crate::system::reference::{self, ReferenceFeed};
use crate::system::signals::{idx, SIGNALS};
use crate::system::{LoadedSystem, STEP};
use hevsim_control::PowertrainModel;
use hevsim_optimal::dp::{self, DpOptions};
use hevsim_powertrain::params::Arbitration;
use hevsim_powertrain::powertrain::Powertrain;
use hevsim_report::results::{DpResult, Economy};

/// Solves the DP on `cycle`, writes its controls (dp_controls.csv, dp_summary.json) into `out`, and replays the
/// EM torque schedule through the system's plant FMU.
pub fn dp_bound(
    sys: &LoadedSystem,
    cycle: &str,
    soc_points: usize,
    out: &Path,
) -> Result<DpResult> {
    let model = sys
        .plant_model()
        .map_err(|e| e.context(format!("the DP bound on {cycle}")))?;
    let pt: &Powertrain = &model;
    let c = reference::load_cycle(cycle)?;
    let opts = DpOptions {
        soc_points,
        ..DpOptions::default()
    };
    let sol = dp::solve(pt, &c, &opts).map_err(|e| Error::new(format!("DP on {cycle}: {e}")))?;
    crate::paths::output_dir(out)?;
    sol.write_csv(out)
        .map_err(|e| Error::new(format!("{}: {e}", out.display())))?;
    let e = &sol.economy;
    let model = Economy::from_fuel(pt, e.fuel_g, e.distance_m, sol.soc_init, sol.soc_final, 1.0);
    // The DP drives the cycle's speed exactly.
    let model = Economy {
        trace_followed: Some(true),
        long_excursions: Some(0),
        longest_excursion_s: Some(0.0),
        ..model
    };
    // Without the plant's gear (a plant that is not ours may not report it) the replay is the EM torque sequence.
    let has_gear = sys.wiring.plant.get(idx::GEAR).is_some();
    let m = match pt.params.arbitration {
        _ if !has_gear => {
            replay_schedule(sys, cycle, &Replay::EmTorque(&sol.em_torque_schedule()))?
        }
        Arbitration::Follow => {
            replay_schedule(sys, cycle, &Replay::EmTorque(&sol.em_torque_schedule()))?
        }
        Arbitration::Hold => replay_schedule(
            sys,
            cycle,
            &Replay::EngineTorque {
                model: pt,
                engine_torque: &sol.engine_torque_nm,
            },
        )?,
    };
    Ok(DpResult {
        cycle: cycle.into(),
        model,
        replay: economy_of(pt, &m),
        solve_seconds: sol.solve_time_s,
        soc_points,
    })
}

/// What a replay gives the plant at each step k.
pub enum Replay<'a> {
    /// `em[k]` as the EM command, open loop.
    EmTorque(&'a [f64]),
    /// The engine torque `engine_torque[k]` (0: engine off): the EM command is the one that leaves the engine
    /// exactly that torque at the driver's demand and the gear the plant reports at the step start (a supervisor
    /// that knows the DP's engine decisions). Under `Arbitration::Hold` the engine then keeps that torque over the
    /// step and the EM follows the driver.
    EngineTorque {
        model: &'a Powertrain,
        engine_torque: &'a [f64],
    },
}

impl Replay<'_> {
    fn command(&self, k: usize, torque_demand: f64, gear: f64) -> f64 {
        match self {
            Replay::EmTorque(em) => em.get(k).copied().unwrap_or(0.0),
            Replay::EngineTorque {
                model,
                engine_torque,
            } => {
                if torque_demand <= 0.0 {
                    return 0.0;
                }
                let te = engine_torque.get(k).copied().unwrap_or(0.0);
                let gear = (gear.round() as u8).clamp(1, 4);
                if te > 0.0 {
                    model.em_for_engine_torque(gear, torque_demand, te)
                } else {
                    // Engine off: the torque ECMS's engine-off candidate uses (rounding cannot leave the engine a
                    // sliver of demand).
                    PowertrainModel::electric_torque(*model, 0.0, gear, torque_demand)
                        .unwrap_or(0.0)
                }
            }
        }
    }
}

/// Runs the plant FMU alone over `cycle` with the commands of `replay` (what `hevsim optimal` replays): the
/// forward result of the DP's decisions with the driver in the loop.
pub fn replay_schedule(sys: &LoadedSystem, cycle: &str, replay: &Replay) -> Result<Metrics> {
    let c = reference::load_cycle(cycle)?;
    let feed = ReferenceFeed::new(&c, STEP)?;
    // The plant's variables through the system's connections (our plant: our names, no scaling).
    let conn = |signal: usize| {
        sys.wiring.plant.get(signal).ok_or_else(|| {
            Error::new(format!(
                "the DP replay needs the plant's {} connected (--map {}=THEIRS)",
                SIGNALS[signal].name, SIGNALS[signal].name
            ))
        })
    };
    let (c_ref, c_em) = (conn(idx::SPEED_REF)?, conn(idx::EM_TORQUE_CMD)?);
    let (v_ref, v_em) = (c_ref.vr, c_em.vr);
    let out_conns = [
        conn(idx::VEHICLE_SPEED)?,
        conn(idx::SOC)?,
        conn(idx::FUEL_MASS)?,
        conn(idx::DISTANCE)?,
        conn(idx::TORQUE_DEMAND)?,
    ];
    let outs = out_conns.map(|c| c.vr);
    let ours = |o: &mut [f64; 5]| {
        for (x, c) in o.iter_mut().zip(&out_conns) {
            if !c.scale.is_identity() {
                *x = c.scale.invert(*x);
            }
        }
    };
    let input = |c: &crate::system::mapping::Connection, x: f64| {
        if c.scale.is_identity() {
            x
        } else {
            c.scale.apply(x)
        }
    };
    let v_gear = match (replay, sys.wiring.plant.get(idx::GEAR)) {
        (_, Some(c)) => Some(c.vr),
        (Replay::EmTorque(_), None) => None,
        (Replay::EngineTorque { .. }, None) => {
            conn(idx::GEAR)?;
            None
        }
    };
    let fmi = |e: crate::fmi::FmiError| Error::from(e).context("DP replay through the plant FMU");
    let mut p = sys.plant.instantiate("plant-dp-replay").map_err(fmi)?;
    sys.apply_plant_params(&mut p).map_err(fmi)?;
    p.setup_experiment(None, feed.t0, Some(feed.end_time()))
        .map_err(fmi)?;
    p.enter_initialization_mode().map_err(fmi)?;
    p.exit_initialization_mode().map_err(fmi)?;
    let mut o = [0.0; 5];
    let mut gear = [1];
    p.get_real(&outs, &mut o).map_err(fmi)?;
    ours(&mut o);
    if let Some(g) = v_gear {
        p.get_integer(&[g], &mut gear).map_err(fmi)?;
    }
    let soc0 = o[1];
    let (mut within, mut max_err) = (1usize, 0.0f64);
    let mut time = Vec::with_capacity(feed.steps + 1);
    let mut target = Vec::with_capacity(feed.steps + 1);
    let mut driven = Vec::with_capacity(feed.steps + 1);
    time.push(feed.t0);
    target.push(feed.at_point[0]);
    driven.push(o[0]);
    for k in 0..feed.steps {
        let (v, slope) = feed.input(k, sys.wiring.feeding);
        p.set_real(
            &[v_ref, v_em],
            &[
                input(c_ref, v),
                input(c_em, replay.command(k, o[4], gear[0] as f64)),
            ],
        )
        .map_err(fmi)?;
        if sys.wiring.feeding == reference::Feeding::InputDerivatives {
            p.set_real_input_derivatives(&[v_ref], &[1], &[c_ref.scale.factor * slope])
                .map_err(fmi)?;
        }
        p.do_step(feed.time(k), STEP).map_err(fmi)?;
        p.get_real(&outs, &mut o).map_err(fmi)?;
        ours(&mut o);
        if let Some(g) = v_gear {
            p.get_integer(&[g], &mut gear).map_err(fmi)?;
        }
        let err = (o[0] - feed.at_point[k + 1]).abs();
        time.push(feed.time(k + 1));
        target.push(feed.at_point[k + 1]);
        driven.push(o[0]);
        max_err = max_err.max(err);
        within += (err <= 2.0 * hevsim_powertrain::units::MPH_TO_MPS) as usize;
    }
    p.terminate().map_err(fmi)?;
    Ok(Metrics {
        mpg: hevsim_powertrain::units::mpg(o[3], o[2]),
        fuel_g: o[2],
        distance_m: o[3],
        soc_initial: soc0,
        soc_final: o[1],
        max_speed_error_mps: max_err,
        battery_energy_net_j: f64::NAN,
        time_within_2mph: within as f64 / (feed.steps + 1) as f64,
        points: feed.steps + 1,
        drive_quality: crate::system::metrics::rate(&time, &target, &driven, &sys.wiring.road),
    })
}
