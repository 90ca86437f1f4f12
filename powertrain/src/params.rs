//! Every constant of the plant, with the values of the paper's Table 1 and our documented defaults for what the paper
//! leaves open (docs/plant.md, the parameter table). Each field is an FMU parameter of the same name.

use crate::units::GASOLINE_LHV_J_PER_KG;
use serde::{Deserialize, Serialize};
use std::fmt;

/// How the supervisor's EM torque is taken out of the driver's torque demand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SplitMode {
    /// `T_ice = T_dmd - T_em * (r_EM * eta_EM_mech) / (r_gear * r_fd * eta_trans)`: the wheel force equals the
    /// driver's demand whatever the split. `T_em` is the supervisor's torque after the EM/battery limits (so the
    /// engine fills an EM shortfall), and `eta_EM_mech` becomes `1/eta_EM_mech` when `T_em < 0` (power then flows
    /// from the wheels into the EM, so the reduction-gear loss must stay a loss).
    Wheel,
    /// Paper eq. (19) taken literally: `T_ice = T_dmd - T_em_cmd`, although the two act through different ratios.
    Paper,
}

impl SplitMode {
    pub fn parse(s: &str) -> Option<SplitMode> {
        match s {
            "wheel" => Some(SplitMode::Wheel),
            "paper" => Some(SplitMode::Paper),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            SplitMode::Wheel => "wheel",
            SplitMode::Paper => "paper",
        }
    }
}

/// What the engine does between two supervisor decisions: how the plant arbitrates torque inside a communication
/// step. In both modes the driver's demand has priority (see `powertrain`): whenever the engine (0 to full load),
/// the EM and the battery can deliver it, the wheel force equals it whatever the supervisor commands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Arbitration {
    /// The supervisor's command at the step start fixes the engine's on/off state and torque for the whole step;
    /// the EM follows the driver's changes inside the step. The engine corrects only where the EM or the battery
    /// cannot, and a stopped engine starts only where the demand cannot be met otherwise. This is how a hybrid
    /// control unit treats a supervisor that decides once per second.
    Hold,
    /// The EM command is held over the step and the engine takes whatever the driver asks on top of it, sub-step
    /// by sub-step: the paper's Simulink model (eq. 19 applied continuously).
    Follow,
}

impl Arbitration {
    pub fn parse(s: &str) -> Option<Arbitration> {
        match s {
            "hold" => Some(Arbitration::Hold),
            "follow" => Some(Arbitration::Follow),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Arbitration::Hold => "hold",
            Arbitration::Follow => "follow",
        }
    }
}

/// How the gearbox chooses its gear (`gearbox`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ShiftLogic {
    /// The speed-only schedule: upshift above `shift_up_speed`, downshift below `shift_down_speed`, whatever the
    /// driver asks.
    Speed,
    /// The speed schedule plus load-dependent lines, as an automatic's shift map has: a downshift (kick-down) when
    /// the driver asks more wheel force than the engine can give at full load in the current gear, and the
    /// schedule's upshift held back until the upper gear leaves the engine a reserve (`gearbox` has the rule).
    Kickdown,
}

impl ShiftLogic {
    pub fn parse(s: &str) -> Option<ShiftLogic> {
        match s {
            "speed" => Some(ShiftLogic::Speed),
            "kickdown" => Some(ShiftLogic::Kickdown),
            _ => None,
        }
    }
    pub const fn as_str(self) -> &'static str {
        match self {
            ShiftLogic::Speed => "speed",
            ShiftLogic::Kickdown => "kickdown",
        }
    }
}

/// Losses of the EM (and its inverter) at zero torque.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum EmNoLoadLoss {
    /// The loss map's zero-torque column: a PM machine geared permanently to the rear axle has speed-dependent
    /// iron and friction losses whenever the car moves, and its loss at small torque is continuous with them.
    Map,
    /// No loss at zero torque (paper eq. 14 read literally): the loss then falls linearly to 0 between the map's
    /// first torque nodes and 0 N.m, which rewards commanding exactly 0 N.m.
    None,
}

impl EmNoLoadLoss {
    pub fn parse(s: &str) -> Option<EmNoLoadLoss> {
        match s {
            "map" => Some(EmNoLoadLoss::Map),
            "none" => Some(EmNoLoadLoss::None),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            EmNoLoadLoss::Map => "map",
            EmNoLoadLoss::None => "none",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    // vehicle
    /// kg, curb weight (Table 1: 1636).
    pub mass: f64,
    /// Aerodynamic drag coefficient (our default 0.30).
    pub drag_coefficient: f64,
    /// m², frontal area (our default 2.2).
    pub frontal_area: f64,
    /// Rolling-resistance coefficient (our default 0.009).
    pub rolling_resistance: f64,
    /// m, wheel radius, front and rear (our default 0.31).
    pub wheel_radius: f64,
    /// kg/m³ (1.2).
    pub air_density: f64,
    /// m/s² (9.81).
    pub gravity: f64,
    /// rad, road slope beta, positive uphill (0).
    pub road_grade: f64,
    // transmission
    /// Gear ratios 1st..4th (Table 1: 2.847 / 1.552 / 1.000 / 0.700).
    pub gear_ratios: [f64; 4],
    /// Final drive (Table 1: 4.13).
    pub final_drive_ratio: f64,
    /// Gearbox + final drive efficiency (our default 0.95).
    pub transmission_efficiency: f64,
    /// rpm: upshift when the engine would exceed this in the current gear (under `ShiftLogic::Kickdown` only once
    /// the upper gear can carry the demand). Default 3000. The schedule's speed lines are a compromise: the engine's best point is about 2200 rpm
    /// and 77 N.m, and at low power the lowest speed is best, which argues for early upshifts; but the lowest
    /// upshift that cannot hunt with the 1300 rpm downshift is 1300 x 1.83 (the largest ratio step) = 2385 rpm,
    /// and an earlier upshift leaves less torque at the wheels for the driver's accelerations. After an upshift
    /// from 3000 rpm the engine lands at >= 1635 rpm, above `shift_down_speed`. `validate` checks
    /// `shift_up_speed * r_{g+1}/r_g > shift_down_speed`.
    pub shift_up_speed: f64,
    /// rpm: downshift when the engine would fall below this in the current gear. Default 1300: 500 rpm above idle,
    /// so every gear but the first keeps the engine in 800..6000 rpm; 1st gear below idle uses the slipping clutch.
    pub shift_down_speed: f64,
    /// Whether the gear also depends on the driver's demand (default `Kickdown`).
    pub shift_logic: ShiftLogic,
    // engine
    /// rpm (Table 1: 800).
    pub engine_idle_speed: f64,
    /// rpm (Table 1: 6000).
    pub engine_max_speed: f64,
    /// J/kg, fuel lower heating value (ADVISOR gasoline: 42.6e6).
    pub fuel_lhv: f64,
    // electric machine
    /// r_EM, EM shaft to rear wheel (our default 6.0: 8532 rpm at 166 km/h).
    pub em_reduction_ratio: f64,
    /// eta_EM_mech of the EM reduction gear (our default 0.97).
    pub em_mech_efficiency: f64,
    /// EM losses at zero torque (default `Map`).
    pub em_no_load_loss: EmNoLoadLoss,
    // battery
    /// Cells in series (Table 1: 250).
    pub cells_series: u32,
    /// Strings in parallel (Table 1: 1).
    pub cells_parallel: u32,
    /// Ah per cell (Table 1: 6.5).
    pub cell_capacity: f64,
    /// Factor on the cell resistance map, charge and discharge (default 1): an aged pack's internal-resistance
    /// growth (capacity fade is `cell_capacity`). Files written before it existed read as 1.
    #[serde(default = "unit_scale")]
    pub battery_resistance_scale: f64,
    /// A, pack current limit in both directions. Default 200 A (about 31 C for 6.5 Ah, a usual pulse rating of HEV
    /// power cells): about 110 kW of discharge at mid SOC, below the pack's matched-load 126 kW, so the Rint
    /// quadratic always has a solution and the terminal voltage stays above 65 % of OCV.
    pub battery_current_max: f64,
    /// No discharge below this SOC (0.3).
    pub soc_min: f64,
    /// No charge above this SOC (0.9).
    pub soc_max: f64,
    /// SOC at start (0.6).
    pub soc_init: f64,
    // driver
    /// N.m, T_ref: full accelerator pedal at the transmission input (400).
    pub torque_ref: f64,
    /// 1/(m/s), proportional gain of the driver PI on the speed error. Default 1.0 (see `driver` docs for tuning).
    pub driver_kp: f64,
    /// 1/m, integral gain. Default 0.1.
    pub driver_ki: f64,
    /// s/m, derivative gain (0 = PI).
    pub driver_kd: f64,
    // supervisory split and numerics
    /// How the supervisor's EM torque is subtracted from the driver's demand (default `Wheel`).
    pub split: SplitMode,
    /// Torque arbitration inside a communication step (default `Hold`).
    pub arbitration: Arbitration,
    /// s, fixed integration sub-step inside a communication step (0.1).
    pub substep: f64,
}

fn unit_scale() -> f64 {
    1.0
}

/// The range `battery_resistance_scale` accepts: from a pack of better cells (half the resistance) to one at ten
/// times its resistance, far past the end of life (usually taken as 1.5 to 2 times the new cell's).
pub const BATTERY_RESISTANCE_SCALE_RANGE: (f64, f64) = (0.5, 10.0);

impl Default for PlantParams {
    fn default() -> Self {
        PlantParams::DEFAULT
    }
}

impl PlantParams {
    /// The default vehicle, as a constant so that the variable tables' start values read it (one definition of
    /// every default).
    pub const DEFAULT: PlantParams = PlantParams {
        mass: 1636.0,
        drag_coefficient: 0.30,
        frontal_area: 2.2,
        rolling_resistance: 0.009,
        wheel_radius: 0.31,
        air_density: 1.2,
        gravity: 9.81,
        road_grade: 0.0,
        gear_ratios: [2.847, 1.552, 1.0, 0.7],
        final_drive_ratio: 4.13,
        transmission_efficiency: 0.95,
        shift_up_speed: 3000.0,
        shift_down_speed: 1300.0,
        shift_logic: ShiftLogic::Kickdown,
        engine_idle_speed: 800.0,
        engine_max_speed: 6000.0,
        fuel_lhv: GASOLINE_LHV_J_PER_KG,
        em_reduction_ratio: 6.0,
        em_mech_efficiency: 0.97,
        em_no_load_loss: EmNoLoadLoss::Map,
        cells_series: 250,
        cells_parallel: 1,
        cell_capacity: 6.5,
        battery_resistance_scale: 1.0,
        battery_current_max: 200.0,
        soc_min: 0.3,
        soc_max: 0.9,
        soc_init: 0.6,
        torque_ref: 400.0,
        driver_kp: 1.0,
        driver_ki: 0.1,
        driver_kd: 0.0,
        split: SplitMode::Wheel,
        arbitration: Arbitration::Hold,
        substep: 0.1,
    };
}

/// A parameter value the plant cannot run with: names the FMU parameter, its value and the rule it breaks.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    pub field: &'static str,
    pub value: String,
    pub reason: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid parameter `{}` = {}: {}",
            self.field, self.value, self.reason
        )
    }
}

impl std::error::Error for ParamError {}

fn err(field: &'static str, value: impl fmt::Display, reason: impl Into<String>) -> ParamError {
    ParamError {
        field,
        value: value.to_string(),
        reason: reason.into(),
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(err(field, v, "must be finite and > 0"))
    }
}

fn non_negative(field: &'static str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(err(field, v, "must be finite and >= 0"))
    }
}

fn efficiency(field: &'static str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(err(field, v, "an efficiency must be in (0, 1]"))
    }
}

impl PlantParams {
    /// Checks every field; the error names the first offending parameter and its value.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("mass", self.mass)?;
        non_negative("drag_coefficient", self.drag_coefficient)?;
        non_negative("frontal_area", self.frontal_area)?;
        non_negative("rolling_resistance", self.rolling_resistance)?;
        positive("wheel_radius", self.wheel_radius)?;
        non_negative("air_density", self.air_density)?;
        positive("gravity", self.gravity)?;
        if !(self.road_grade.is_finite() && self.road_grade.abs() < 0.5) {
            return Err(err(
                "road_grade",
                self.road_grade,
                "must be finite, in (-0.5, 0.5) rad",
            ));
        }
        for (i, &r) in self.gear_ratios.iter().enumerate() {
            if !(r.is_finite() && r > 0.0) {
                return Err(err(
                    "gear_ratios",
                    format!("{:?}", self.gear_ratios),
                    format!("gear {} ratio must be > 0", i + 1),
                ));
            }
            if i > 0 && r >= self.gear_ratios[i - 1] {
                return Err(err(
                    "gear_ratios",
                    format!("{:?}", self.gear_ratios),
                    "ratios must strictly decrease from 1st to 4th",
                ));
            }
        }
        positive("final_drive_ratio", self.final_drive_ratio)?;
        efficiency("transmission_efficiency", self.transmission_efficiency)?;
        positive("engine_idle_speed", self.engine_idle_speed)?;
        positive("engine_max_speed", self.engine_max_speed)?;
        if self.engine_max_speed <= self.engine_idle_speed {
            return Err(err(
                "engine_max_speed",
                self.engine_max_speed,
                format!("must exceed engine_idle_speed = {}", self.engine_idle_speed),
            ));
        }
        positive("shift_down_speed", self.shift_down_speed)?;
        positive("shift_up_speed", self.shift_up_speed)?;
        if self.shift_down_speed < self.engine_idle_speed {
            return Err(err(
                "shift_down_speed",
                self.shift_down_speed,
                format!("must be >= engine_idle_speed = {}", self.engine_idle_speed),
            ));
        }
        if self.shift_up_speed > self.engine_max_speed {
            return Err(err(
                "shift_up_speed",
                self.shift_up_speed,
                format!("must be <= engine_max_speed = {}", self.engine_max_speed),
            ));
        }
        for g in 0..3 {
            let after = self.shift_up_speed * self.gear_ratios[g + 1] / self.gear_ratios[g];
            if after <= self.shift_down_speed {
                return Err(err(
                    "shift_up_speed",
                    self.shift_up_speed,
                    format!(
                        "after the upshift {}->{} the engine would run at {:.0} rpm <= shift_down_speed = {} (the schedule would hunt)",
                        g + 1,
                        g + 2,
                        after,
                        self.shift_down_speed
                    ),
                ));
            }
        }
        positive("fuel_lhv", self.fuel_lhv)?;
        positive("em_reduction_ratio", self.em_reduction_ratio)?;
        efficiency("em_mech_efficiency", self.em_mech_efficiency)?;
        let (lo, hi) = BATTERY_RESISTANCE_SCALE_RANGE;
        if !(self.battery_resistance_scale >= lo && self.battery_resistance_scale <= hi) {
            return Err(err(
                "battery_resistance_scale",
                self.battery_resistance_scale,
                format!("must be in [{lo}, {hi}]"),
            ));
        }
        if self.cells_series == 0 {
            return Err(err("cells_series", self.cells_series, "must be >= 1"));
        }
        if self.cells_parallel == 0 {
            return Err(err("cells_parallel", self.cells_parallel, "must be >= 1"));
        }
        positive("cell_capacity", self.cell_capacity)?;
        positive("battery_current_max", self.battery_current_max)?;
        if !(self.soc_min.is_finite() && (0.0..1.0).contains(&self.soc_min)) {
            return Err(err("soc_min", self.soc_min, "must be in [0, 1)"));
        }
        if !(self.soc_max.is_finite() && self.soc_max > 0.0 && self.soc_max <= 1.0) {
            return Err(err("soc_max", self.soc_max, "must be in (0, 1]"));
        }
        if !(self.soc_init.is_finite()
            && self.soc_min < self.soc_init
            && self.soc_init < self.soc_max)
        {
            return Err(err(
                "soc_init",
                self.soc_init,
                format!(
                    "must satisfy soc_min = {} < soc_init < soc_max = {}",
                    self.soc_min, self.soc_max
                ),
            ));
        }
        positive("torque_ref", self.torque_ref)?;
        non_negative("driver_kp", self.driver_kp)?;
        non_negative("driver_ki", self.driver_ki)?;
        non_negative("driver_kd", self.driver_kd)?;
        if !(self.substep.is_finite() && self.substep > 0.0 && self.substep <= 10.0) {
            return Err(err("substep", self.substep, "must be in (0, 10] s"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        PlantParams::default().validate().unwrap();
    }

    #[test]
    fn errors_name_field_and_value() {
        type Case = (fn(&mut PlantParams), &'static str);
        let cases: Vec<Case> = vec![
            (|p| p.mass = -1.0, "`mass` = -1"),
            (
                |p| p.transmission_efficiency = 1.2,
                "`transmission_efficiency` = 1.2",
            ),
            (|p| p.em_mech_efficiency = 0.0, "`em_mech_efficiency` = 0"),
            (|p| p.soc_init = 0.95, "`soc_init` = 0.95"),
            (|p| p.soc_init = 0.3, "`soc_init` = 0.3"),
            (|p| p.substep = 0.0, "`substep` = 0"),
            (|p| p.substep = f64::NAN, "`substep` = NaN"),
            (|p| p.shift_up_speed = 2000.0, "`shift_up_speed` = 2000"),
            (|p| p.cells_series = 0, "`cells_series` = 0"),
            (|p| p.gear_ratios[2] = 2.0, "`gear_ratios`"),
            (|p| p.driver_kp = -0.1, "`driver_kp` = -0.1"),
            (
                |p| p.battery_resistance_scale = -1.0,
                "`battery_resistance_scale` = -1",
            ),
            (
                |p| p.battery_resistance_scale = f64::NAN,
                "`battery_resistance_scale` = NaN",
            ),
        ];
        for (mutate, expect) in cases {
            let mut p = PlantParams::default();
            mutate(&mut p);
            let e = p.validate().expect_err(expect).to_string();
            assert!(e.contains(expect), "{e:?} should contain {expect:?}");
        }
    }

    #[test]
    fn split_mode_names_round_trip() {
        for m in [SplitMode::Wheel, SplitMode::Paper] {
            assert_eq!(SplitMode::parse(m.as_str()), Some(m));
        }
        assert_eq!(SplitMode::parse("both"), None);
        for a in [Arbitration::Hold, Arbitration::Follow] {
            assert_eq!(Arbitration::parse(a.as_str()), Some(a));
        }
        assert_eq!(Arbitration::parse("Hold"), None);
        for m in [EmNoLoadLoss::Map, EmNoLoadLoss::None] {
            assert_eq!(EmNoLoadLoss::parse(m.as_str()), Some(m));
        }
        assert_eq!(EmNoLoadLoss::parse("zero"), None);
        for l in [ShiftLogic::Speed, ShiftLogic::Kickdown] {
            assert_eq!(ShiftLogic::parse(l.as_str()), Some(l));
        }
        assert_eq!(ShiftLogic::parse("Kickdown"), None);
    }
}
