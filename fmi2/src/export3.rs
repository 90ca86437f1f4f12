//! [`export_fmu3!`]: the exported `fmi3*` C symbols of an FMU, each a one-line call into [`crate::fmi3::entry`].

/// Exports every FMI 3.0 function for one [`crate::fmi3::Fmi3`] model, beside the FMI 2.0 ones of
/// [`crate::export_fmu!`] (the names do not clash, so one binary serves both standards). Use once per cdylib:
/// `hevsim_fmi2::export_fmu3!(MyModel);`. Importers such as fmpy resolve every function of the standard, so the
/// Model Exchange and Scheduled Execution ones are exported too and refuse with fmi3Error (and a null instance).
#[macro_export]
macro_rules! export_fmu3 {
    ($model:ty) => {
        const _: () = {
            use $crate::fmi3::entry as e;
            use $crate::fmi3::ffi::*;
            type M = $model;

            #[no_mangle]
            pub extern "C" fn fmi3GetVersion() -> *const std::os::raw::c_char {
                FMI3_VERSION.as_ptr() as *const std::os::raw::c_char
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: fmi3Instance,
                on: fmi3Boolean,
                n: usize,
                cats: *const fmi3String,
            ) -> fmi3Status {
                e::set_debug_logging::<M>(c, on, n, cats)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateModelExchange(
                _name: fmi3String,
                _token: fmi3String,
                _resources: fmi3String,
                _visible: fmi3Boolean,
                _logging_on: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                e::refuse_interface(env, log, "fmi3InstantiateModelExchange", "Model Exchange")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                resources: fmi3String,
                visible: fmi3Boolean,
                logging_on: fmi3Boolean,
                event_mode_used: fmi3Boolean,
                early_return_allowed: fmi3Boolean,
                required: *const fmi3ValueReference,
                n_required: usize,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                update: fmi3IntermediateUpdateCallback,
            ) -> fmi3Instance {
                e::instantiate_co_simulation::<M>(
                    name,
                    token,
                    resources,
                    visible,
                    logging_on,
                    event_mode_used,
                    early_return_allowed,
                    required,
                    n_required,
                    env,
                    log,
                    update,
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
                _name: fmi3String,
                _token: fmi3String,
                _resources: fmi3String,
                _visible: fmi3Boolean,
                _logging_on: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                _clock: fmi3ClockUpdateCallback,
                _lock: fmi3LockPreemptionCallback,
                _unlock: fmi3UnlockPreemptionCallback,
            ) -> fmi3Instance {
                e::refuse_interface(env, log, "fmi3InstantiateScheduledExecution", "Scheduled Execution")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                e::free_instance::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                tol_defined: fmi3Boolean,
                tol: fmi3Float64,
                start: fmi3Float64,
                stop_defined: fmi3Boolean,
                stop: fmi3Float64,
            ) -> fmi3Status {
                e::enter_initialization_mode::<M>(c, tol_defined, tol, start, stop_defined, stop)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                e::exit_initialization_mode::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterEventMode(c: fmi3Instance) -> fmi3Status {
                e::no_event_mode::<M>(c, "fmi3EnterEventMode")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                e::terminate::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                e::reset::<M>(c)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Float32,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetFloat32", "Float32", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Float32,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetFloat32", "Float32", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3Float64,
                nv: usize,
            ) -> fmi3Status {
                e::get_float64::<M>(c, vr, n, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3Float64,
                nv: usize,
            ) -> fmi3Status {
                e::set_float64::<M>(c, vr, n, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt8(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Int8,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetInt8", "Int8", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt8(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Int8,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetInt8", "Int8", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt8(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3UInt8,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetUInt8", "UInt8", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt8(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3UInt8,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetUInt8", "UInt8", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt16(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Int16,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetInt16", "Int16", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt16(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Int16,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetInt16", "Int16", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt16(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3UInt16,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetUInt16", "UInt16", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt16(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3UInt16,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetUInt16", "UInt16", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3Int32,
                nv: usize,
            ) -> fmi3Status {
                e::get_int32::<M>(c, vr, n, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3Int32,
                nv: usize,
            ) -> fmi3Status {
                e::set_int32::<M>(c, vr, n, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3UInt32,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetUInt32", "UInt32", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3UInt32,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetUInt32", "UInt32", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Int64,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetInt64", "Int64", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Int64,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetInt64", "Int64", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetUInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3UInt64,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetUInt64", "UInt64", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetUInt64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3UInt64,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetUInt64", "UInt64", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3Boolean,
                nv: usize,
            ) -> fmi3Status {
                e::get_boolean::<M>(c, vr, n, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3Boolean,
                nv: usize,
            ) -> fmi3Status {
                e::set_boolean::<M>(c, vr, n, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetString(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *mut fmi3String,
                nv: usize,
            ) -> fmi3Status {
                e::get_string::<M>(c, vr, n, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetString(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                v: *const fmi3String,
                nv: usize,
            ) -> fmi3Status {
                e::set_string::<M>(c, vr, n, v, nv)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetBinary(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _sizes: *mut usize,
                _v: *mut fmi3Binary,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetBinary", "Binary", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetBinary(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _sizes: *const usize,
                _v: *const fmi3Binary,
                _nv: usize,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetBinary", "Binary", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetClock(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *mut fmi3Clock,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3GetClock", "Clock", vr, n, e::GET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetClock(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                n: usize,
                _v: *const fmi3Clock,
            ) -> fmi3Status {
                e::no_such_type::<M>(c, "fmi3SetClock", "Clock", vr, n, e::SET_STATES)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
                c: fmi3Instance,
                _vr: fmi3ValueReference,
                _n: *mut usize,
            ) -> fmi3Status {
                e::not_provided::<M>(
                    c,
                    "fmi3GetNumberOfVariableDependencies",
                    "providesPerElementDependencies = false; the dependencies are in ModelStructure",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetVariableDependencies(
                c: fmi3Instance,
                _dependent: fmi3ValueReference,
                _ei_dependent: *mut usize,
                _independents: *mut fmi3ValueReference,
                _ei_independents: *mut usize,
                _kinds: *mut fmi3DependencyKind,
                _n: usize,
            ) -> fmi3Status {
                e::not_provided::<M>(
                    c,
                    "fmi3GetVariableDependencies",
                    "providesPerElementDependencies = false; the dependencies are in ModelStructure",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
                e::get_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetFMUState(c: fmi3Instance, s: fmi3FMUState) -> fmi3Status {
                e::set_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3FreeFMUState(c: fmi3Instance, s: *mut fmi3FMUState) -> fmi3Status {
                e::free_fmu_state::<M>(c, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: fmi3Instance,
                s: fmi3FMUState,
                size: *mut usize,
            ) -> fmi3Status {
                e::serialized_fmu_state_size::<M>(c, s, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: fmi3Instance,
                s: fmi3FMUState,
                bytes: *mut fmi3Byte,
                size: usize,
            ) -> fmi3Status {
                e::serialize_fmu_state::<M>(c, s, bytes, size)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                bytes: *const fmi3Byte,
                size: usize,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                e::deserialize_fmu_state::<M>(c, bytes, size, s)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
                c: fmi3Instance,
                _unknowns: *const fmi3ValueReference,
                _n_unknowns: usize,
                _knowns: *const fmi3ValueReference,
                _n_knowns: usize,
                _seed: *const fmi3Float64,
                _n_seed: usize,
                _sensitivity: *mut fmi3Float64,
                _n_sensitivity: usize,
            ) -> fmi3Status {
                e::not_provided::<M>(
                    c,
                    "fmi3GetDirectionalDerivative",
                    "providesDirectionalDerivatives = false",
                )
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetAdjointDerivative(
                c: fmi3Instance,
                _unknowns: *const fmi3ValueReference,
                _n_unknowns: usize,
                _knowns: *const fmi3ValueReference,
                _n_knowns: usize,
                _seed: *const fmi3Float64,
                _n_seed: usize,
                _sensitivity: *mut fmi3Float64,
                _n_sensitivity: usize,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives = false")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterConfigurationMode(c: fmi3Instance) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3EnterConfigurationMode", "there are no structural parameters")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ExitConfigurationMode(c: fmi3Instance) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3ExitConfigurationMode", "there are no structural parameters")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalDecimal(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _intervals: *mut fmi3Float64,
                _q: *mut fmi3IntervalQualifier,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetIntervalDecimal", "there are no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetIntervalFraction(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _counters: *mut fmi3UInt64,
                _res: *mut fmi3UInt64,
                _q: *mut fmi3IntervalQualifier,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetIntervalFraction", "there are no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftDecimal(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _shifts: *mut fmi3Float64,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetShiftDecimal", "there are no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetShiftFraction(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _counters: *mut fmi3UInt64,
                _res: *mut fmi3UInt64,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetShiftFraction", "there are no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalDecimal(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _intervals: *const fmi3Float64,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3SetIntervalDecimal", "there are no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetIntervalFraction(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _counters: *const fmi3UInt64,
                _res: *const fmi3UInt64,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3SetIntervalFraction", "there are no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftDecimal(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _shifts: *const fmi3Float64,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3SetShiftDecimal", "there are no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetShiftFraction(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                _n: usize,
                _counters: *const fmi3UInt64,
                _res: *const fmi3UInt64,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3SetShiftFraction", "there are no clocks")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(c: fmi3Instance) -> fmi3Status {
                e::no_event_mode::<M>(c, "fmi3EvaluateDiscreteStates")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
                c: fmi3Instance,
                _discrete_states_need_update: *mut fmi3Boolean,
                _terminate: *mut fmi3Boolean,
                _nominals_changed: *mut fmi3Boolean,
                _values_changed: *mut fmi3Boolean,
                _next_event_time_defined: *mut fmi3Boolean,
                _next_event_time: *mut fmi3Float64,
            ) -> fmi3Status {
                e::no_event_mode::<M>(c, "fmi3UpdateDiscreteStates")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(c: fmi3Instance) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3EnterContinuousTimeMode", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
                c: fmi3Instance,
                _no_set: fmi3Boolean,
                _enter: *mut fmi3Boolean,
                _term: *mut fmi3Boolean,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3CompletedIntegratorStep", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetTime(c: fmi3Instance, _t: fmi3Float64) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3SetTime", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3SetContinuousStates(
                c: fmi3Instance,
                _x: *const fmi3Float64,
                _n: usize,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3SetContinuousStates", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
                c: fmi3Instance,
                _x: *mut fmi3Float64,
                _n: usize,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetContinuousStateDerivatives", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetEventIndicators(
                c: fmi3Instance,
                _x: *mut fmi3Float64,
                _n: usize,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetEventIndicators", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetContinuousStates(
                c: fmi3Instance,
                _x: *mut fmi3Float64,
                _n: usize,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetContinuousStates", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
                c: fmi3Instance,
                _x: *mut fmi3Float64,
                _n: usize,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetNominalsOfContinuousStates", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
                c: fmi3Instance,
                _n: *mut usize,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetNumberOfEventIndicators", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
                c: fmi3Instance,
                _n: *mut usize,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3GetNumberOfContinuousStates", "this FMU is Co-Simulation only")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3EnterStepMode(c: fmi3Instance) -> fmi3Status {
                e::no_event_mode::<M>(c, "fmi3EnterStepMode")
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3GetOutputDerivatives(
                c: fmi3Instance,
                _vr: *const fmi3ValueReference,
                n: usize,
                _orders: *const fmi3Int32,
                _v: *mut fmi3Float64,
                _nv: usize,
            ) -> fmi3Status {
                e::get_output_derivatives::<M>(c, n)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                t: fmi3Float64,
                h: fmi3Float64,
                no_prior: fmi3Boolean,
                event: *mut fmi3Boolean,
                terminate: *mut fmi3Boolean,
                early: *mut fmi3Boolean,
                last: *mut fmi3Float64,
            ) -> fmi3Status {
                e::do_step::<M>(c, t, h, no_prior, event, terminate, early, last)
            }
            #[no_mangle]
            pub unsafe extern "C" fn fmi3ActivateModelPartition(
                c: fmi3Instance,
                _clock: fmi3ValueReference,
                _t: fmi3Float64,
            ) -> fmi3Status {
                e::not_provided::<M>(c, "fmi3ActivateModelPartition", "this FMU is Co-Simulation only")
            }

            // Each exported function has exactly the type fmi3FunctionTypes.h gives it (the importer uses the same).
            const _: fmi3GetVersionTYPE = fmi3GetVersion;
            const _: fmi3SetDebugLoggingTYPE = fmi3SetDebugLogging;
            const _: fmi3InstantiateModelExchangeTYPE = fmi3InstantiateModelExchange;
            const _: fmi3InstantiateCoSimulationTYPE = fmi3InstantiateCoSimulation;
            const _: fmi3InstantiateScheduledExecutionTYPE = fmi3InstantiateScheduledExecution;
            const _: fmi3FreeInstanceTYPE = fmi3FreeInstance;
            const _: fmi3EnterInitializationModeTYPE = fmi3EnterInitializationMode;
            const _: fmi3ExitInitializationModeTYPE = fmi3ExitInitializationMode;
            const _: fmi3EnterEventModeTYPE = fmi3EnterEventMode;
            const _: fmi3TerminateTYPE = fmi3Terminate;
            const _: fmi3ResetTYPE = fmi3Reset;
            const _: fmi3GetFloat32TYPE = fmi3GetFloat32;
            const _: fmi3SetFloat32TYPE = fmi3SetFloat32;
            const _: fmi3GetFloat64TYPE = fmi3GetFloat64;
            const _: fmi3SetFloat64TYPE = fmi3SetFloat64;
            const _: fmi3GetInt8TYPE = fmi3GetInt8;
            const _: fmi3SetInt8TYPE = fmi3SetInt8;
            const _: fmi3GetUInt8TYPE = fmi3GetUInt8;
            const _: fmi3SetUInt8TYPE = fmi3SetUInt8;
            const _: fmi3GetInt16TYPE = fmi3GetInt16;
            const _: fmi3SetInt16TYPE = fmi3SetInt16;
            const _: fmi3GetUInt16TYPE = fmi3GetUInt16;
            const _: fmi3SetUInt16TYPE = fmi3SetUInt16;
            const _: fmi3GetInt32TYPE = fmi3GetInt32;
            const _: fmi3SetInt32TYPE = fmi3SetInt32;
            const _: fmi3GetUInt32TYPE = fmi3GetUInt32;
            const _: fmi3SetUInt32TYPE = fmi3SetUInt32;
            const _: fmi3GetInt64TYPE = fmi3GetInt64;
            const _: fmi3SetInt64TYPE = fmi3SetInt64;
            const _: fmi3GetUInt64TYPE = fmi3GetUInt64;
            const _: fmi3SetUInt64TYPE = fmi3SetUInt64;
            const _: fmi3GetBooleanTYPE = fmi3GetBoolean;
            const _: fmi3SetBooleanTYPE = fmi3SetBoolean;
            const _: fmi3GetStringTYPE = fmi3GetString;
            const _: fmi3SetStringTYPE = fmi3SetString;
            const _: fmi3GetBinaryTYPE = fmi3GetBinary;
            const _: fmi3SetBinaryTYPE = fmi3SetBinary;
            const _: fmi3GetClockTYPE = fmi3GetClock;
            const _: fmi3SetClockTYPE = fmi3SetClock;
            const _: fmi3GetNumberOfVariableDependenciesTYPE = fmi3GetNumberOfVariableDependencies;
            const _: fmi3GetVariableDependenciesTYPE = fmi3GetVariableDependencies;
            const _: fmi3GetFMUStateTYPE = fmi3GetFMUState;
            const _: fmi3SetFMUStateTYPE = fmi3SetFMUState;
            const _: fmi3FreeFMUStateTYPE = fmi3FreeFMUState;
            const _: fmi3SerializedFMUStateSizeTYPE = fmi3SerializedFMUStateSize;
            const _: fmi3SerializeFMUStateTYPE = fmi3SerializeFMUState;
            const _: fmi3DeserializeFMUStateTYPE = fmi3DeserializeFMUState;
            const _: fmi3GetDirectionalDerivativeTYPE = fmi3GetDirectionalDerivative;
            const _: fmi3GetAdjointDerivativeTYPE = fmi3GetAdjointDerivative;
            const _: fmi3EnterConfigurationModeTYPE = fmi3EnterConfigurationMode;
            const _: fmi3ExitConfigurationModeTYPE = fmi3ExitConfigurationMode;
            const _: fmi3GetIntervalDecimalTYPE = fmi3GetIntervalDecimal;
            const _: fmi3GetIntervalFractionTYPE = fmi3GetIntervalFraction;
            const _: fmi3GetShiftDecimalTYPE = fmi3GetShiftDecimal;
            const _: fmi3GetShiftFractionTYPE = fmi3GetShiftFraction;
            const _: fmi3SetIntervalDecimalTYPE = fmi3SetIntervalDecimal;
            const _: fmi3SetIntervalFractionTYPE = fmi3SetIntervalFraction;
            const _: fmi3SetShiftDecimalTYPE = fmi3SetShiftDecimal;
            const _: fmi3SetShiftFractionTYPE = fmi3SetShiftFraction;
            const _: fmi3EvaluateDiscreteStatesTYPE = fmi3EvaluateDiscreteStates;
            const _: fmi3UpdateDiscreteStatesTYPE = fmi3UpdateDiscreteStates;
            const _: fmi3EnterContinuousTimeModeTYPE = fmi3EnterContinuousTimeMode;
            const _: fmi3CompletedIntegratorStepTYPE = fmi3CompletedIntegratorStep;
            const _: fmi3SetTimeTYPE = fmi3SetTime;
            const _: fmi3SetContinuousStatesTYPE = fmi3SetContinuousStates;
            const _: fmi3GetContinuousStateDerivativesTYPE = fmi3GetContinuousStateDerivatives;
            const _: fmi3GetEventIndicatorsTYPE = fmi3GetEventIndicators;
            const _: fmi3GetContinuousStatesTYPE = fmi3GetContinuousStates;
            const _: fmi3GetNominalsOfContinuousStatesTYPE = fmi3GetNominalsOfContinuousStates;
            const _: fmi3GetNumberOfEventIndicatorsTYPE = fmi3GetNumberOfEventIndicators;
            const _: fmi3GetNumberOfContinuousStatesTYPE = fmi3GetNumberOfContinuousStates;
            const _: fmi3EnterStepModeTYPE = fmi3EnterStepMode;
            const _: fmi3GetOutputDerivativesTYPE = fmi3GetOutputDerivatives;
            const _: fmi3DoStepTYPE = fmi3DoStep;
            const _: fmi3ActivateModelPartitionTYPE = fmi3ActivateModelPartition;
        };
    };
}
