//! Powertrain constants: parameters of the plant and, with the same names and value references, of the controller
//! (whose ECMS needs a model of the same powertrain). The binding to [`PlantParams`] fields is here too, once.

use hevsim_fmi2::{variables, Var};
use hevsim_powertrain::params::{Arbitration, EmNoLoadLoss, PlantParams, ShiftLogic, SplitMode};

/// The start values of the parameters: the default vehicle's, read from its one definition.
const DEFAULT: PlantParams = PlantParams::DEFAULT;

variables! {
    pub mod vr;
    pub static POWERTRAIN_PARAMETERS = {
        WHEEL_RADIUS = 100 => Var::real("wheel_radius").parameter().unit("m").start_real(DEFAULT.wheel_radius).range(0.05, 2.0)
            .desc("Wheel radius r_whl (ours; not in the paper)"),
        GEAR_RATIO_1 = 101 => Var::real("gear_ratio_1").parameter().start_real(DEFAULT.gear_ratios[0]).range(0.1, 20.0).desc("1st gear ratio (paper Table 1)"),
        GEAR_RATIO_2 = 102 => Var::real("gear_ratio_2").parameter().start_real(DEFAULT.gear_ratios[1]).range(0.1, 20.0).desc("2nd gear ratio (paper Table 1)"),
        GEAR_RATIO_3 = 103 => Var::real("gear_ratio_3").parameter().start_real(DEFAULT.gear_ratios[2]).range(0.1, 20.0).desc("3rd gear ratio (paper Table 1)"),
        GEAR_RATIO_4 = 104 => Var::real("gear_ratio_4").parameter().start_real(DEFAULT.gear_ratios[3]).range(0.1, 20.0).desc("4th gear ratio (paper Table 1)"),
        FINAL_DRIVE_RATIO = 105 => Var::real("final_drive_ratio").parameter().start_real(DEFAULT.final_drive_ratio).range(0.1, 20.0)
            .desc("Final drive ratio r_fd (paper Table 1)"),
        TRANSMISSION_EFFICIENCY = 106 => Var::real("transmission_efficiency").parameter().start_real(DEFAULT.transmission_efficiency).range(0.01, 1.0)
            .desc("Gearbox and final drive efficiency eta_trans (ours)"),
        SHIFT_UP_SPEED = 107 => Var::real("shift_up_speed").parameter().unit("rpm").start_real(DEFAULT.shift_up_speed).range(800.0, 6000.0)
            .desc("Upshift when the engine would run faster than this"),
        SHIFT_DOWN_SPEED = 108 => Var::real("shift_down_speed").parameter().unit("rpm").start_real(DEFAULT.shift_down_speed).range(800.0, 6000.0)
            .desc("Downshift when the engine would run slower than this"),
        ENGINE_IDLE_SPEED = 109 => Var::real("engine_idle_speed").parameter().unit("rpm").start_real(DEFAULT.engine_idle_speed).range(100.0, 3000.0)
            .desc("Engine idle speed (paper Table 1)"),
        ENGINE_MAX_SPEED = 110 => Var::real("engine_max_speed").parameter().unit("rpm").start_real(DEFAULT.engine_max_speed).range(1000.0, 20000.0)
            .desc("Engine maximum speed (paper Table 1)"),
        FUEL_LHV = 111 => Var::real("fuel_lhv").parameter().unit("J/kg").start_real(DEFAULT.fuel_lhv).range(1e6, 1e9)
            .desc("Fuel lower heating value (ADVISOR gasoline)"),
        EM_REDUCTION_RATIO = 112 => Var::real("em_reduction_ratio").parameter().start_real(DEFAULT.em_reduction_ratio).range(0.1, 50.0)
            .desc("EM to rear-wheel reduction r_EM (ours)"),
        EM_MECH_EFFICIENCY = 113 => Var::real("em_mech_efficiency").parameter().start_real(DEFAULT.em_mech_efficiency).range(0.01, 1.0)
            .desc("EM reduction efficiency eta_EM_mech (ours)"),
        CELLS_SERIES = 114 => Var::integer("cells_series").parameter().start_integer(DEFAULT.cells_series as i32).range(1.0, 10000.0)
            .desc("Battery cells in series (paper Table 1)"),
        CELLS_PARALLEL = 115 => Var::integer("cells_parallel").parameter().start_integer(DEFAULT.cells_parallel as i32).range(1.0, 1000.0)
            .desc("Battery strings in parallel (paper Table 1)"),
        CELL_CAPACITY = 116 => Var::real("cell_capacity").parameter().unit("A.h").start_real(DEFAULT.cell_capacity).range(0.01, 1000.0)
            .desc("Cell capacity (paper Table 1)"),
        BATTERY_RESISTANCE_SCALE = 130 => Var::real("battery_resistance_scale").parameter().start_real(DEFAULT.battery_resistance_scale)
            .range(hevsim_powertrain::params::BATTERY_RESISTANCE_SCALE_RANGE.0, hevsim_powertrain::params::BATTERY_RESISTANCE_SCALE_RANGE.1)
            .desc("Factor on the cell resistance map, charge and discharge: internal-resistance growth of an aged pack (ours; 1 = the map)"),
        BATTERY_CURRENT_MAX = 117 => Var::real("battery_current_max").parameter().unit("A").start_real(DEFAULT.battery_current_max).range(0.0, 1e5)
            .desc("Battery current limit, charge and discharge"),
        SOC_MIN = 118 => Var::real("soc_min").parameter().start_real(DEFAULT.soc_min).range(0.0, 1.0).desc("Lower end of the SOC window"),
        SOC_MAX = 119 => Var::real("soc_max").parameter().start_real(DEFAULT.soc_max).range(0.0, 1.0).desc("Upper end of the SOC window"),
        SPLIT = 120 => Var::string("split").parameter().start_string("wheel")
            .desc("Torque split: wheel (EM share counted at its engine-shaft equivalent) or paper (eq. 19 literally)"),
        ARBITRATION = 121 => Var::string("arbitration").parameter().start_string("hold")
            .desc("Inside a communication step: hold (the command at the step start fixes the engine, the EM follows the driver) or follow (the engine follows the driver, the EM command is held)"),
        EM_NO_LOAD_LOSS = 122 => Var::string("em_no_load_loss").parameter().start_string("map")
            .desc("EM losses at zero torque: map (the loss map's speed-dependent no-load loss) or none (zero, eq. 14 literally)"),
        SHIFT_LOGIC = 123 => Var::string("shift_logic").parameter().start_string(DEFAULT.shift_logic.as_str())
            .desc("Shift logic: kickdown (the speed schedule plus a downshift when the driver asks more than the engine's full load in the gear) or speed (the speed schedule only)"),
    }
}

/// The [`PlantParams`] field behind a Real powertrain constant: the one binding used to both set and get.
fn field_mut(p: &mut PlantParams, r: u32) -> Option<&mut f64> {
    Some(match r {
        vr::WHEEL_RADIUS => &mut p.wheel_radius,
        vr::GEAR_RATIO_1 => &mut p.gear_ratios[0],
        vr::GEAR_RATIO_2 => &mut p.gear_ratios[1],
        vr::GEAR_RATIO_3 => &mut p.gear_ratios[2],
        vr::GEAR_RATIO_4 => &mut p.gear_ratios[3],
        vr::FINAL_DRIVE_RATIO => &mut p.final_drive_ratio,
        vr::TRANSMISSION_EFFICIENCY => &mut p.transmission_efficiency,
        vr::SHIFT_UP_SPEED => &mut p.shift_up_speed,
        vr::SHIFT_DOWN_SPEED => &mut p.shift_down_speed,
        vr::ENGINE_IDLE_SPEED => &mut p.engine_idle_speed,
        vr::ENGINE_MAX_SPEED => &mut p.engine_max_speed,
        vr::FUEL_LHV => &mut p.fuel_lhv,
        vr::EM_REDUCTION_RATIO => &mut p.em_reduction_ratio,
        vr::EM_MECH_EFFICIENCY => &mut p.em_mech_efficiency,
        vr::CELL_CAPACITY => &mut p.cell_capacity,
        vr::BATTERY_RESISTANCE_SCALE => &mut p.battery_resistance_scale,
        vr::BATTERY_CURRENT_MAX => &mut p.battery_current_max,
        vr::SOC_MIN => &mut p.soc_min,
        vr::SOC_MAX => &mut p.soc_max,
        _ => return None,
    })
}

/// Writes a Real powertrain constant into `p`; `None` if `r` is not one.
pub fn set_real(p: &mut PlantParams, r: u32, v: f64) -> Option<()> {
    *field_mut(p, r)? = v;
    Some(())
}

pub fn get_real(p: &PlantParams, r: u32) -> Option<f64> {
    field_mut(&mut p.clone(), r).map(|f| *f)
}

pub fn set_integer(p: &mut PlantParams, r: u32, v: i32) -> Option<()> {
    match r {
        vr::CELLS_SERIES => p.cells_series = v as u32,
        vr::CELLS_PARALLEL => p.cells_parallel = v as u32,
        _ => return None,
    }
    Some(())
}

pub fn get_integer(p: &PlantParams, r: u32) -> Option<i32> {
    match r {
        vr::CELLS_SERIES => Some(p.cells_series as i32),
        vr::CELLS_PARALLEL => Some(p.cells_parallel as i32),
        _ => None,
    }
}

pub fn set_string(p: &mut PlantParams, r: u32, v: &str) -> Option<Result<(), String>> {
    fn choose<T>(
        name: &str,
        v: &str,
        parse: fn(&str) -> Option<T>,
        names: &str,
        field: &mut T,
    ) -> Result<(), String> {
        match parse(v) {
            Some(m) => {
                *field = m;
                Ok(())
            }
            None => Err(format!("{name}: {v:?} is not one of {names}")),
        }
    }
    Some(match r {
        vr::SPLIT => choose(
            "split",
            v,
            SplitMode::parse,
            "\"wheel\", \"paper\"",
            &mut p.split,
        ),
        vr::ARBITRATION => choose(
            "arbitration",
            v,
            Arbitration::parse,
            "\"hold\", \"follow\"",
            &mut p.arbitration,
        ),
        vr::EM_NO_LOAD_LOSS => choose(
            "em_no_load_loss",
            v,
            EmNoLoadLoss::parse,
            "\"map\", \"none\"",
            &mut p.em_no_load_loss,
        ),
        vr::SHIFT_LOGIC => choose(
            "shift_logic",
            v,
            ShiftLogic::parse,
            "\"speed\", \"kickdown\"",
            &mut p.shift_logic,
        ),
        _ => return None,
    })
}

pub fn get_string(p: &PlantParams, r: u32) -> Option<&'static str> {
    match r {
        vr::SPLIT => Some(p.split.as_str()),
        vr::ARBITRATION => Some(p.arbitration.as_str()),
        vr::EM_NO_LOAD_LOSS => Some(p.em_no_load_loss.as_str()),
        vr::SHIFT_LOGIC => Some(p.shift_logic.as_str()),
        _ => None,
    }
}
