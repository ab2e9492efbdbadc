//! [`Component`]: one `fmi2Component` of Co-Simulation with the callbacks
//! and log buffer it was given, its FMI calls made safe, and
//! `fmi2FreeInstance` on drop.

use std::ffi::{c_int, c_void, CString};
use std::pin::Pin;
use std::ptr::NonNull;
use std::sync::Arc;

use super::api::Api;
use super::logging::{dhn_fmi_logger, format_record, LogSink};
use super::text;
use super::types::{
    fmi2Boolean, fmi2Component, fmi2String, CallbackFunctions, RawStatus, FMI2_CO_SIMULATION,
};

/// What [`Component::instantiate`] passes besides the library.
#[derive(Debug, Clone, Copy)]
pub(crate) struct InstantiateArgs<'a> {
    pub instance_name: &'a str,
    pub guid: &'a str,
    pub resource_uri: &'a str,
    pub visible: bool,
    pub logging_on: bool,
}

/// One `fmi2Component` of Co-Simulation, with the callbacks and the log
/// buffer it was given; `fmi2FreeInstance` on drop.
pub(crate) struct Component {
    handle: NonNull<c_void>,
    // Dropped after `handle` is freed (in `Drop::drop`), in this order.
    log: Pin<Box<LogSink>>,
    _callbacks: Box<CallbackFunctions>,
    _strings: [CString; 3],
    api: Arc<Api>,
}

impl std::fmt::Debug for Component {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Component")
            .field("handle", &self.handle)
            .field("api", &self.api)
            .finish_non_exhaustive()
    }
}

fn c_string(what: &str, s: &str) -> Result<CString, String> {
    CString::new(s).map_err(|_| format!("the {what} {s:?} contains a NUL character"))
}

fn to_fmi2_boolean(b: bool) -> fmi2Boolean {
    c_int::from(b)
}

impl Component {
    /// `fmi2Instantiate` for Co-Simulation. On failure, the FMU's log (or
    /// why the arguments could not be passed).
    pub fn instantiate(api: Arc<Api>, args: InstantiateArgs<'_>) -> Result<Self, Vec<String>> {
        let strings = [
            c_string("instance name", args.instance_name).map_err(|e| vec![e])?,
            c_string("GUID", args.guid).map_err(|e| vec![e])?,
            c_string("resource location", args.resource_uri).map_err(|e| vec![e])?,
        ];
        let log = LogSink::new();
        let env: *const LogSink = &*log;
        let callbacks = Box::new(CallbackFunctions {
            logger: Some(dhn_fmi_logger),
            allocate_memory: Some(libc::calloc),
            free_memory: Some(libc::free),
            step_finished: None,
            component_environment: env.cast_mut().cast(),
        });
        // SAFETY: every pointer is valid for the call and beyond: the
        // strings, the callbacks and the log sink are owned by the returned
        // Component and outlive fmi2FreeInstance (an FMU may keep the
        // callbacks pointer). The callbacks have the C signatures of
        // fmi2FunctionTypes.h; the logger is the C shim.
        let handle = unsafe {
            (api.instantiate)(
                strings[0].as_ptr(),
                FMI2_CO_SIMULATION,
                strings[1].as_ptr(),
                strings[2].as_ptr(),
                &*callbacks,
                to_fmi2_boolean(args.visible),
                to_fmi2_boolean(args.logging_on),
            )
        };
        match NonNull::new(handle) {
            Some(handle) => Ok(Self {
                handle,
                log,
                _callbacks: callbacks,
                _strings: strings,
                api,
            }),
            None => Err(log
                .drain_from(0)
                .into_iter()
                .map(|r| format_record(&r))
                .collect()),
        }
    }

    /// The messages the FMU logged.
    pub fn log(&self) -> &LogSink {
        &self.log
    }

    /// The library.
    pub fn api(&self) -> &Api {
        &self.api
    }

    fn c(&self) -> fmi2Component {
        self.handle.as_ptr()
    }

    /// `fmi2SetDebugLogging`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[CString]) -> RawStatus {
        let pointers: Vec<fmi2String> = categories.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: a live component; `pointers` holds `len` valid C strings
        // that outlive the call.
        unsafe {
            (self.api.set_debug_logging)(
                self.c(),
                to_fmi2_boolean(on),
                pointers.len(),
                pointers.as_ptr(),
            )
        }
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_s: f64,
        stop_s: Option<f64>,
    ) -> RawStatus {
        // SAFETY: a live component; plain values.
        unsafe {
            (self.api.setup_experiment)(
                self.c(),
                to_fmi2_boolean(tolerance.is_some()),
                tolerance.unwrap_or(0.0),
                start_s,
                to_fmi2_boolean(stop_s.is_some()),
                stop_s.unwrap_or(0.0),
            )
        }
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> RawStatus {
        // SAFETY: a live component.
        unsafe { (self.api.enter_initialization_mode)(self.c()) }
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> RawStatus {
        // SAFETY: a live component.
        unsafe { (self.api.exit_initialization_mode)(self.c()) }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> RawStatus {
        // SAFETY: a live component.
        unsafe { (self.api.terminate)(self.c()) }
    }

    /// `fmi2Reset`.
    pub fn reset(&mut self) -> RawStatus {
        // SAFETY: a live component.
        unsafe { (self.api.reset)(self.c()) }
    }

    /// `fmi2DoStep`.
    pub fn do_step(&mut self, t_s: f64, h_s: f64, no_set_state_prior: bool) -> RawStatus {
        // SAFETY: a live component; plain values.
        unsafe { (self.api.do_step)(self.c(), t_s, h_s, to_fmi2_boolean(no_set_state_prior)) }
    }

    /// `fmi2GetRealStatus(kind)`: the status and the value, or `None` if
    /// the library lacks the function.
    pub fn get_real_status(&mut self, kind: c_int) -> Option<(RawStatus, f64)> {
        let f = self.api.get_real_status?;
        let mut value = 0.0;
        // SAFETY: a live component; `value` is a valid out-pointer for the
        // call.
        let status = unsafe { f(self.c(), kind, &mut value) };
        Some((status, value))
    }

    /// `fmi2GetBooleanStatus(kind)`: the status and the value, or `None`
    /// if the library lacks the function.
    pub fn get_boolean_status(&mut self, kind: c_int) -> Option<(RawStatus, bool)> {
        let f = self.api.get_boolean_status?;
        let mut value: fmi2Boolean = 0;
        // SAFETY: a live component; `value` is a valid out-pointer for the
        // call.
        let status = unsafe { f(self.c(), kind, &mut value) };
        Some((status, value != 0))
    }

    /// `fmi2GetReal` of the first `min(vrs.len(), values.len())` pairs.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> RawStatus {
        let n = vrs.len().min(values.len());
        // SAFETY: a live component; both buffers hold at least `n` elements.
        unsafe { (self.api.get_real)(self.c(), vrs.as_ptr(), n, values.as_mut_ptr()) }
    }

    /// `fmi2SetReal` of the first `min(vrs.len(), values.len())` pairs.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> RawStatus {
        let n = vrs.len().min(values.len());
        // SAFETY: a live component; both buffers hold at least `n` elements.
        unsafe { (self.api.set_real)(self.c(), vrs.as_ptr(), n, values.as_ptr()) }
    }

    /// `fmi2GetInteger` of the first `min(vrs.len(), values.len())` pairs.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> RawStatus {
        let n = vrs.len().min(values.len());
        // SAFETY: a live component; both buffers hold at least `n` elements.
        unsafe { (self.api.get_integer)(self.c(), vrs.as_ptr(), n, values.as_mut_ptr()) }
    }

    /// `fmi2SetInteger` of the first `min(vrs.len(), values.len())` pairs.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> RawStatus {
        let n = vrs.len().min(values.len());
        // SAFETY: a live component; both buffers hold at least `n` elements.
        unsafe { (self.api.set_integer)(self.c(), vrs.as_ptr(), n, values.as_ptr()) }
    }

    /// `fmi2GetBoolean` of the first `min(vrs.len(), values.len())` pairs.
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> RawStatus {
        let n = vrs.len().min(values.len());
        let mut raw: Vec<fmi2Boolean> = vec![0; n];
        // SAFETY: a live component; both buffers hold `n` elements.
        let status = unsafe { (self.api.get_boolean)(self.c(), vrs.as_ptr(), n, raw.as_mut_ptr()) };
        for (out, r) in values.iter_mut().zip(raw) {
            *out = r != 0;
        }
        status
    }

    /// `fmi2SetBoolean` of the first `min(vrs.len(), values.len())` pairs.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> RawStatus {
        let n = vrs.len().min(values.len());
        let raw: Vec<fmi2Boolean> = values[..n].iter().map(|&b| to_fmi2_boolean(b)).collect();
        // SAFETY: a live component; both buffers hold `n` elements.
        unsafe { (self.api.set_boolean)(self.c(), vrs.as_ptr(), n, raw.as_ptr()) }
    }

    /// `fmi2GetString`: the strings are copied at once (the FMU's pointers
    /// are valid only until its next call).
    pub fn get_string(&mut self, vrs: &[u32]) -> (RawStatus, Vec<String>) {
        let mut raw: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: a live component; both buffers hold `vrs.len()` elements.
        let status =
            unsafe { (self.api.get_string)(self.c(), vrs.as_ptr(), vrs.len(), raw.as_mut_ptr()) };
        // SAFETY: each pointer is NULL or a C string the FMU keeps valid
        // until its next call; they are copied now.
        let values = raw.into_iter().map(|p| unsafe { text(p) }).collect();
        (status, values)
    }

    /// `fmi2SetString` of the first `min(vrs.len(), values.len())` pairs.
    pub fn set_string(&mut self, vrs: &[u32], values: &[CString]) -> RawStatus {
        let n = vrs.len().min(values.len());
        let pointers: Vec<fmi2String> = values[..n].iter().map(|s| s.as_ptr()).collect();
        // SAFETY: a live component; both buffers hold `n` elements; the
        // strings outlive the call.
        unsafe { (self.api.set_string)(self.c(), vrs.as_ptr(), n, pointers.as_ptr()) }
    }
}

impl Drop for Component {
    fn drop(&mut self) {
        // SAFETY: the component is live and freed exactly once, here; the
        // callbacks and the log sink it may call during the free are still
        // alive (fields are dropped after this).
        unsafe { (self.api.free_instance)(self.c()) }
    }
}
