//! HevPlant: the parallel HEV.

use crate::powertrain_params::POWERTRAIN_PARAMETERS;
use hevsim_fmi2::fmi3::{Fmi3Variables, InputDerivative};
use hevsim_fmi2::{variables, Capabilities, ModelDescription, Var, LOG_CATEGORIES};
use hevsim_powertrain::params::PlantParams;

/// The start values of the parameters: the default vehicle's, read from its one definition.
const DEFAULT: PlantParams = PlantParams::DEFAULT;

variables! {
    pub mod vr;
    static OWN = {
        SPEED_REF = 0 => Var::real("speed_ref").input().unit("m/s").start_real(0.0).min(0.0)
            .desc("Vehicle speed reference; with an input derivative it is followed linearly over the step, else held (feed the value at the end of the step)"),
        EM_TORQUE_CMD = 1 => Var::real("em_torque_cmd").input().unit("N.m").start_real(0.0)
            .desc("Supervisor's EM torque command at the EM shaft, held over the step"),
        VEHICLE_SPEED = 10 => Var::real("vehicle_speed").output().unit("m/s").desc("Vehicle speed"),
        TORQUE_DEMAND = 11 => Var::real("torque_demand").output().unit("N.m")
            .desc("Driver's torque demand at the transmission input (accelerator x torque_ref)"),
        SOC = 12 => Var::real("soc").output().desc("Battery state of charge"),
        FUEL_RATE = 13 => Var::real("fuel_rate").output().unit("g/s").desc("Engine fuel rate, mean over the last communication step"),
        BATTERY_POWER = 14 => Var::real("battery_power").output().unit("W")
            .desc("Battery terminal power (positive = discharge), mean over the last communication step"),
        ENGINE_TORQUE = 15 => Var::real("engine_torque").output().unit("N.m").desc("Engine torque"),
        ENGINE_SPEED = 16 => Var::real("engine_speed").output().unit("rad/s").desc("Engine speed"),
        EM_TORQUE = 17 => Var::real("em_torque").output().unit("N.m").desc("EM torque after limits, incl. regenerative braking"),
        EM_SPEED = 18 => Var::real("em_speed").output().unit("rad/s").desc("EM speed"),
        GEAR = 19 => Var::integer("gear").output().desc("Engaged gear (1-4)"),
        FUEL_MASS = 20 => Var::real("fuel_mass").output().unit("g").desc("Fuel used since the start"),
        DISTANCE = 21 => Var::real("distance").output().unit("m").desc("Distance travelled since the start"),
        MASS = 200 => Var::real("mass").parameter().unit("kg").start_real(DEFAULT.mass).range(1.0, 1e6).desc("Vehicle mass (paper Table 1, curb weight)"),
        DRAG_COEFFICIENT = 201 => Var::real("drag_coefficient").parameter().start_real(DEFAULT.drag_coefficient).range(0.0, 10.0).desc("Aerodynamic drag coefficient Cd (ours)"),
        FRONTAL_AREA = 202 => Var::real("frontal_area").parameter().unit("m2").start_real(DEFAULT.frontal_area).range(0.0, 100.0).desc("Frontal area A (ours)"),
        ROLLING_RESISTANCE = 203 => Var::real("rolling_resistance").parameter().start_real(DEFAULT.rolling_resistance).range(0.0, 1.0)
            .desc("Rolling resistance coefficient f_roll (ours)"),
        AIR_DENSITY = 204 => Var::real("air_density").parameter().unit("kg/m3").start_real(DEFAULT.air_density).range(0.0, 10.0).desc("Air density rho"),
        GRAVITY = 205 => Var::real("gravity").parameter().unit("m/s2").start_real(DEFAULT.gravity).range(0.0, 100.0).desc("Gravitational acceleration g"),
        ROAD_GRADE = 206 => Var::real("road_grade").parameter().unit("rad").start_real(DEFAULT.road_grade).range(-0.45, 0.45).desc("Road slope angle beta"),
        SOC_INIT = 207 => Var::real("soc_init").parameter().start_real(DEFAULT.soc_init).range(0.0, 1.0).desc("Initial state of charge"),
        TORQUE_REF = 208 => Var::real("torque_ref").parameter().unit("N.m").start_real(DEFAULT.torque_ref).range(1.0, 1e5)
            .desc("T_ref: torque demand at full accelerator pedal (paper eq. 18)"),
        DRIVER_KP = 209 => Var::real("driver_kp").parameter().unit("s/m").start_real(DEFAULT.driver_kp).range(0.0, 1e3)
            .desc("Driver PI proportional gain (pedal per m/s of speed error)"),
        DRIVER_KI = 210 => Var::real("driver_ki").parameter().unit("1/m").start_real(DEFAULT.driver_ki).range(0.0, 1e3)
            .desc("Driver PI integral gain (pedal per m of integrated speed error)"),
        DRIVER_KD = 211 => Var::real("driver_kd").parameter().unit("s2/m").start_real(DEFAULT.driver_kd).range(0.0, 1e3)
            .desc("Driver derivative gain (pedal per m/s2 of speed-error rate); 0 = PI"),
        SUBSTEP = 212 => Var::real("substep").parameter().unit("s").start_real(DEFAULT.substep).range(1e-4, 1.0)
            .desc("Fixed integration sub-step inside a communication step"),
        MAPS_DIR = 213 => Var::string("maps_dir").parameter().start_string("")
            .desc("Folder with the component maps (the file names of resources/); empty = the FMU's own resources"),
    }
}

const N: usize = OWN.len() + POWERTRAIN_PARAMETERS.len();
static ALL: [Var; N] = crate::concat(OWN, POWERTRAIN_PARAMETERS);

pub static DESCRIPTION: ModelDescription = ModelDescription {
    model_name: "HevPlant",
    model_identifier: "HevPlant",
    description: "Parallel hybrid electric vehicle (engine on the front axle through a 4-speed gearbox, EM on the rear \
                  axle, Rint battery) with a PI driver following a speed reference",
    version: env!("CARGO_PKG_VERSION"),
    author: "hevsim",
    license: "MIT; component maps derived from NREL ADVISOR 2003 data and simses-lite (BSD-3-Clause), see resources/SOURCES.md",
    capabilities: Capabilities {
        can_handle_variable_communication_step_size: true,
        can_interpolate_inputs: true,
        max_output_derivative_order: 0,
        can_get_and_set_fmu_state: true,
        can_serialize_fmu_state: true,
    },
    log_categories: LOG_CATEGORIES,
    default_experiment: Some((0.0, 1369.0, 1.0)),
    variables: &ALL,
    index: hevsim_fmi2::variables::VarIndex::new(),
};

/// Value references of the variables only the FMI 3.0 description has.
pub mod vr3 {
    pub const TIME: u32 = 400;
    pub const DER_SPEED_REF: u32 = 401;
}

/// The FMI 3.0 description's own variables: `time`, and the slope of speed_ref as an input (FMI 3.0 has no
/// fmi2SetRealInputDerivatives; setting `der(speed_ref)` is the same as that call with order 1).
pub static FMI3: Fmi3Variables = Fmi3Variables {
    time_vr: vr3::TIME,
    input_derivatives: &[InputDerivative {
        name: "der(speed_ref)",
        vr: vr3::DER_SPEED_REF,
        of: vr::SPEED_REF,
        unit: Some("m/s2"),
        description: "Slope of speed_ref over the coming step (speed_ref is then followed linearly); 0 holds speed_ref",
    }],
};

/// The [`PlantParams`] field behind a plant-only Real parameter.
fn field_mut(p: &mut PlantParams, r: u32) -> Option<&mut f64> {
    Some(match r {
        vr::MASS => &mut p.mass,
        vr::DRAG_COEFFICIENT => &mut p.drag_coefficient,
        vr::FRONTAL_AREA => &mut p.frontal_area,
        vr::ROLLING_RESISTANCE => &mut p.rolling_resistance,
        vr::AIR_DENSITY => &mut p.air_density,
        vr::GRAVITY => &mut p.gravity,
        vr::ROAD_GRADE => &mut p.road_grade,
        vr::SOC_INIT => &mut p.soc_init,
        vr::TORQUE_REF => &mut p.torque_ref,
        vr::DRIVER_KP => &mut p.driver_kp,
        vr::DRIVER_KI => &mut p.driver_ki,
        vr::DRIVER_KD => &mut p.driver_kd,
        vr::SUBSTEP => &mut p.substep,
        _ => return None,
    })
}

/// Writes any Real parameter of the plant (own or powertrain) into `p`; `None` if `r` is not a Real parameter.
pub fn set_real_param(p: &mut PlantParams, r: u32, v: f64) -> Option<()> {
    match field_mut(p, r) {
        Some(f) => {
            *f = v;
            Some(())
        }
        None => crate::powertrain_params::set_real(p, r, v),
    }
}

pub fn get_real_param(p: &PlantParams, r: u32) -> Option<f64> {
    field_mut(&mut p.clone(), r)
        .map(|f| *f)
        .or_else(|| crate::powertrain_params::get_real(p, r))
}
