//! What a model implements to become an FMU: plain behaviour, no C, no state machine.

use crate::logger::Logger;
use crate::variables::ModelDescription;
use std::path::PathBuf;

/// What fmi2Instantiate was given, kept so fmi2Reset can rebuild the model from its start values.
#[derive(Clone, Debug)]
pub struct InstantiateContext {
    pub instance_name: String,
    /// `fmuResourceLocation` as the importer passed it.
    pub resource_location: Option<String>,
    /// The resources folder, when `fmuResourceLocation` is a `file:` URI.
    pub resources: Option<PathBuf>,
}

/// How a step failed: `Discard` leaves the instance usable from its last state (fmi2Discard), `Error` does not.
#[derive(Debug)]
pub enum StepError {
    Discard(String),
    Error(String),
}

/// A model behind the export layer. The layer has already checked the state machine, the value reference, its type,
/// whether it may be set now, and (for Real values) that the value is finite and inside the table's [min, max];
/// a model only rejects what needs its own knowledge.
pub trait Model: Sized + Send + 'static {
    fn description() -> &'static ModelDescription;

    /// Builds the model with every variable at its start value. Called by fmi2Instantiate and fmi2Reset.
    fn instantiate(ctx: &InstantiateContext, log: &Logger) -> Result<Self, String>;

    fn get_real(&self, vr: u32) -> f64;

    /// A value the model would refuse (the table's checks passed already). Called for every value of an
    /// fmi2Set* call before any is applied, so that a refused call changes nothing; `set_*` must then accept it.
    fn check_real(&self, _vr: u32, _value: f64) -> Result<(), String> {
        Ok(())
    }
    fn check_integer(&self, _vr: u32, _value: i32) -> Result<(), String> {
        Ok(())
    }
    fn check_boolean(&self, _vr: u32, _value: bool) -> Result<(), String> {
        Ok(())
    }
    fn check_string(&self, _vr: u32, _value: &str) -> Result<(), String> {
        Ok(())
    }

    fn set_real(&mut self, vr: u32, value: f64) -> Result<(), String>;
    fn get_integer(&self, _vr: u32) -> i32 {
        0
    }
    fn set_integer(&mut self, vr: u32, _value: i32) -> Result<(), String> {
        Err(format!("Integer value reference {vr} cannot be set"))
    }
    fn get_boolean(&self, _vr: u32) -> bool {
        false
    }
    fn set_boolean(&mut self, vr: u32, _value: bool) -> Result<(), String> {
        Err(format!("Boolean value reference {vr} cannot be set"))
    }
    fn get_string(&self, _vr: u32) -> String {
        String::new()
    }
    fn set_string(&mut self, vr: u32, _value: &str) -> Result<(), String> {
        Err(format!("String value reference {vr} cannot be set"))
    }

    /// Whether `vr` accepts an input derivative of this `order` (canInterpolateInputs). Checked for every value
    /// of an fmi2SetRealInputDerivatives call before any is applied.
    fn accepts_input_derivative(&self, vr: u32, order: i32) -> Result<(), String> {
        Err(format!(
            "input derivatives are not supported (value reference {vr}, order {order})"
        ))
    }

    /// `order`-th time derivative of a Real input over the coming step; only called after
    /// [`Model::accepts_input_derivative`] agreed.
    fn set_real_input_derivative(&mut self, _vr: u32, _order: i32, _value: f64) {}

    /// Leaves initialisation: the parameters are final; compute the initial outputs.
    fn exit_initialization(&mut self, start_time: f64, log: &Logger) -> Result<(), String>;

    /// Advances from `t` to `t + h`.
    fn do_step(&mut self, t: f64, h: f64, log: &Logger) -> Result<(), StepError>;

    fn terminate(&mut self, _log: &Logger) -> Result<(), String> {
        Ok(())
    }

    /// The complete dynamic state as bytes (fmi2GetFMUstate and serialisation); `Err` if not supported.
    fn save_state(&self) -> Result<Vec<u8>, String> {
        Err("this FMU does not support fmi2GetFMUstate".into())
    }
    fn restore_state(&mut self, _bytes: &[u8]) -> Result<(), String> {
        Err("this FMU does not support fmi2SetFMUstate".into())
    }
}
