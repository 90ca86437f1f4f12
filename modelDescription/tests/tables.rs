//! The tables are valid FMI 2.0 and agree with the physics crate's defaults.

use hevsim_fmi2::{Causality, Start};
use hevsim_model_description::{controller, plant, powertrain_params as pt};
use hevsim_powertrain::params::PlantParams;

#[test]
fn tables_are_valid() {
    plant::DESCRIPTION.validate().unwrap();
    controller::DESCRIPTION.validate().unwrap();
}

#[test]
fn public_names_are_present() {
    for n in [
        "speed_ref",
        "em_torque_cmd",
        "vehicle_speed",
        "torque_demand",
        "soc",
        "fuel_rate",
        "battery_power",
        "engine_torque",
        "engine_speed",
        "em_torque",
        "em_speed",
        "gear",
        "fuel_mass",
        "distance",
        "soc_init",
        "substep",
    ] {
        assert!(plant::DESCRIPTION.by_name(n).is_some(), "plant lacks {n}");
    }
    for n in [
        "vehicle_speed",
        "torque_demand",
        "soc",
        "fuel_rate",
        "battery_power",
        "em_torque_cmd",
        "reward",
        "episode_return",
        "strategy",
        "warm_start",
        "learning",
        "epsilon",
        "alpha",
        "gamma",
        "seed",
        "qtable_path",
        "s_dis",
        "s_chg",
    ] {
        assert!(
            controller::DESCRIPTION.by_name(n).is_some(),
            "controller lacks {n}"
        );
    }
}

/// Every plant parameter is bound to a field, and its start value is the physics crate's default (`maps_dir`, a
/// folder rather than a physical value, is the FMU's own and starts empty: its resources).
#[test]
fn plant_parameter_starts_equal_the_physics_defaults() {
    let d = PlantParams::default();
    for v in plant::DESCRIPTION
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
    {
        match v.start {
            Start::Real(x) => {
                let got = plant::get_real_param(&d, v.vr)
                    .unwrap_or_else(|| panic!("{} has no binding", v.name));
                assert_eq!(
                    got, x,
                    "{}: table start {x}, PlantParams::default() {got}",
                    v.name
                );
                let mut p = d.clone();
                plant::set_real_param(&mut p, v.vr, x + 1.0).unwrap();
                assert_eq!(
                    plant::get_real_param(&p, v.vr),
                    Some(x + 1.0),
                    "{} binding is not symmetric",
                    v.name
                );
            }
            Start::Integer(x) => assert_eq!(pt::get_integer(&d, v.vr), Some(x), "{}", v.name),
            Start::String(x) if v.vr == plant::vr::MAPS_DIR => assert_eq!(x, ""),
            Start::String(x) => assert_eq!(pt::get_string(&d, v.vr), Some(x), "{}", v.name),
            _ => panic!("{} has no start", v.name),
        }
    }
}

#[test]
fn guids_differ_and_are_stable() {
    assert_ne!(plant::DESCRIPTION.guid(), controller::DESCRIPTION.guid());
    assert_eq!(plant::DESCRIPTION.guid(), plant::DESCRIPTION.guid());
}

/// `shift_logic` is a shared powertrain constant (the controller's model must shift as the plant does); its two
/// values round-trip and any other is refused with the value named.
#[test]
fn shift_logic_is_shared_and_refuses_unknown_values() {
    use hevsim_powertrain::params::ShiftLogic;
    let vr = pt::vr::SHIFT_LOGIC;
    assert_eq!(
        plant::DESCRIPTION.by_name("shift_logic").map(|v| v.vr),
        Some(vr)
    );
    assert_eq!(
        controller::DESCRIPTION.by_name("shift_logic").map(|v| v.vr),
        Some(vr)
    );
    let mut p = PlantParams::default();
    assert_eq!(p.shift_logic, ShiftLogic::Kickdown);
    for (name, logic) in [
        ("speed", ShiftLogic::Speed),
        ("kickdown", ShiftLogic::Kickdown),
    ] {
        pt::set_string(&mut p, vr, name).unwrap().unwrap();
        assert_eq!(p.shift_logic, logic);
        assert_eq!(pt::get_string(&p, vr), Some(name));
    }
    let e = pt::set_string(&mut p, vr, "kick-down")
        .unwrap()
        .unwrap_err();
    assert_eq!(
        e,
        "shift_logic: \"kick-down\" is not one of \"speed\", \"kickdown\""
    );
    assert_eq!(
        p.shift_logic,
        ShiftLogic::Kickdown,
        "a refused value changes nothing"
    );
}
