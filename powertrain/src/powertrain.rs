//! The quasi-static powertrain: from (vehicle speed, gear, driver demand, supervisor EM command, SOC) to the
//! operating point of every component. Pure (no state, no allocation), so the plant, ECMS and a DP baseline model
//! the vehicle identically.
//!
//! Order of evaluation, as a hybrid control unit arbitrates torque:
//! 1. the supervisor's EM command is limited by the peak-torque curve and the battery's power window
//!    (current limit, SOC window);
//! 2. the driver's demand has priority: if the limited command would leave the engine less than 0 (the EM
//!    overshoots the demand) the EM gives exactly the demand, engine off; if it would leave the engine more than
//!    its full load, the EM gives the rest, or the most assist the EM and battery allow. Whenever the engine
//!    (0 to full load), the EM and the battery can deliver the demand, the wheel force equals it;
//! 3. braking (eqs 20-21): `T_brake = theta_brake * T_EM,min` (T_EM,min = -400 N.m, the rated torque, so full brake
//!    asks 8.0 kN at the wheels, 0.50 g for 1636 kg) is added to the traction torque and the sum is
//!    limited again; friction brakes supply the part of that request the EM or battery cannot (and all of it at
//!    standstill: the EM's share fades out below [`REGEN_FADE_SPEED`]);
//! 4. the engine takes the rest of the driver's demand (split `Wheel` or `Paper`), clamped to [0, T_max(w)]; it is
//!    off when its demand is not positive.
//!
//! Inside a communication step the plant either repeats this at every sub-step (`Arbitration::Follow`) or holds
//! the engine the first sub-step gave ([`Powertrain::evaluate_held`], `Arbitration::Hold`).

use crate::battery::{Battery, BatteryAtSoc};
use crate::em::{ElectricMachine, EmAtSpeed, EmCommand, EmOp};
use crate::engine::Engine;
use crate::float;
use crate::gearbox::Gearbox;
use crate::maps::Maps;
use crate::params::{ParamError, PlantParams, SplitMode};
use crate::vehicle::Vehicle;
use std::sync::Arc;

/// m/s: below this the EM's share of the braking request fades out linearly and friction brakes take over
/// (at standstill the EM would only draw stall current; the shipped map recovers energy above about 0.3 m/s).
pub const REGEN_FADE_SPEED: f64 = 1.0;

/// Everything about the powertrain at one instant. Speeds in rad/s, torques in N.m, forces in N, powers in W.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OperatingPoint {
    /// 1-based gear used.
    pub gear: u8,
    /// Transmission-input speed imposed by the wheels.
    pub transmission_input_speed: f64,
    pub engine_on: bool,
    /// The clutch slips (vehicle below the speed at which the input reaches idle) and the engine runs at idle.
    pub clutch_slip: bool,
    /// 0 when the engine is off.
    pub engine_speed: f64,
    /// Torque the split asked of the engine (before the [0, T_max] clamp).
    pub engine_torque_demand: f64,
    pub engine_torque: f64,
    pub engine_torque_max: f64,
    pub fuel_rate_gps: f64,
    pub em_speed: f64,
    /// EM traction torque after the EM and battery limits and the demand's priority (what the split subtracts in
    /// `Wheel` mode), before braking is added.
    pub em_torque_supervisor: f64,
    /// Total EM torque after limits (supervisor + braking).
    pub em_torque: f64,
    /// Peak torque at this speed (the envelope is `[-em_torque_peak, em_torque_peak]`).
    pub em_torque_peak: f64,
    /// The supervisor's command was reduced by an EM or battery limit.
    pub em_limited: bool,
    /// The demand's priority changed the (limited) supervisor torque: it overshot the demand, or left the engine
    /// more than its full load.
    pub em_overridden: bool,
    /// Battery terminal power = EM electrical power, positive = discharge.
    pub battery_power_w: f64,
    /// A, positive = discharge.
    pub battery_current: f64,
    /// V, pack open-circuit voltage.
    pub battery_ocv: f64,
    /// Ω, pack resistance used for this current's direction.
    pub battery_resistance: f64,
    /// Powertrain force at the wheels (engine + EM), excluding friction brakes.
    pub wheel_force: f64,
    /// Force the driver asked for: accelerator demand through the gearbox plus the braking request.
    pub wheel_force_demand: f64,
    /// Magnitude of the friction-brake force (>= 0).
    pub friction_brake_force: f64,
    /// The engine could deliver what the split asked of it (0 <= demand <= T_max): with `Wheel` the wheel force then
    /// equals the driver's demand.
    pub demand_met: bool,
}

/// Cells the last evaluation found on the battery's SOC axis and on both axes of the EM loss map and of the engine
/// fuel map.
/// The plant keeps them from one sub-step to the next, where most lookups then take two comparisons
/// ([`crate::maps::Axis::locate_from`]); results are the same with any hints.
#[derive(Clone, Copy, Debug, Default)]
pub struct CellHints {
    /// Of the supervisor's command, located once per communication step.
    pub(crate) em_command: usize,
    soc: usize,
    em_speed: usize,
    /// Of the regenerative-braking torque (the supervisor's command is located once per step, [`EmCommand`]).
    em_braking: usize,
    /// Of the EM torque the arbitration asks for (demand priority, or the rest of the demand beside a held engine).
    em_arbitrated: usize,
    engine: [usize; 2],
}

/// Relative tolerance within which the engine's remaining demand counts as met (and a demand of that size as none).
const DEMAND_TOLERANCE: f64 = 1e-9;

/// The engine state a communication step's first sub-step fixes under [`Arbitration::Hold`](crate::params::Arbitration).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HeldEngine {
    pub on: bool,
    /// N.m at the engine shaft (0 when off).
    pub torque: f64,
}

impl HeldEngine {
    pub fn of(op: &OperatingPoint) -> HeldEngine {
        HeldEngine {
            on: op.engine_on,
            torque: op.engine_torque,
        }
    }
}

/// The lookups of one evaluation that do not depend on the torques.
struct At {
    v: f64,
    gear: u8,
    w_in: f64,
    bat: BatteryAtSoc,
    ems: EmAtSpeed,
}

/// Component models composed; cheap to clone (the maps are shared).
#[derive(Clone, Debug)]
pub struct Powertrain {
    pub params: PlantParams,
    pub maps: Arc<Maps>,
    pub vehicle: Vehicle,
    pub gearbox: Gearbox,
    pub engine: Engine,
    pub em: ElectricMachine,
    pub battery: Battery,
}

impl Powertrain {
    /// Builds the components. Does not validate: call [`PlantParams::validate`] (or use [`Powertrain::try_new`]);
    /// invalid parameters give meaningless numbers but never a panic.
    pub fn new(params: PlantParams, maps: Arc<Maps>) -> Powertrain {
        let maps = Maps::arc_with_em_no_load_loss(&maps, params.em_no_load_loss);
        Powertrain {
            vehicle: Vehicle::new(&params),
            gearbox: Gearbox::new(&params),
            engine: Engine::new(&params),
            em: ElectricMachine::new(&params, &maps),
            battery: Battery::new(&params),
            params,
            maps,
        }
    }

    pub fn try_new(params: PlantParams, maps: Arc<Maps>) -> Result<Powertrain, ParamError> {
        params.validate()?;
        Ok(Powertrain::new(params, maps))
    }

    /// Gear for `speed_mps` given the current 1-based gear when the driver asks `torque_demand_nm` at the
    /// transmission input ([`Gearbox::select_gear`] with this engine's full-load curve): the one shift rule of the
    /// plant, ECMS's model and the DP.
    #[inline(always)]
    pub fn select_gear(&self, speed_mps: f64, current_gear: u8, torque_demand_nm: f64) -> u8 {
        self.gearbox
            .select_gear(speed_mps, current_gear, torque_demand_nm, |w| {
                self.engine.max_torque(&self.maps, w)
            })
    }

    /// Transmission-input speed [rad/s].
    pub fn transmission_input_speed(&self, speed_mps: f64, gear: u8) -> f64 {
        self.gearbox.input_speed(speed_mps.max(0.0), gear)
    }

    /// Engine full-load torque [N.m] at a transmission-input speed [rad/s] (idle speed below idle).
    pub fn engine_max_torque(&self, input_speed: f64) -> f64 {
        self.engine.max_torque(&self.maps, input_speed)
    }

    /// EM torque whose wheel force equals that of `input_torque` at the transmission input in `gear`: the EM
    /// command that takes over a share of the demand under the `Wheel` split (negative torques charge).
    pub fn em_torque_for_input_torque(&self, gear: u8, input_torque: f64) -> f64 {
        self.em
            .torque_for_wheel_force(self.gearbox.wheel_force(input_torque, gear))
    }

    /// Engine-shaft equivalent of an EM torque in `gear` (inverse of [`Self::em_torque_for_input_torque`]).
    pub fn input_torque_for_em_torque(&self, gear: u8, em_torque: f64) -> f64 {
        self.gearbox
            .torque_for_wheel_force(self.em.wheel_force(em_torque), gear)
    }

    /// Operating point without braking. `torque_demand_nm` is the driver's demand at the transmission input,
    /// `em_torque_cmd_nm` the supervisor's command at the EM shaft; the battery window is that of one `substep`.
    #[inline(always)]
    pub fn operating_point(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_cmd_nm: f64,
        soc: f64,
    ) -> OperatingPoint {
        self.evaluate(
            speed_mps,
            gear,
            torque_demand_nm,
            em_torque_cmd_nm,
            0.0,
            soc,
            self.params.substep,
        )
    }

    /// Operating point with the brake pedal `brake` in [0, 1] (the accelerator demand is then normally 0).
    pub fn operating_point_braking(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand_nm: f64,
        em_torque_cmd_nm: f64,
        brake: f64,
        soc: f64,
    ) -> OperatingPoint {
        self.evaluate(
            speed_mps,
            gear,
            torque_demand_nm,
            em_torque_cmd_nm,
            brake.clamp(0.0, 1.0),
            soc,
            self.params.substep,
        )
    }

    /// The full evaluation; `dt` sets the SOC-window current bound (the plant passes its sub-step).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn evaluate(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand: f64,
        em_cmd: f64,
        brake: f64,
        soc: f64,
        dt: f64,
    ) -> OperatingPoint {
        let cmd = EmCommand::new(&self.maps, em_cmd);
        let hints = &mut CellHints::default();
        self.evaluate_command(speed_mps, gear, torque_demand, cmd, brake, soc, dt, hints)
    }

    /// [`Self::evaluate`] with the EM command located once ([`EmCommand`]) and the lookups started from `hints`, for
    /// callers that hold them (the plant, over the sub-steps of a communication step).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn evaluate_command(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand: f64,
        cmd: EmCommand,
        brake: f64,
        soc: f64,
        dt: f64,
        hints: &mut CellHints,
    ) -> OperatingPoint {
        let at = self.at(speed_mps, gear, soc, dt, hints);
        let maps = &*self.maps;
        // 1. Supervisor's torque within the EM and battery limits; 2. the driver's demand has priority.
        let sup = self
            .em
            .limit_command(maps, &at.ems, cmd, at.bat.p_min, at.bat.p_max);
        let (em, overridden) = self.arbitrate(&at, torque_demand, sup, hints);
        let t_ice_dmd = self.engine_need(at.gear, torque_demand, em.torque);
        self.assemble(
            &at,
            torque_demand,
            em,
            sup.limited,
            overridden,
            t_ice_dmd,
            brake,
            hints,
        )
    }

    /// The operating point inside a communication step under [`Arbitration::Hold`](crate::params::Arbitration):
    /// the engine keeps the on/off state and torque `held` that the step's first sub-step gave it (clamped to its
    /// full load at the current speed) and the EM covers the rest of the driver's demand. Where the EM or the
    /// battery cannot, the engine corrects, and a stopped engine starts only then. While the driver brakes, the
    /// supervisor's command `cmd` is arbitrated as at the step start (a hybrid control unit cuts the engine's
    /// traction torque on the brake pedal).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn evaluate_held(
        &self,
        speed_mps: f64,
        gear: u8,
        torque_demand: f64,
        cmd: EmCommand,
        held: HeldEngine,
        brake: f64,
        soc: f64,
        dt: f64,
        hints: &mut CellHints,
    ) -> OperatingPoint {
        if brake > 0.0 {
            return self.evaluate_command(
                speed_mps,
                gear,
                torque_demand,
                cmd,
                brake,
                soc,
                dt,
                hints,
            );
        }
        let at = self.at(speed_mps, gear, soc, dt, hints);
        let maps = &*self.maps;
        let t_engine = if held.on {
            float::min(
                held.torque,
                self.engine
                    .max_torque_from(maps, at.w_in, &mut hints.engine[0]),
            )
        } else {
            0.0
        };
        let target = self.em_for_engine_torque(at.gear, torque_demand, t_engine);
        let em = self.limit_arbitrated(&at, target, hints);
        let t_ice_dmd = if em.torque == target {
            t_engine
        } else {
            self.engine_need(at.gear, torque_demand, em.torque)
        };
        self.assemble(
            &at,
            torque_demand,
            em,
            em.limited,
            em.torque != cmd.torque,
            t_ice_dmd,
            0.0,
            hints,
        )
    }

    /// Engine torque [N.m] the split leaves for the engine when the EM gives `em_torque` (its shaft): `Wheel`
    /// counts the EM at its engine-shaft equivalent, `Paper` subtracts the two torques (eq. 19).
    #[inline(always)]
    pub fn engine_need(&self, gear: u8, torque_demand: f64, em_torque: f64) -> f64 {
        match self.params.split {
            SplitMode::Wheel => torque_demand - self.input_torque_for_em_torque(gear, em_torque),
            SplitMode::Paper => torque_demand - em_torque,
        }
    }

    /// The EM torque that leaves exactly `engine_torque` to the engine (inverse of [`Self::engine_need`]).
    #[inline(always)]
    pub fn em_for_engine_torque(&self, gear: u8, torque_demand: f64, engine_torque: f64) -> f64 {
        match self.params.split {
            SplitMode::Wheel => {
                self.em_torque_for_input_torque(gear, torque_demand - engine_torque)
            }
            SplitMode::Paper => torque_demand - engine_torque,
        }
    }

    /// The driver's demand has priority over the supervisor's (limited) torque `sup`: when the engine would have
    /// to give less than 0 (the EM overshoots the demand) the EM gives exactly the demand with the engine off;
    /// when it would have to give more than its full load, the EM gives the rest, or the most assist the EM and
    /// battery allow. Returns the EM's operating point and whether the arbitration changed `sup`.
    #[inline(always)]
    fn arbitrate(
        &self,
        at: &At,
        torque_demand: f64,
        sup: EmOp,
        hints: &mut CellHints,
    ) -> (EmOp, bool) {
        let maps = &*self.maps;
        let need = self.engine_need(at.gear, torque_demand, sup.torque);
        let tol = DEMAND_TOLERANCE * (1.0 + need.abs());
        let engine_torque = if need < -tol {
            0.0
        } else if need > tol {
            let t_max = self
                .engine
                .max_torque_from(maps, at.w_in, &mut hints.engine[0]);
            if need <= t_max + tol {
                return (sup, false);
            }
            t_max
        } else {
            return (sup, false);
        };
        let target = self.em_for_engine_torque(at.gear, torque_demand, engine_torque);
        let em = self.limit_arbitrated(at, target, hints);
        (em, em.torque != sup.torque)
    }

    /// The EM torque the arbitration asks for, within the EM and battery limits.
    #[inline(always)]
    fn limit_arbitrated(&self, at: &At, target: f64, hints: &mut CellHints) -> EmOp {
        let maps = &*self.maps;
        self.em.limit_command(
            maps,
            &at.ems,
            EmCommand::new_from(maps, target, &mut hints.em_arbitrated),
            at.bat.p_min,
            at.bat.p_max,
        )
    }

    /// The state-dependent lookups every evaluation needs.
    #[inline(always)]
    fn at(&self, speed_mps: f64, gear: u8, soc: f64, dt: f64, hints: &mut CellHints) -> At {
        let maps = &*self.maps;
        let v = float::max(speed_mps, 0.0);
        let gear = gear.clamp(1, 4);
        At {
            v,
            gear,
            w_in: self.gearbox.input_speed(v, gear),
            bat: self.battery.at_soc_from(maps, soc, dt, &mut hints.soc),
            ems: self
                .em
                .at_speed_from(maps, self.em.speed(v), &mut hints.em_speed),
        }
    }

    /// Braking on top of the arbitrated EM torque `em`, the engine at `t_ice_dmd`, the battery, the forces.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn assemble(
        &self,
        at: &At,
        torque_demand: f64,
        em_traction: EmOp,
        limited: bool,
        overridden: bool,
        t_ice_dmd: f64,
        brake: f64,
        hints: &mut CellHints,
    ) -> OperatingPoint {
        let maps = &*self.maps;
        let (v, gear) = (at.v, at.gear);
        // Braking on top of the traction torque; friction brakes cover what the EM cannot take.
        let (em, friction) = if brake > 0.0 {
            let request = em_traction.torque + brake * self.em.torque_min_rated;
            let regen = em_traction.torque
                + float::min(v / REGEN_FADE_SPEED, 1.0) * brake * self.em.torque_min_rated;
            let regen = EmCommand::new_from(maps, regen, &mut hints.em_braking);
            let op = self
                .em
                .limit_command(maps, &at.ems, regen, at.bat.p_min, at.bat.p_max);
            (
                op,
                self.em.wheel_force(op.torque) - self.em.wheel_force(request),
            )
        } else {
            (em_traction, 0.0)
        };
        // The engine takes the rest of the driver's demand; a demand within rounding of zero leaves it off.
        let tol = DEMAND_TOLERANCE * (1.0 + t_ice_dmd.abs());
        let engine_demand = if t_ice_dmd > tol { t_ice_dmd } else { 0.0 };
        let eng = self
            .engine
            .operate_from(maps, at.w_in, engine_demand, &mut hints.engine);
        let (i, r) = self.battery.current(&at.bat, em.power);
        let wheel_force =
            self.gearbox.wheel_force(eng.torque, gear) + self.em.wheel_force(em.torque);
        let brake_request = if brake > 0.0 {
            self.em.wheel_force(brake * self.em.torque_min_rated)
        } else {
            0.0
        };
        OperatingPoint {
            gear,
            transmission_input_speed: at.w_in,
            engine_on: eng.on,
            clutch_slip: eng.clutch_slip,
            engine_speed: eng.speed,
            engine_torque_demand: t_ice_dmd,
            engine_torque: eng.torque,
            engine_torque_max: eng.torque_max,
            fuel_rate_gps: eng.fuel_rate,
            em_speed: at.ems.speed,
            em_torque_supervisor: em_traction.torque,
            em_torque: em.torque,
            em_torque_peak: at.ems.peak_torque,
            em_limited: limited,
            em_overridden: overridden,
            battery_power_w: em.power,
            battery_current: i,
            battery_ocv: at.bat.ocv,
            battery_resistance: r,
            wheel_force,
            wheel_force_demand: self.gearbox.wheel_force(torque_demand, gear) + brake_request,
            friction_brake_force: float::max(friction, 0.0),
            demand_met: t_ice_dmd >= -tol && t_ice_dmd <= eng.torque_max + tol,
        }
    }
}
