//! The quasi-static powertrain: from (vehicle speed, gear, driver demand, supervisor EM command, SOC) to the
//! operating point of every component. Pure (no state, no allocation), so the plant, ECMS and a DP baseline model
//! the vehicle identically.
//!
//! Order of evaluation (SPEC §1):
//! 1. the supervisor's EM command is limited by the peak-torque curve and the battery's power window
//!    (current limit, SOC window);
//! 2. braking (eqs 20-21): `T_brake = theta_brake * T_EM,min` (T_EM,min = -400 N.m, the rated torque, so full brake
//!    asks 8.0 kN at the wheels, 0.50 g for 1636 kg) is added to the limited supervisor torque and the sum is
//!    limited again; friction brakes supply the part of that request the EM or battery cannot (and all of it at
//!    standstill: the EM's share fades out below [`REGEN_FADE_SPEED`]);
//! 3. the engine takes the rest of the driver's demand (split `Wheel` or `Paper`), clamped to [0, T_max(w)]; it is
//!    off when its demand is not positive.

use crate::battery::{Battery, BatteryAtSoc};
use crate::em::{ElectricMachine, EmAtSpeed, EmCommand};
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
    /// Supervisor's EM torque after the EM and battery limits (what the split subtracts in `Wheel` mode).
    pub em_torque_supervisor: f64,
    /// Total EM torque after limits (supervisor + braking).
    pub em_torque: f64,
    /// Peak torque at this speed (the envelope is `[-em_torque_peak, em_torque_peak]`).
    pub em_torque_peak: f64,
    /// The supervisor's command was reduced by a limit.
    pub em_limited: bool,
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
    engine: [usize; 2],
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

    /// Gear for `speed_mps` given the current 1-based gear (shift schedule with hysteresis).
    #[inline(always)]
    pub fn select_gear(&self, speed_mps: f64, current_gear: u8) -> u8 {
        self.gearbox.select_gear(speed_mps, current_gear)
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
        let em_cmd = cmd.torque;
        let maps = &*self.maps;
        let v = float::max(speed_mps, 0.0);
        let gear = gear.clamp(1, 4);
        let w_in = self.gearbox.input_speed(v, gear);
        let bat: BatteryAtSoc = self.battery.at_soc_from(maps, soc, dt, &mut hints.soc);
        let ems: EmAtSpeed = self
            .em
            .at_speed_from(maps, self.em.speed(v), &mut hints.em_speed);

        // 1. Supervisor's torque within the EM and battery limits.
        let sup = self.em.limit_command(maps, &ems, cmd, bat.p_min, bat.p_max);
        // 2. Braking on top of it; friction brakes cover what the EM cannot take.
        let (em, friction) = if brake > 0.0 {
            let request = sup.torque + brake * self.em.torque_min_rated;
            let regen = sup.torque
                + float::min(v / REGEN_FADE_SPEED, 1.0) * brake * self.em.torque_min_rated;
            let regen = EmCommand::new_from(maps, regen, &mut hints.em_braking);
            let op = self
                .em
                .limit_command(maps, &ems, regen, bat.p_min, bat.p_max);
            (
                op,
                self.em.wheel_force(op.torque) - self.em.wheel_force(request),
            )
        } else {
            (sup, 0.0)
        };
        // 3. Engine takes the rest of the driver's demand.
        let t_ice_dmd = match self.params.split {
            SplitMode::Wheel => torque_demand - self.input_torque_for_em_torque(gear, sup.torque),
            SplitMode::Paper => torque_demand - em_cmd,
        };
        let eng = self
            .engine
            .operate_from(maps, w_in, t_ice_dmd, &mut hints.engine);
        let (i, r) = self.battery.current(&bat, em.power);
        let wheel_force =
            self.gearbox.wheel_force(eng.torque, gear) + self.em.wheel_force(em.torque);
        let brake_request = if brake > 0.0 {
            self.em.wheel_force(brake * self.em.torque_min_rated)
        } else {
            0.0
        };
        let tol = 1e-9 * (1.0 + t_ice_dmd.abs());
        OperatingPoint {
            gear,
            transmission_input_speed: w_in,
            engine_on: eng.on,
            clutch_slip: eng.clutch_slip,
            engine_speed: eng.speed,
            engine_torque_demand: t_ice_dmd,
            engine_torque: eng.torque,
            engine_torque_max: eng.torque_max,
            fuel_rate_gps: eng.fuel_rate,
            em_speed: ems.speed,
            em_torque_supervisor: sup.torque,
            em_torque: em.torque,
            em_torque_peak: ems.peak_torque,
            em_limited: sup.limited,
            battery_power_w: em.power,
            battery_current: i,
            battery_ocv: bat.ocv,
            battery_resistance: r,
            wheel_force,
            wheel_force_demand: self.gearbox.wheel_force(torque_demand, gear) + brake_request,
            friction_brake_force: float::max(friction, 0.0),
            demand_met: t_ice_dmd >= -tol && t_ice_dmd <= eng.torque_max + tol,
        }
    }
}
