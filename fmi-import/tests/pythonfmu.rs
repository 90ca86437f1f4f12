//! A pythonfmu FMU (Python embedded in the FMU's binary, which expects the host to provide libpython) loads
//! and runs without the user preloading libpython. Built on the fly when the python named by HEVSIM_PYTHON (else
//! python3) has the `pythonfmu` package (required).

use std::process::Command;

use hevsim_fmi_import::{Fmu, InstanceOptions, LogSink};

const SCRIPT: &str = r#"
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PyGain(Fmi2Slave):
    author = "hevsim tests"
    description = "y = 2 u"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = 2.0 * self.u
        return True
"#;

#[test]
fn pythonfmu_fmu_runs() {
    // `cargo xtask test` points HEVSIM_PYTHON at the project's environment, which has pythonfmu.
    let python = std::env::var("HEVSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let has = Command::new(&python)
        .args(["-c", "import pythonfmu"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        has,
        "{python} has no pythonfmu package: run through `cargo xtask test` or set HEVSIM_PYTHON"
    );
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("pygain.py");
    std::fs::write(&script, SCRIPT).unwrap();
    let out = Command::new(&python)
        .args(["-m", "pythonfmu", "build", "-f"])
        .arg(&script)
        .arg("-d")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pythonfmu build failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fmu = Fmu::load(dir.path().join("PyGain.fmu")).unwrap();
    assert!(
        fmu.library().libpython().is_some(),
        "libpython was preloaded"
    );
    let md = fmu.description();
    let u = md.variable("u").unwrap().value_reference;
    let y = md.variable("y").unwrap().value_reference;
    let mut inst = fmu
        .instantiate_with(
            "py",
            &InstanceOptions {
                sink: LogSink::StderrProblems,
                ..InstanceOptions::default()
            },
        )
        .unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.set_real(&[u], &[21.0]).unwrap();
    inst.do_step(0.0, 1.0).unwrap();
    assert_eq!(inst.get_real_value(y).unwrap(), 42.0);
    inst.terminate().unwrap();
}
