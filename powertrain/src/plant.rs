//! The forward-looking plant: driver in the loop, fixed sub-steps inside each communication step.
//!
//! Per sub-step of length `dt` (explicit Euler, inputs held): the driver sees `v_ref(tau) - v` at the sub-step's
//! start, the gear is selected for `v` and the driver's demand, [`Powertrain::evaluate`] gives the component torques, powers and the fuel
//! rate (under `Arbitration::Hold` only at the step's first sub-step; the others keep the engine it gave,
//! [`Powertrain::evaluate_held`]), and the vehicle integrates `m dv/dt = F_wheels - F_road(v) - F_friction` with
//! those forces held. SOC integrates the held current. The [`EnergyLedger`] records the exact energy of each flow under these held
//! torques and powers (mechanical work uses the distance actually travelled), so it closes to rounding: any
//! inconsistency between the dynamics and the component models shows up as a residual.

use crate::driver::{Driver, DriverState, Pedals};
use crate::em::EmCommand;
use crate::float;
use crate::maps::Maps;
use crate::params::{Arbitration, ParamError, PlantParams};
use crate::powertrain::{CellHints, HeldEngine, OperatingPoint, Powertrain};
use crate::vehicle::{Motion, RoadLoad, VehicleState};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;

/// Plant outputs (FMU variable names). `fuel_rate` and `battery_power` are means over the last communication
/// step; everything else is instantaneous at the communication point, computed as the coming step's first sub-step
/// will see it (with the step's end-of-step reference and EM command: `torque_demand` is the demand the plant applies
/// at the start of the next step when the reference continues as it ended, and depends directly on `speed_ref`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantOutputs {
    /// m/s.
    pub vehicle_speed: f64,
    /// N.m, driver demand at the transmission input (0 while braking).
    pub torque_demand: f64,
    pub soc: f64,
    /// g/s, mean over the last step.
    pub fuel_rate: f64,
    /// W, battery terminal power, positive = discharge, mean over the last step.
    pub battery_power: f64,
    /// N.m.
    pub engine_torque: f64,
    /// rad/s (0 when the engine is off).
    pub engine_speed: f64,
    /// N.m, total EM torque at its shaft (supervisor + regenerative braking).
    pub em_torque: f64,
    /// rad/s.
    pub em_speed: f64,
    pub gear: i32,
    /// g, cumulative.
    pub fuel_mass: f64,
    /// m, cumulative.
    pub distance: f64,
}

/// Energy \[J\] of every flow since the start, for an energy-balance check:
/// `fuel + battery_chemical = engine_loss + clutch_slip + transmission_loss + em_loss + em_gear_loss +
/// battery_resistive + aero + rolling + grade + friction_brake + kinetic` (see [`EnergyLedger::residual`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyLedger {
    /// Fuel burnt times LHV.
    pub fuel: f64,
    /// Fuel energy not delivered at the engine shaft.
    pub engine_loss: f64,
    /// Slipping clutch below the idle speed of 1st gear.
    pub clutch_slip: f64,
    /// Gearbox + final drive (1 - eta_trans of the engine's power).
    pub transmission_loss: f64,
    /// Uoc * I integrated (positive = out of the cells).
    pub battery_chemical: f64,
    /// I² R integrated.
    pub battery_resistive: f64,
    /// EM + inverter (electrical minus shaft power).
    pub em_loss: f64,
    /// EM reduction gear (eta_EM_mech in the direction of power flow).
    pub em_gear_loss: f64,
    pub aero: f64,
    pub rolling: f64,
    /// Work against gravity (negative downhill).
    pub grade: f64,
    pub friction_brake: f64,
    /// Kinetic energy now minus at the start.
    pub kinetic: f64,
}

impl EnergyLedger {
    /// Sources: fuel + chemical energy out of the battery.
    pub fn sources(&self) -> f64 {
        self.fuel + self.battery_chemical
    }
    /// Losses, road work and kinetic energy change.
    pub fn sinks(&self) -> f64 {
        self.engine_loss
            + self.clutch_slip
            + self.transmission_loss
            + self.battery_resistive
            + self.em_loss
            + self.em_gear_loss
            + self.aero
            + self.rolling
            + self.grade
            + self.friction_brake
            + self.kinetic
    }
    /// `sources - sinks` \[J\]; zero up to rounding.
    pub fn residual(&self) -> f64 {
        self.sources() - self.sinks()
    }
}

/// Everything that determines the plant's future (for FMU get/set state and rollback).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantState {
    /// s, time of the last communication point.
    pub time: f64,
    pub vehicle: VehicleState,
    pub soc: f64,
    /// 1-based gear.
    pub gear: u8,
    pub driver: DriverState,
    /// g, cumulative.
    pub fuel_mass: f64,
    pub ledger: EnergyLedger,
    /// Outputs at the last communication point.
    pub outputs: PlantOutputs,
}

/// A `step` call the plant refuses.
#[derive(Clone, Debug, PartialEq)]
pub struct StepError(pub String);

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StepError {}

#[derive(Clone, Debug)]
pub struct Plant {
    pt: Powertrain,
    driver: Driver,
    /// `state.outputs` holds every output except the three of [`Deferred`].
    state: PlantState,
    deferred: Deferred,
    /// Where the last sub-step's map lookups landed (speed only, not state: results do not depend on them).
    hints: CellHints,
    /// Integrate the [`EnergyLedger`]. Nothing else depends on it, so a caller that does not read it (the FMU)
    /// switches it off and saves its share of every sub-step.
    keep_ledger: bool,
}

/// Engine torque, engine speed and EM torque at the communication point need a powertrain evaluation of their own;
/// it is made when one of them is first read after a step. A master that reads only the controller's inputs at most
/// steps (training) saves one evaluation per step.
#[derive(Clone, Debug)]
struct Deferred {
    /// End-of-step reference and EM command they are evaluated with.
    speed_ref: f64,
    em_torque_cmd: f64,
    /// (engine_torque, engine_speed, em_torque) once evaluated.
    values: std::cell::Cell<Option<[f64; 3]>>,
}

impl Deferred {
    fn new(speed_ref: f64, em_torque_cmd: f64) -> Deferred {
        Deferred {
            speed_ref,
            em_torque_cmd,
            values: std::cell::Cell::new(None),
        }
    }
}

impl Plant {
    /// Validates the parameters and starts at rest, in 1st gear, at `soc_init`.
    pub fn new(params: PlantParams, maps: Arc<Maps>) -> Result<Plant, ParamError> {
        let pt = Powertrain::try_new(params, maps)?;
        let driver = Driver::new(&pt.params);
        let state = Plant::initial_state(&pt);
        let mut plant = Plant {
            pt,
            driver,
            state,
            deferred: Deferred::new(0.0, 0.0),
            hints: CellHints::default(),
            keep_ledger: true,
        };
        plant.update_outputs(0.0, 0.0);
        Ok(plant)
    }

    fn initial_state(pt: &Powertrain) -> PlantState {
        PlantState {
            time: 0.0,
            vehicle: VehicleState::default(),
            soc: pt.params.soc_init,
            gear: 1,
            driver: DriverState::default(),
            fuel_mass: 0.0,
            ledger: EnergyLedger::default(),
            outputs: PlantOutputs {
                soc: pt.params.soc_init,
                gear: 1,
                ..PlantOutputs::default()
            },
        }
    }

    /// Back to the initial state (same parameters).
    pub fn reset(&mut self) {
        self.state = Plant::initial_state(&self.pt);
        self.update_outputs(0.0, 0.0);
    }

    pub fn params(&self) -> &PlantParams {
        &self.pt.params
    }
    pub fn powertrain(&self) -> &Powertrain {
        &self.pt
    }
    pub fn outputs(&self) -> PlantOutputs {
        let mut o = self.state.outputs;
        [o.engine_torque, o.engine_speed, o.em_torque] = self.deferred_outputs();
        o
    }

    /// [`Self::outputs`] without evaluating the deferred three (engine torque and speed, EM torque), which are then
    /// stale: for readers of the other outputs.
    pub fn outputs_except_operating_point(&self) -> &PlantOutputs {
        &self.state.outputs
    }

    /// (engine_torque, engine_speed, em_torque) at the communication point.
    pub fn deferred_outputs(&self) -> [f64; 3] {
        let d = &self.deferred;
        if let Some(v) = d.values.get() {
            return v;
        }
        let s = &self.state;
        let v = s.vehicle.speed;
        let pedals = self
            .driver
            .peek(&s.driver, d.speed_ref.max(0.0), v, self.pt.params.substep);
        let gear = self
            .pt
            .select_gear(v, s.gear, self.driver.torque_demand(&pedals));
        let cmd = EmCommand::new(&self.pt.maps, d.em_torque_cmd);
        let hints = &mut CellHints::default();
        let op = self.evaluate(v, gear, &pedals, cmd, self.pt.params.substep, hints);
        let out = [op.engine_torque, op.engine_speed, op.em_torque];
        d.values.set(Some(out));
        out
    }
    pub fn ledger(&self) -> &EnergyLedger {
        &self.state.ledger
    }

    /// Stop (or resume) integrating the energy ledger, which then stays as it is. The physics do not depend on it:
    /// it is the check that the energy balance closes, for tests and diagnostics. The FMU, which has no output for
    /// it, does not keep it.
    pub fn set_keep_ledger(&mut self, keep: bool) {
        self.keep_ledger = keep;
    }
    pub fn state(&self) -> PlantState {
        PlantState {
            outputs: self.outputs(),
            ..self.state.clone()
        }
    }
    pub fn set_state(&mut self, s: PlantState) {
        let o = &s.outputs;
        self.deferred = Deferred::new(0.0, 0.0);
        self.deferred
            .values
            .set(Some([o.engine_torque, o.engine_speed, o.em_torque]));
        self.state = s;
    }

    /// Recomputes the instantaneous outputs for the current state and the given inputs, without advancing time
    /// (the mean outputs `fuel_rate` and `battery_power` are kept). For an FMU after inputs change at a
    /// communication point (e.g. before the first step).
    pub fn update_outputs(&mut self, speed_ref: f64, em_torque_cmd: f64) {
        let s = &self.state;
        let v = s.vehicle.speed;
        let pedals = self
            .driver
            .peek(&s.driver, speed_ref.max(0.0), v, self.pt.params.substep);
        let torque_demand = self.driver.torque_demand(&pedals);
        let gear = self.pt.select_gear(v, s.gear, torque_demand);
        let o = &mut self.state.outputs;
        o.vehicle_speed = v;
        o.torque_demand = torque_demand;
        o.soc = self.state.soc;
        o.em_speed = self.pt.em.speed(v);
        o.gear = gear as i32;
        o.fuel_mass = self.state.fuel_mass;
        o.distance = self.state.vehicle.distance;
        self.deferred = Deferred::new(speed_ref, em_torque_cmd);
    }

    #[inline]
    fn evaluate(
        &self,
        v: f64,
        gear: u8,
        pedals: &Pedals,
        em_cmd: EmCommand,
        dt: f64,
        hints: &mut CellHints,
    ) -> OperatingPoint {
        self.pt.evaluate_command(
            v,
            gear,
            self.driver.torque_demand(pedals),
            em_cmd,
            pedals.brake,
            self.state.soc,
            dt,
            hints,
        )
    }

    /// Integrates over `[t, t + h]`. Inside the step the reference is `speed_ref + speed_ref_der * (tau - t)`
    /// (clamped at 0); `em_torque_cmd` [N.m, EM shaft] is held. Sub-steps are `params.substep` long, the last one
    /// shortened when `h` is not a multiple (within 1e-9). `h = 0` only refreshes the outputs.
    pub fn step(
        &mut self,
        t: f64,
        h: f64,
        speed_ref: f64,
        speed_ref_der: f64,
        em_torque_cmd: f64,
    ) -> Result<(), StepError> {
        if !(h.is_finite() && h >= 0.0) {
            return Err(StepError(format!(
                "communication step size {h} at t = {t} must be finite and >= 0"
            )));
        }
        for (name, x) in [
            ("t", t),
            ("speed_ref", speed_ref),
            ("speed_ref derivative", speed_ref_der),
            ("em_torque_cmd", em_torque_cmd),
        ] {
            if !x.is_finite() {
                return Err(StepError(format!("{name} = {x} at t = {t} is not finite")));
            }
        }
        let sub = self.pt.params.substep;
        let n = if h > 0.0 {
            // ceil(q) without the libm call (q > -1 is finite; the cast saturates far beyond any step).
            let q = h / sub - 1e-9;
            let whole = q as usize;
            whole.saturating_add(usize::from((whole as f64) < q)).max(1)
        } else {
            0
        };
        let (mut fuel, mut energy) = (0.0, 0.0);
        let cmd = EmCommand::new_from(&self.pt.maps, em_torque_cmd, &mut self.hints.em_command);
        let hold = self.pt.params.arbitration == Arbitration::Hold;
        let mut held = None;
        for k in 0..n {
            let tau = k as f64 * sub;
            let dt = if k + 1 == n { h - tau } else { sub };
            let r = float::max(speed_ref + speed_ref_der * tau, 0.0);
            let (f, e) = self.substep(r, dt, cmd, &mut held);
            if !hold {
                held = None;
            }
            fuel += f;
            energy += e;
        }
        if h > 0.0 {
            self.state.outputs.fuel_rate = fuel / h;
            self.state.outputs.battery_power = energy / h;
        }
        self.state.time = t + h;
        self.update_outputs(speed_ref + speed_ref_der * h, em_torque_cmd);
        Ok(())
    }

    /// One sub-step; returns (fuel \[g\], battery terminal energy \[J\]). With `held` = `None` the command is
    /// arbitrated afresh and the engine state it gives is stored in `held`; with `Some` the engine keeps it
    /// ([`Powertrain::evaluate_held`]).
    #[inline]
    fn substep(
        &mut self,
        speed_ref: f64,
        dt: f64,
        em_cmd: EmCommand,
        held: &mut Option<HeldEngine>,
    ) -> (f64, f64) {
        let v0 = self.state.vehicle.speed;
        let pedals = self
            .driver
            .update(&mut self.state.driver, speed_ref, v0, dt);
        let gear = self
            .pt
            .select_gear(v0, self.state.gear, self.driver.torque_demand(&pedals));
        let mut hints = self.hints;
        let op = match *held {
            None => {
                let op = self.evaluate(v0, gear, &pedals, em_cmd, dt, &mut hints);
                *held = Some(HeldEngine::of(&op));
                op
            }
            Some(engine) => self.pt.evaluate_held(
                v0,
                gear,
                self.driver.torque_demand(&pedals),
                em_cmd,
                engine,
                pedals.brake,
                self.state.soc,
                dt,
                &mut hints,
            ),
        };
        self.hints = hints;
        let pt = &self.pt;
        let load = pt.vehicle.road_load(v0);
        let m = pt
            .vehicle
            .advance(v0, op.wheel_force, op.friction_brake_force, &load, dt);
        let fuel_g = op.fuel_rate_gps * dt;
        let e_elec = op.battery_power_w * dt;
        let soc_rate = pt.battery.soc_rate(op.battery_current);
        if self.keep_ledger {
            self.add_to_ledger(&op, &load, &m, v0, gear, dt);
        }

        let s = &mut self.state;
        s.gear = gear;
        s.vehicle.speed = m.speed;
        s.vehicle.distance += m.distance;
        s.soc += soc_rate * dt;
        s.fuel_mass += fuel_g;
        (fuel_g, e_elec)
    }

    /// The exact energy of each flow over the sub-step under the held torques and powers (`m.distance` is the
    /// distance actually travelled).
    #[inline]
    fn add_to_ledger(
        &mut self,
        op: &OperatingPoint,
        load: &RoadLoad,
        m: &Motion,
        v0: f64,
        gear: u8,
        dt: f64,
    ) {
        let pt = &self.pt;
        let d = m.distance;
        let wheel_angle = d * pt.vehicle.inv_wheel_radius;
        let angle_in = wheel_angle * pt.gearbox.ratio(gear);
        let angle_em = wheel_angle * pt.em.reduction;
        let e_fuel = op.fuel_rate_gps * dt * 1e-3 * pt.params.fuel_lhv;
        let angle_eng = if op.engine_on {
            angle_in.max(pt.engine.idle_speed * dt)
        } else {
            0.0
        };
        let w_eng = op.engine_torque * angle_eng;
        let w_em = op.em_torque * angle_em;
        let e_elec = op.battery_power_w * dt;
        let i = op.battery_current;
        let l = &mut self.state.ledger;
        l.fuel += e_fuel;
        l.engine_loss += e_fuel - w_eng;
        l.clutch_slip += op.engine_torque * (angle_eng - angle_in);
        l.transmission_loss += op.engine_torque * angle_in * (1.0 - pt.gearbox.efficiency);
        l.battery_chemical += op.battery_ocv * i * dt;
        l.battery_resistive += i * i * op.battery_resistance * dt;
        l.em_loss += e_elec - w_em;
        l.em_gear_loss += if op.em_torque >= 0.0 {
            w_em * (1.0 - pt.em.mech_efficiency)
        } else {
            -w_em * pt.em.generating_gear_loss
        };
        l.aero += load.aero * d;
        l.rolling += load.rolling * d;
        l.grade += load.grade * d;
        l.friction_brake += op.friction_brake_force * d;
        l.kinetic += 0.5 * pt.vehicle.mass * (m.speed * m.speed - v0 * v0);
    }
}
