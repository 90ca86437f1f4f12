//! Loading and running a real FMI 2.0 CS FMU (the C gain FMU of tests/common/gain.c) through the C interface.

mod common;

use std::sync::{Arc, Mutex};

use common::*;
use hevsim_fmi_import::connections::{self, ConnectionError, ScaleSource, UnitSpec};
use hevsim_fmi_import::instance::Phase;
use hevsim_fmi_import::LoadOptions;
use hevsim_fmi_import::{
    Causality, Fmu, ImportError, InstanceOptions, LogMessage, LogSink, Status, StatusKind,
};

const U: u32 = 0;
const Y: u32 = 1;
const K: u32 = 2;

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
fn load_parses_description_and_library() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain_fmu(dir.path())).unwrap();
    let md = fmu.description();
    assert_eq!(md.model_name, "Gain");
    assert_eq!(md.guid, GUID);
    assert_eq!(fmu.model_identifier(), "Gain");
    assert!(md.co_simulation.can_interpolate_inputs);
    assert!(md.co_simulation.can_get_and_set_fmu_state);
    assert_eq!(md.model_variables.len(), 7);
    let y = md.variable("y").unwrap();
    assert_eq!((y.value_reference, y.causality), (1, Causality::Output));
    assert_eq!(y.unit.as_deref(), Some("km/h"));
    assert_eq!(md.model_structure.outputs.len(), 3);
    assert_eq!(md.model_structure.outputs[0].dependencies, Some(vec![1, 3]));
    assert_eq!(fmu.library().version(), "2.0");
    assert_eq!(fmu.library().types_platform(), "default");
    assert!(fmu.library().takes_input_derivatives());
    assert!(fmu.resource_uri().starts_with("file:///"));
    assert!(fmu.resource_uri().ends_with("/resources"));
    assert!(fmu.extracted_dir().join("resources/data.txt").is_file());
}

#[test]
fn simulate_set_get_do_step() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain_fmu(dir.path())).unwrap();
    let mut inst = fmu.instantiate_with("gain", &quiet()).unwrap();
    assert_eq!(fmu.live_instances(), 1);
    inst.setup_experiment(None, 0.0, Some(10.0)).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_real(&[K], &[3.0]).unwrap();
    inst.exit_initialization_mode().unwrap();
    assert_eq!(inst.phase(), Phase::StepMode);

    let mut y = [0.0];
    for i in 0..5 {
        inst.set_real(&[U], &[i as f64]).unwrap();
        inst.do_step(i as f64, 1.0).unwrap();
        inst.get_real(&[Y], &mut y).unwrap();
        assert_eq!(y[0], 3.0 * i as f64);
    }
    let mut steps = [0];
    inst.get_integer(&[0], &mut steps).unwrap();
    assert_eq!(steps[0], 5);
    assert_eq!(
        inst.get_real_status(StatusKind::LastSuccessfulTime)
            .unwrap(),
        5.0
    );
    assert!(!inst.get_boolean_status(StatusKind::Terminated).unwrap());

    // the resources/ URI reached the FMU: it read resources/data.txt
    let mut rv = [0];
    inst.get_integer(&[1], &mut rv).unwrap();
    assert_eq!(rv[0], 42);

    // Boolean and String
    let mut flag = [true];
    inst.get_boolean(&[0], &mut flag).unwrap();
    assert!(!flag[0]);
    inst.set_boolean(&[0], &[true]).unwrap();
    inst.get_boolean(&[0], &mut flag).unwrap();
    assert!(flag[0]);
    assert_eq!(inst.get_string(&[0]).unwrap(), vec!["gain".to_string()]);
    inst.set_string(&[0], &["renamed"]).unwrap();
    assert_eq!(inst.get_string(&[0]).unwrap(), vec!["renamed".to_string()]);

    // input derivatives: y = k * (u + du * h)
    inst.set_real(&[U], &[1.0]).unwrap();
    inst.set_real_input_derivatives(&[U], &[1], &[0.5]).unwrap();
    inst.do_step(5.0, 2.0).unwrap();
    assert_eq!(inst.get_real_value(Y).unwrap(), 3.0 * (1.0 + 0.5 * 2.0));

    inst.terminate().unwrap();
    inst.reset().unwrap();
    assert_eq!(inst.get_real_value(K).unwrap(), 2.0);
    drop(inst);
    assert_eq!(fmu.live_instances(), 0);
}

#[test]
fn fmu_state_save_restore_serialize() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain_fmu(dir.path())).unwrap();
    let mut inst = fmu.instantiate_with("s", &quiet()).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.set_real_value(U, 1.0).unwrap();
    inst.do_step(0.0, 1.0).unwrap();
    let saved = inst.get_fmu_state().unwrap();
    let bytes = inst.serialize_fmu_state(&saved).unwrap();
    inst.set_real_value(U, 10.0).unwrap();
    inst.do_step(1.0, 1.0).unwrap();
    assert_eq!(inst.get_real_value(Y).unwrap(), 20.0);
    inst.set_fmu_state(&saved).unwrap();
    assert_eq!(inst.get_real_value(Y).unwrap(), 2.0);
    inst.free_fmu_state(saved).unwrap();

    inst.set_real_value(U, 7.0).unwrap();
    let restored = inst.deserialize_fmu_state(&bytes).unwrap();
    inst.set_fmu_state(&restored).unwrap();
    assert_eq!(inst.get_real_value(U).unwrap(), 1.0);
    // `restored` is not freed explicitly: the instance frees it on drop.

    // a state of another instance is refused without calling the FMU
    let mut other = fmu.instantiate_with("o", &quiet()).unwrap();
    let e = other.set_fmu_state(&restored).unwrap_err();
    assert!(e.to_string().contains("another instance"), "{e}");
}

#[test]
fn logging_is_formatted_and_forwarded() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain_fmu(dir.path())).unwrap();
    let (sink, store) = capture();
    let mut inst = fmu
        .instantiate_with(
            "logged",
            &InstanceOptions {
                logging_on: true,
                sink,
                ..InstanceOptions::default()
            },
        )
        .unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.set_real_value(U, 2.0).unwrap();
    inst.do_step(0.0, 1.0).unwrap();

    let msgs = store.lock().unwrap().clone();
    let texts: Vec<&str> = msgs.iter().map(|m| m.message.as_str()).collect();
    assert!(
        texts.contains(&"instantiated logged with 7 variables"),
        "{texts:?}"
    );
    let first = &msgs[0];
    assert_eq!(first.instance, "logged");
    assert_eq!(first.status, Status::Ok);
    assert_eq!(first.category, "logAll");
    // %d formatting, and #r1# replaced by the variable name
    assert!(texts.contains(&"step 1 done, y = 4"), "{texts:?}");
    // a message longer than the logger's stack buffer arrives whole
    let long = texts.iter().find(|t| t.starts_with("long: ")).unwrap();
    assert_eq!(long.len(), 6 + 3000);
    assert!(long.ends_with("xxEND"));
    // the ring buffer keeps them too
    assert!(inst
        .last_messages(10)
        .iter()
        .any(|m| m.message == "step 1 done, y = 4"));
}

#[test]
fn warning_passes_error_is_reported_with_messages() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain_fmu(dir.path())).unwrap();
    let (sink, store) = capture();
    let mut inst = fmu
        .instantiate_with(
            "w",
            &InstanceOptions {
                sink,
                ..InstanceOptions::default()
            },
        )
        .unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.set_real_value(U, 5000.0).unwrap();
    inst.do_step(0.0, 1.0).unwrap(); // fmi2Warning: passed
    {
        let msgs = store.lock().unwrap();
        assert!(msgs
            .iter()
            .any(|m| m.status == Status::Warning && m.message == "u = 5000 is suspiciously large"));
        assert!(msgs
            .iter()
            .any(|m| m.category == "hevsim" && m.message == "fmi2DoStep returned fmi2Warning"));
    }

    let e = inst.do_step(1.0, -1.0).unwrap_err();
    assert_eq!(e.function, "fmi2DoStep");
    assert_eq!(e.status, Some(Status::Error));
    assert_eq!(e.model, "Gain");
    assert_eq!(e.instance, "w");
    let text = e.to_string();
    assert!(text.contains("fmi2DoStep returned fmi2Error"), "{text}");
    assert!(
        text.contains("invalid communication step size -1 at t=1"),
        "{text}"
    );
    assert_eq!(inst.phase(), Phase::Error);

    // setting an output: the FMU's message names the variable (#r1# substituted)
    inst.reset().unwrap();
    let e = inst.set_real(&[Y], &[1.0]).unwrap_err();
    assert!(e.to_string().contains("cannot set y"), "{e}");

    // slice length mismatch: refused before calling the FMU
    let mut out = [0.0; 2];
    let e = inst.get_real(&[U], &mut out).unwrap_err();
    assert_eq!(e.status, None);
}

#[test]
fn guid_mismatch_is_an_error_quoting_the_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let md = model_description("{00000000-0000-0000-0000-000000000000}");
    let path = gain_fmu_with(dir.path(), "BadGuid.fmu", &md, gain_so());
    let fmu = Fmu::load(&path).unwrap();
    let e = fmu.instantiate_with("g", &quiet()).unwrap_err();
    assert_eq!(e.function, "fmi2Instantiate");
    let text = e.to_string();
    assert!(text.contains("GUID mismatch"), "{text}");
    assert!(
        text.contains("{00000000-0000-0000-0000-000000000000}"),
        "{text}"
    );
    assert_eq!(fmu.live_instances(), 0);
}

#[test]
fn missing_symbol_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let so = std::fs::read(compile_gain(&["OMIT_DOSTEP"])).unwrap();
    let path = gain_fmu_with(dir.path(), "NoStep.fmu", &model_description(GUID), &so);
    let e = Fmu::load(&path).unwrap_err();
    match &e {
        ImportError::MissingSymbol { symbol, .. } => assert_eq!(*symbol, "fmi2DoStep"),
        other => panic!("unexpected {other}"),
    }
    let text = e.to_string();
    assert!(
        text.contains("fmi2DoStep") && text.contains("Gain.so") && text.contains("NoStep.fmu"),
        "{text}"
    );
}

#[test]
fn missing_binary_is_named_with_the_contents() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("WinOnly.fmu");
    write_zip(
        &path,
        &[
            ("modelDescription.xml", model_description(GUID).as_bytes()),
            ("binaries/win64/Gain.dll", b"MZ"),
        ],
    );
    let e = Fmu::load(&path).unwrap_err();
    assert!(matches!(e, ImportError::MissingBinary { .. }), "{e}");
    let text = e.to_string();
    assert!(text.contains("binaries/linux64/Gain.so"), "{text}");
    assert!(text.contains("binaries/win64/Gain.dll"), "{text}");
    assert!(text.contains("WinOnly.fmu"), "{text}");
}

#[test]
fn not_a_zip_and_no_model_description_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("text.fmu");
    std::fs::write(&path, "this is not a zip archive").unwrap();
    let e = Fmu::load(&path).unwrap_err();
    assert!(matches!(e, ImportError::NotAZip { .. }), "{e}");
    assert!(e.to_string().contains("text.fmu"), "{e}");

    let e = Fmu::load(dir.path().join("absent.fmu")).unwrap_err();
    assert!(e.to_string().contains("absent.fmu"), "{e}");

    let path = dir.path().join("NoMd.fmu");
    write_zip(&path, &[("binaries/linux64/Gain.so", gain_so())]);
    let e = Fmu::load(&path).unwrap_err();
    assert!(
        matches!(e, ImportError::MissingModelDescription { .. }),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains("NoMd.fmu") && text.contains("modelDescription.xml"),
        "{text}"
    );
}

#[test]
fn missing_attribute_names_the_variable() {
    let dir = tempfile::tempdir().unwrap();
    let md = model_description(GUID).replace(r#"name="k" valueReference="2""#, r#"name="k""#);
    let path = gain_fmu_with(dir.path(), "NoVr.fmu", &md, gain_so());
    let e = Fmu::load(&path).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("NoVr.fmu") && text.contains("\"k\"") && text.contains("valueReference"),
        "{text}"
    );
}

#[test]
fn two_instances_are_independent_and_movable_across_threads() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain_fmu(dir.path())).unwrap();
    let mut a = fmu.instantiate_with("a", &quiet()).unwrap();
    let mut b = fmu.instantiate_with("b", &quiet()).unwrap();
    assert_eq!(fmu.live_instances(), 2);
    for inst in [&mut a, &mut b] {
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
    }
    a.set_real(&[K, U], &[10.0, 1.0]).unwrap();
    b.set_real(&[U], &[1.0]).unwrap();
    a.do_step(0.0, 1.0).unwrap();
    b.do_step(0.0, 1.0).unwrap();
    b.do_step(1.0, 1.0).unwrap();
    assert_eq!(a.get_real_value(Y).unwrap(), 10.0);
    assert_eq!(b.get_real_value(Y).unwrap(), 2.0);
    let mut n = [0];
    a.get_integer(&[0], &mut n).unwrap();
    assert_eq!(n[0], 1);
    b.get_integer(&[0], &mut n).unwrap();
    assert_eq!(n[0], 2);

    // instances and the Fmu handle move to other threads
    let fmu2 = fmu.clone();
    let handles: Vec<_> = [a, b]
        .into_iter()
        .enumerate()
        .map(|(i, mut inst)| {
            std::thread::spawn(move || {
                for s in 0..100 {
                    inst.set_real_value(U, i as f64 + 1.0).unwrap();
                    inst.do_step(2.0 + s as f64, 1.0).unwrap();
                }
                inst.get_real_value(Y).unwrap()
            })
        })
        .collect();
    let c = std::thread::spawn(move || {
        let mut c = fmu2.instantiate_with("c", &quiet()).unwrap();
        c.setup_experiment(None, 0.0, None).unwrap();
        c.enter_initialization_mode().unwrap();
        c.exit_initialization_mode().unwrap();
        c.get_real_value(K).unwrap()
    });
    let ys: Vec<f64> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert_eq!(ys, vec![10.0, 4.0]);
    assert_eq!(c.join().unwrap(), 2.0);
    assert_eq!(fmu.live_instances(), 0);

    // two loads of the same file are separate copies
    let other = Fmu::load(fmu.path()).unwrap();
    assert_ne!(other.extracted_dir(), fmu.extracted_dir());
}

#[test]
fn extraction_folder_removed_when_last_user_drops() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain_fmu(dir.path())).unwrap();
    let extracted = fmu.extracted_dir().to_path_buf();
    let inst = fmu.instantiate_with("x", &quiet()).unwrap();
    drop(fmu);
    assert!(extracted.exists(), "the instance keeps the FMU alive");
    drop(inst);
    assert!(!extracted.exists());
}

#[test]
fn temp_parent_option() {
    let dir = tempfile::tempdir().unwrap();
    let parent = dir.path().join("extract");
    std::fs::create_dir(&parent).unwrap();
    let fmu = Fmu::load_with(
        gain_fmu(dir.path()),
        &LoadOptions {
            temp_parent: Some(parent.clone()),
            ..LoadOptions::default()
        },
    )
    .unwrap();
    assert!(fmu.extracted_dir().starts_with(&parent));
}

#[test]
fn connections_resolve_names_and_units() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = Fmu::load(gain_fmu(dir.path())).unwrap();
    let md = fmu.description();

    let u = connections::find_variable(md, "u", &[Causality::Input]).unwrap();
    assert_eq!(u.value_reference, 0);

    let e = connections::find_variable(md, "stpes", &[Causality::Output]).unwrap_err();
    match &e {
        ConnectionError::UnknownVariable { close_matches, .. } => {
            assert_eq!(close_matches.first().map(String::as_str), Some("steps"))
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("did you mean \"steps\""), "{e}");
    let e = connections::find_variable(md, "resource", &[]).unwrap_err();
    assert!(e.to_string().contains("resource_value"), "{e}");

    let e = connections::find_variable(md, "k", &[Causality::Input]).unwrap_err();
    assert!(matches!(e, ConnectionError::WrongCausality { .. }), "{e}");
    let e =
        connections::find_typed(md, "steps", &[], hevsim_fmi_import::ScalarType::Real).unwrap_err();
    assert!(matches!(e, ConnectionError::WrongType { .. }), "{e}");

    // u [m/s] -> y [km/h], both from the FMU's UnitDefinitions
    let y = md.variable("y").unwrap();
    let s = connections::scale_between(md, u, md, y, None).unwrap();
    assert_eq!(s.source, ScaleSource::UnitDefinitions);
    assert!((s.apply(10.0) - 36.0).abs() < 1e-9);
    // k has no unit: identity, flagged
    let k = md.variable("k").unwrap();
    let s = connections::scale_to(UnitSpec::of(md, u), UnitSpec::of(md, k), None).unwrap();
    assert_eq!(s.source, ScaleSource::Unitless);
}
