//! The tables with their FMI 3.0 additions are valid FMI 3.0, and the FMI 3.0 description is the FMI 2.0 table.

use hevsim_fmi2::fmi3::{xml, Fmi3Variables, InputDerivative};
use hevsim_model_description::{controller, plant};

#[test]
fn fmi3_tables_are_valid() {
    plant::FMI3.validate(&plant::DESCRIPTION).unwrap();
    controller::FMI3.validate(&controller::DESCRIPTION).unwrap();
}

#[test]
fn a_shared_value_reference_is_refused_naming_both() {
    let clash = Fmi3Variables {
        time_vr: plant::vr::GEAR,
        input_derivatives: &[],
    };
    let e = clash.validate(&plant::DESCRIPTION).unwrap_err();
    assert!(e.contains("gear") && e.contains("time"), "{e}");
    let not_an_input = Fmi3Variables {
        time_vr: 400,
        input_derivatives: &[InputDerivative {
            name: "der(soc)",
            vr: 401,
            of: plant::vr::SOC,
            unit: None,
            description: "",
        }],
    };
    let e = not_an_input.validate(&plant::DESCRIPTION).unwrap_err();
    assert!(
        e.contains("der(soc)") && e.contains("not a Real input"),
        "{e}"
    );
    let same_name = Fmi3Variables {
        time_vr: 400,
        input_derivatives: &[InputDerivative {
            name: "soc",
            vr: 401,
            of: plant::vr::SPEED_REF,
            unit: None,
            description: "",
        }],
    };
    let e = same_name.validate(&plant::DESCRIPTION).unwrap_err();
    assert!(e.contains("soc") && e.contains("twice"), "{e}");
}

#[test]
fn fmi3_description_declares_every_table_variable_once() {
    for (md, x) in [
        (&plant::DESCRIPTION, &plant::FMI3),
        (&controller::DESCRIPTION, &controller::FMI3),
    ] {
        let text = xml::xml(md, x);
        assert!(text.contains("fmiVersion=\"3.0\""));
        assert!(text.contains(&format!(
            "instantiationToken=\"{}\"",
            xml::instantiation_token(md, x)
        )));
        for v in md.variables {
            let needle = format!(" name=\"{}\" valueReference=\"{}\"", v.name, v.vr);
            assert_eq!(text.matches(&needle).count(), 1, "{}", v.name);
        }
        assert!(text.contains("causality=\"independent\""));
        assert!(text.contains("hasEventMode=\"false\""));
    }
    let plant_xml = xml::xml(&plant::DESCRIPTION, &plant::FMI3);
    assert!(plant_xml.contains(&format!(
        "name=\"der(speed_ref)\" valueReference=\"{}\"",
        plant::vr3::DER_SPEED_REF
    )));
    assert!(plant_xml.contains(&format!("derivative=\"{}\"", plant::vr::SPEED_REF)));
}

#[test]
fn instantiation_tokens_differ_from_the_guids_and_each_other() {
    let p = xml::instantiation_token(&plant::DESCRIPTION, &plant::FMI3);
    let c = xml::instantiation_token(&controller::DESCRIPTION, &controller::FMI3);
    assert_ne!(p, c);
    assert_ne!(p, plant::DESCRIPTION.guid());
    assert_ne!(c, controller::DESCRIPTION.guid());
}
