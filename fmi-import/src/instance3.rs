//! The FMI 3.0 side of [`FmuInstance`]: the same methods, through the fmi3 functions.
//!
//! The instance is made with `fmi3InstantiateCoSimulation` without event mode and without early return, so after
//! `fmi3ExitInitializationMode` it is in Step Mode directly (the standard's state machine; `fmi3EnterStepMode` is
//! only for instances that use event mode, see [`FmuInstance::enter_step_mode`]). FMI 2.0's
//! `fmi2SetupExperiment` has no FMI 3.0 function: its tolerance, start and stop times are kept and passed to
//! `fmi3EnterInitializationMode`. An input's derivative is an input variable in FMI 3.0 (`derivative="vr"`), so
//! [`FmuInstance::set_real_input_derivatives`] of order 1 sets that variable.

use std::collections::VecDeque;
use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};

use super::*;
use crate::library::Fmi3Api;
use crate::model_description::Causality;
use hevsim_fmi3_types::{fmi3Boolean, fmi3InstanceEnvironment, fmi3Status, fmi3String};

/// The FMI 3.0 log callback: the message is already formatted (no varargs in FMI 3.0). Never unwinds into C.
unsafe extern "C" fn log3(
    env: fmi3InstanceEnvironment,
    status: fmi3Status,
    category: fmi3String,
    message: fmi3String,
) {
    let len = if message.is_null() {
        0
    } else {
        CStr::from_ptr(message).to_bytes().len()
    };
    log_sink(env, std::ptr::null(), status, category, message, len);
}

/// (input vr, vr of the input that is its derivative) of every FMI 3.0 input derivative.
fn input_derivatives(md: &ParsedModelDescription) -> Vec<(u32, u32)> {
    md.model_variables
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .filter_map(|d| {
            let of = md.variable_by_index(d.derivative?)?;
            (of.causality == Causality::Input).then_some((of.value_reference, d.value_reference))
        })
        .collect()
}

impl FmuInstance {
    pub(super) fn new3(
        fmu: Arc<FmuInner>,
        api: Fmi3Api,
        name: &str,
        opts: &InstanceOptions,
    ) -> Result<FmuInstance, FmiError> {
        const F: &str = "fmi3InstantiateCoSimulation";
        let model = fmu.description.co_simulation.model_identifier.clone();
        let fail = |detail: String, messages: Vec<LogMessage>| FmiError {
            model: model.clone(),
            instance: name.to_string(),
            function: F,
            status: None,
            detail: Some(detail),
            messages,
        };
        let cs = &fmu.description.co_simulation;
        if cs.can_be_instantiated_only_once_per_process
            && fmu.live_instances.load(Ordering::SeqCst) > 0
        {
            return Err(fail(
                "the FMU declares canBeInstantiatedOnlyOncePerProcess and an instance of this loaded copy is \
                 alive; load the .fmu again (Fmu::load) for a separate copy"
                    .into(),
                vec![],
            ));
        }
        let cname = CString::new(name)
            .map_err(|_| fail("the instance name contains a NUL character".into(), vec![]))?;
        let mut resources = fmu.archive.root().join("resources").display().to_string();
        resources.push('/');
        let resources = CString::new(resources)
            .map_err(|_| fail("the resources path contains a NUL character".into(), vec![]))?;
        let log = Box::into_raw(Box::new(LogEnv {
            sink: log_sink,
            state: LogState {
                instance: name.to_string(),
                sink: opts.sink.clone(),
                capacity: opts.history,
                ring: Mutex::new(VecDeque::with_capacity(opts.history.min(1024))),
                fmu: fmu.clone(),
            },
        }));
        // SAFETY: all pointers are valid C strings, alive for the call; `log` lives until the instance is freed.
        let instance = unsafe {
            (api.instantiate_co_simulation)(
                cname.as_ptr(),
                fmu.guid.as_ptr(),
                resources.as_ptr(),
                opts.visible as fmi3Boolean,
                opts.logging_on as fmi3Boolean,
                0, // eventModeUsed
                0, // earlyReturnAllowed
                std::ptr::null(),
                0,
                log as *mut c_void,
                Some(log3),
                None,
            )
        };
        if instance.is_null() {
            // SAFETY: the FMU returned no instance, so nothing refers to `log` any more.
            let messages = unsafe { (*log).state.last(QUOTED_MESSAGES) };
            unsafe { drop(Box::from_raw(log)) };
            return Err(fail(
                format!(
                    "it returned NULL: the FMU refused to instantiate (instantiationToken {:?} from \
                     modelDescription.xml; a token mismatch between modelDescription.xml and the binary, or a \
                     missing resource, is the usual cause)",
                    fmu.description.guid
                ),
                messages,
            ));
        }
        fmu.live_instances.fetch_add(1, Ordering::SeqCst);
        let der_inputs = input_derivatives(&fmu.description);
        let mut inst = FmuInstance {
            component: instance,
            phase: Cell::new(Phase::Instantiated),
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            states: Vec::new(),
            log,
            callbacks: std::ptr::null_mut(),
            _name: cname,
            fmu,
            v3: Some(api),
            experiment: Cell::new((None, 0.0, None)),
            der_inputs,
        };
        if !opts.debug_categories.is_empty() {
            let cats: Vec<&str> = opts.debug_categories.iter().map(String::as_str).collect();
            inst.set_debug_logging(true, &cats)?;
        }
        Ok(inst)
    }

    pub(super) fn set_debug_logging3(
        &mut self,
        a: &Fmi3Api,
        on: bool,
        categories: &[&str],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi3SetDebugLogging";
        self.alive(F)?;
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c))
            .collect::<Result<_, _>>()
            .map_err(|_| self.error(F, None, Some("a category contains a NUL character".into())))?;
        let ptrs: Vec<*const c_char> = owned.iter().map(|c| c.as_ptr()).collect();
        let raw = unsafe {
            (a.set_debug_logging)(self.component, on as fmi3Boolean, ptrs.len(), ptrs.as_ptr())
        };
        self.check(F, raw)
    }

    pub(super) fn enter_initialization_mode3(&mut self, a: &Fmi3Api) -> Result<(), FmiError> {
        const F: &str = "fmi3EnterInitializationMode";
        self.alive(F)?;
        let (tol, start, stop) = self.experiment.get();
        let raw = unsafe {
            (a.enter_initialization_mode)(
                self.component,
                tol.is_some() as fmi3Boolean,
                tol.unwrap_or(0.0),
                start,
                stop.is_some() as fmi3Boolean,
                stop.unwrap_or(0.0),
            )
        };
        self.check(F, raw)?;
        self.phase.set(Phase::InitializationMode);
        Ok(())
    }

    pub(super) fn exit_initialization_mode3(&mut self, a: &Fmi3Api) -> Result<(), FmiError> {
        const F: &str = "fmi3ExitInitializationMode";
        self.alive(F)?;
        let raw = unsafe { (a.exit_initialization_mode)(self.component) };
        self.check(F, raw)?;
        self.phase.set(Phase::StepMode);
        Ok(())
    }

    pub(super) fn do_step3(
        &mut self,
        a: &Fmi3Api,
        t: f64,
        h: f64,
        no_set_prior: bool,
    ) -> Result<(), FmiError> {
        const F: &str = "fmi3DoStep";
        self.alive(F)?;
        let (mut event, mut terminate, mut early) = (0, 0, 0);
        let mut last = t;
        let raw = unsafe {
            (a.do_step)(
                self.component,
                t,
                h,
                no_set_prior as fmi3Boolean,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        self.check(F, raw)?;
        if terminate != 0 {
            return Err(self.error(
                F,
                None,
                Some(format!(
                    "the FMU asked to terminate the simulation (terminateSimulation) at t = {last}"
                )),
            ));
        }
        if early != 0 {
            return Err(self.error(
                F,
                None,
                Some(format!(
                    "the FMU returned early at t = {last} although early return was not allowed"
                )),
            ));
        }
        Ok(())
    }

    pub(super) fn simple3(
        &mut self,
        f: &'static str,
        call: unsafe extern "C" fn(*mut c_void) -> fmi3Status,
        next: Option<Phase>,
    ) -> Result<(), FmiError> {
        self.alive(f)?;
        let raw = unsafe { call(self.component) };
        self.check(f, raw)?;
        if let Some(p) = next {
            self.phase.set(p);
        }
        Ok(())
    }

    pub(super) fn get_boolean3(
        &self,
        a: &Fmi3Api,
        vrs: &[u32],
        values: &mut [bool],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi3GetBoolean";
        let mut buf = [0 as fmi3Boolean; 64];
        for (vr, out) in vrs.chunks(64).zip(values.chunks_mut(64)) {
            let raw = unsafe {
                (a.get_boolean)(
                    self.component,
                    vr.as_ptr(),
                    vr.len(),
                    buf.as_mut_ptr(),
                    vr.len(),
                )
            };
            self.check(F, raw)?;
            for (o, b) in out.iter_mut().zip(&buf) {
                *o = *b != 0;
            }
        }
        Ok(())
    }

    pub(super) fn set_boolean3(
        &mut self,
        a: &Fmi3Api,
        vrs: &[u32],
        values: &[bool],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi3SetBoolean";
        let mut buf = [0 as fmi3Boolean; 64];
        for (vr, vals) in vrs.chunks(64).zip(values.chunks(64)) {
            for (b, v) in buf.iter_mut().zip(vals) {
                *b = *v as fmi3Boolean;
            }
            let raw = unsafe {
                (a.set_boolean)(
                    self.component,
                    vr.as_ptr(),
                    vr.len(),
                    buf.as_ptr(),
                    vr.len(),
                )
            };
            self.check(F, raw)?;
        }
        Ok(())
    }

    pub(super) fn get_string3(&self, a: &Fmi3Api, vrs: &[u32]) -> Result<Vec<String>, FmiError> {
        const F: &str = "fmi3GetString";
        let mut ptrs: Vec<fmi3String> = vec![std::ptr::null(); vrs.len()];
        let raw = unsafe {
            (a.get_string)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                ptrs.as_mut_ptr(),
                ptrs.len(),
            )
        };
        self.check(F, raw)?;
        Ok(ptrs.iter().map(|&p| unsafe { lossy(p) }).collect())
    }

    pub(super) fn set_string3(
        &mut self,
        a: &Fmi3Api,
        vrs: &[u32],
        values: &[&str],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi3SetString";
        let owned: Vec<CString> = values
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<_, _>>()
            .map_err(|_| self.error(F, None, Some("a value contains a NUL character".into())))?;
        let ptrs: Vec<fmi3String> = owned.iter().map(|c| c.as_ptr()).collect();
        let raw = unsafe {
            (a.set_string)(
                self.component,
                vrs.as_ptr(),
                vrs.len(),
                ptrs.as_ptr(),
                ptrs.len(),
            )
        };
        self.check(F, raw)
    }

    /// Order-1 input derivatives as the FMI 3.0 derivative inputs.
    pub(super) fn set_input_derivatives3(
        &mut self,
        a: &Fmi3Api,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), FmiError> {
        const F: &str = "fmi3SetFloat64";
        for ((&vr, &order), &x) in vrs.iter().zip(orders).zip(values) {
            let der = self
                .der_inputs
                .iter()
                .find(|(of, _)| *of == vr)
                .map(|&(_, d)| d);
            let (Some(der), 1) = (der, order) else {
                return Err(self.error(
                    F,
                    None,
                    Some(format!(
                        "not called: the FMU has no input that is the derivative of order {order} of value \
                         reference {vr} (FMI 3.0 input derivatives are inputs declared with derivative=)"
                    )),
                ));
            };
            let raw = unsafe { (a.set_float64)(self.component, &der, 1, &x, 1) };
            self.check(F, raw)?;
        }
        Ok(())
    }

    /// An FMI 2.0 function with no FMI 3.0 counterpart this importer drives.
    #[cold]
    pub(super) fn unsupported3(&self, function: &'static str) -> FmiError {
        self.error(
            function,
            None,
            Some("not called: this importer does not drive this function for FMI 3.0 FMUs".into()),
        )
    }
}
