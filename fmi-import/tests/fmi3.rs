//! Loading and running an FMI 3.0 Co-Simulation FMU (the C gain FMU of tests/common/gain3.c, the twin of the
//! FMI 2.0 gain.c) through the same `Fmu` / `FmuInstance` API as FMI 2.0.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex, OnceLock};

use common::write_zip;
use hevsim_fmi_import::connections::{self, ScaleSource};
use hevsim_fmi_import::instance::Phase;
use hevsim_fmi_import::{
    Causality, Fmu, InstanceOptions, LogMessage, LogSink, ScalarType, Status, Variability,
};

const TOKEN: &str = "{5d0c4a3e-8f1b-4c2a-9e7d-3b6a1f0e3000}";
const GAIN3_C: &str = include_str!("common/gain3.c");
const U: u32 = 0;
const Y: u32 = 1;
const K: u32 = 2;
const STEPS: u32 = 3;
const RESOURCE: u32 = 4;
const FLAG: u32 = 5;
const LABEL: u32 = 6;
const CALLS: u32 = 8;

fn model_description(token: &str, extra: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" fmiVersion="3.0" modelName="Gain"
    instantiationToken="{token}" generationTool="hevsim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Gain" canHandleVariableCommunicationStepSize="true" hasEventMode="false"
      canGetAndSetFMUState="false" canSerializeFMUState="false"/>
  <UnitDefinitions>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions><Float64Type name="Speed" unit="m/s"/></TypeDefinitions>
  <LogCategories><Category name="logAll"/><Category name="logStatusError"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="1"/>
  <ModelVariables>
    <Float64 name="u" valueReference="0" causality="input" variability="continuous" declaredType="Speed" start="0"/>
    <Float64 name="der(u)" valueReference="7" causality="input" variability="continuous" unit="m/s2" start="0" derivative="0"/>
    <Float64 name="y" valueReference="1" causality="output" variability="continuous" initial="calculated" unit="km/h"/>
    <Float64 name="k" valueReference="2" causality="parameter" variability="tunable" start="2"/>
    <Int32 name="steps" valueReference="3" causality="output" variability="discrete"/>
    <Int32 name="resource_value" valueReference="4" causality="output" variability="discrete"/>
    <Boolean name="flag" valueReference="5" causality="parameter" variability="tunable" start="false"/>
    <String name="label" valueReference="6" causality="parameter" variability="tunable"><Start value="gain"/></String>
    <String name="calls" valueReference="8" causality="output" variability="discrete"/>
    {extra}
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="0 2"/>
    <Output valueReference="3"/>
    <Output valueReference="4"/>
    <Output valueReference="8"/>
    <InitialUnknown valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
"#
    )
}

fn gain3_so() -> &'static [u8] {
    static SO: OnceLock<(tempfile::TempDir, Vec<u8>)> = OnceLock::new();
    &SO.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let src = dir.path().join("gain3.c");
        std::fs::write(&src, GAIN3_C).unwrap();
        let out = dir.path().join("Gain.so");
        let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
        let res = Command::new(cc)
            .args([
                "-shared", "-fPIC", "-O1", "-Wall", "-Wextra", "-Werror", "-o",
            ])
            .arg(&out)
            .arg(&src)
            .output()
            .expect("run the C compiler");
        assert!(
            res.status.success(),
            "compiling gain3.c failed:\n{}",
            String::from_utf8_lossy(&res.stderr)
        );
        let bytes = std::fs::read(&out).unwrap();
        (dir, bytes)
    })
    .1
}

fn gain3_fmu_with(dir: &Path, md: &str) -> PathBuf {
    let path = dir.join("Gain3.fmu");
    write_zip(
        &path,
        &[
            ("modelDescription.xml", md.as_bytes()),
            ("binaries/x86_64-linux/Gain.so", gain3_so()),
            ("resources/data.txt", b"42\n"),
        ],
    );
    path
}

fn gain3_fmu(dir: &Path) -> PathBuf {
    gain3_fmu_with(dir, &model_description(TOKEN, ""))
}

fn capture() -> (LogSink, Arc<Mutex<Vec<LogMessage>>>) {
    let store = Arc::new(Mutex::new(Vec::new()));
    let s = store.clone();
    (
        LogSink::Custom(Arc::new(move |m: &LogMessage| {
            s.lock().unwrap().push(m.clone())
        })),
        store,
    )
}

fn quiet() -> InstanceOptions {
    InstanceOptions {
        sink: LogSink::Silent,
        ..InstanceOptions::default()
    }
}

#[test]
fn the_fmi3_description_fills_the_same_parsed_description() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain3_fmu(dir.path())).unwrap();
    let md = fmu.description();
    assert!(md.is_fmi3());
    assert_eq!(md.fmi_version, "3.0");
    assert_eq!(md.guid, TOKEN);
    assert_eq!(md.co_simulation.model_identifier, "Gain");
    assert!(md.co_simulation.can_handle_variable_communication_step_size);
    // der(u) is the derivative input of u: the FMU takes input derivatives.
    assert!(md.co_simulation.can_interpolate_inputs);
    let u = md.variable("u").unwrap();
    assert_eq!(
        (u.ty, u.causality, u.variability),
        (ScalarType::Real, Causality::Input, Variability::Continuous)
    );
    assert_eq!(u.unit.as_deref(), Some("m/s"), "from the declared type");
    let du = md.variable("der(u)").unwrap();
    assert_eq!(
        md.variable_by_index(du.derivative.unwrap()).unwrap().name,
        "u"
    );
    assert_eq!(md.variable("steps").unwrap().ty, ScalarType::Integer);
    assert_eq!(md.variable("flag").unwrap().ty, ScalarType::Boolean);
    let label = md.variable("label").unwrap();
    assert_eq!(label.ty, ScalarType::String);
    assert_eq!(
        label.start,
        Some(hevsim_fmi_import::StartValue::String("gain".into()))
    );
    let outs: Vec<&str> = md
        .model_structure
        .outputs
        .iter()
        .map(|o| md.variable_by_index(o.index).unwrap().name.as_str())
        .collect();
    assert_eq!(outs, ["y", "steps", "resource_value", "calls"]);
    let y = &md.model_structure.outputs[0];
    let deps: Vec<&str> = y
        .dependencies
        .as_ref()
        .unwrap()
        .iter()
        .map(|&i| md.variable_by_index(i).unwrap().name.as_str())
        .collect();
    assert_eq!(deps, ["u", "k"]);
    assert_eq!(fmu.library().version(), "3.0");
    assert!(fmu.library().api().is_none() && fmu.library().api3().is_some());
    assert!(fmu.library().takes_input_derivatives());
    // Units connect as for FMI 2.0: km/h against m/s, from the unit definitions (u's unit from its declared type).
    let s = connections::scale_between(md, u, md, md.variable("y").unwrap(), None).unwrap();
    assert_eq!(s.source, ScaleSource::UnitDefinitions);
    assert!((s.apply(1.0) - 3.6).abs() < 1e-12, "{s:?}");
}

#[test]
fn an_fmi3_instance_runs_through_the_same_calls() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain3_fmu(dir.path())).unwrap();
    let (sink, log) = capture();
    let mut g = fmu
        .instantiate_with(
            "g",
            &InstanceOptions {
                sink,
                logging_on: true,
                ..InstanceOptions::default()
            },
        )
        .unwrap();
    assert!(log.lock().unwrap()[0]
        .message
        .contains("instantiated with 9 variables"));
    g.set_real(&[K], &[3.0]).unwrap();
    g.set_boolean(&[FLAG], &[true]).unwrap();
    g.set_string(&[LABEL], &["three"]).unwrap();
    g.setup_experiment(None, 0.0, Some(10.0)).unwrap();
    g.enter_initialization_mode().unwrap();
    g.set_real(&[U], &[1.5]).unwrap();
    g.exit_initialization_mode().unwrap();
    assert_eq!(g.phase(), Phase::StepMode);
    assert_eq!(g.get_real_value(Y).unwrap(), 4.5);
    g.set_real_input_derivatives(&[U], &[1], &[0.5]).unwrap();
    g.do_step(0.0, 2.0).unwrap();
    assert_eq!(g.get_real_value(Y).unwrap(), 3.0 * (1.5 + 0.5 * 2.0));
    let mut ints = [0; 2];
    g.get_integer(&[STEPS, RESOURCE], &mut ints).unwrap();
    assert_eq!(ints, [1, 42], "the resource path reaches the FMU");
    let mut b = [false];
    g.get_boolean(&[FLAG], &mut b).unwrap();
    assert!(b[0]);
    assert_eq!(g.get_string(&[LABEL]).unwrap(), ["three"]);
    assert!(log
        .lock()
        .unwrap()
        .iter()
        .any(|m| m.message == "step 1 done, y = 7.5"));
    g.terminate().unwrap();
    assert_eq!(
        g.get_string(&[CALLS]).unwrap(),
        ["EnterInitializationMode,ExitInitializationMode,DoStep,Terminate"]
    );
    g.reset().unwrap();
    assert_eq!(g.phase(), Phase::Instantiated);
    assert_eq!(g.get_string(&[CALLS]).unwrap(), ["Reset"]);
    assert_eq!(
        g.get_real_value(K).unwrap(),
        2.0,
        "reset restores the start values"
    );
    // A second episode after the reset, then drop (terminate + free).
    g.setup_experiment(None, 0.0, None).unwrap();
    g.enter_initialization_mode().unwrap();
    g.exit_initialization_mode().unwrap();
    g.do_step(0.0, 1.0).unwrap();
}

#[test]
fn fmi3_errors_name_the_function_and_quote_the_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain3_fmu(dir.path())).unwrap();
    let mut g = fmu.instantiate_with("g", &quiet()).unwrap();
    let e = g.set_real(&[Y], &[1.0]).unwrap_err();
    assert_eq!(e.function, "fmi3SetFloat64");
    assert_eq!(e.status, Some(Status::Error));
    let text = e.to_string();
    assert!(
        text.contains("cannot set value reference 1") && text.contains("Gain"),
        "{text}"
    );
    g.reset().unwrap();
    let e = g.enter_step_mode().unwrap_err();
    assert!(e.to_string().contains("not in event mode"), "{e}");
    g.reset().unwrap();
    let e = g
        .set_real_input_derivatives(&[K], &[1], &[1.0])
        .unwrap_err();
    assert!(
        e.to_string().contains("no input that is the derivative"),
        "{e}"
    );
    let e = g.get_fmu_state().unwrap_err();
    assert!(e.to_string().contains("FMI 3.0"), "{e}");
    // The FMU asks to stop past its stop time.
    g.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    g.enter_initialization_mode().unwrap();
    g.exit_initialization_mode().unwrap();
    g.do_step(0.0, 1.0).unwrap();
    let e = g.do_step(1.0, 1.0).unwrap_err();
    assert!(e.to_string().contains("terminateSimulation"), "{e}");
}

#[test]
fn fmi3_refusals_name_the_variable_or_the_token() {
    let dir = tempfile::tempdir().unwrap();
    let bad = gain3_fmu_with(dir.path(), &model_description("{other}", ""));
    let fmu = Fmu::load(&bad).unwrap();
    let e = fmu.instantiate_with("g", &quiet()).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("fmi3InstantiateCoSimulation")
            && text.contains("instantiation token mismatch"),
        "{text}"
    );
    for (extra, want) in [
        (
            r#"<Float32 name="f" valueReference="20" causality="output"/>"#,
            "FMI 3.0 type Float32 is not supported",
        ),
        (
            r#"<Float64 name="a" valueReference="21" causality="output"><Dimension start="3"/></Float64>"#,
            "array variables",
        ),
        (
            r#"<Float64 name="d" valueReference="22" causality="input" derivative="99"/>"#,
            "derivative=\"99\"",
        ),
        (
            r#"<Float64 name="dup" valueReference="2" causality="output"/>"#,
            "valueReference 2",
        ),
    ] {
        let d = tempfile::tempdir().unwrap();
        let p = gain3_fmu_with(d.path(), &model_description(TOKEN, extra));
        let e = Fmu::load(&p).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("Gain3.fmu"), "{want}: {e}");
    }
    // No binary for this platform under FMI 3.0's folder name.
    let p = dir.path().join("NoBinary.fmu");
    write_zip(
        &p,
        &[
            (
                "modelDescription.xml",
                model_description(TOKEN, "").as_bytes(),
            ),
            ("binaries/linux64/Gain.so", gain3_so()),
        ],
    );
    let e = Fmu::load(&p).unwrap_err().to_string();
    assert!(e.contains("binaries/x86_64-linux/Gain.so"), "{e}");
}
