//! The C boundary of the importer, and all of its `unsafe`: the raw FMI 2.0
//! types (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`), the shared library
//! loaded with libloading and its functions resolved once, the callbacks
//! handed to the FMU, and [`Component`], which owns one `fmi2Component` and
//! frees it on drop.
//!
//! Everything here is safe to call: slices are passed with their own
//! lengths (the shorter of the two when a caller mixes lengths), strings
//! are NUL-terminated copies, and strings the FMU returns are copied before
//! the next call can invalidate them. Statuses come back as the raw
//! integer; [`super::instance`] maps them.
#![allow(non_camel_case_types)]

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::marker::PhantomPinned;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::pin::Pin;
use std::ptr::NonNull;
use std::sync::{Arc, Mutex, PoisonError};

use libloading::Library;

use super::FmiError;

/// `fmi2Status` as the integer the FMU returns (an out-of-range value from
/// a foreign library must not become a Rust enum).
pub(crate) type RawStatus = c_int;
type fmi2Component = *mut c_void;
type fmi2ComponentEnvironment = *mut c_void;
type fmi2ValueReference = c_uint;
type fmi2Boolean = c_int;
type fmi2String = *const c_char;

/// `fmi2CoSimulation` as passed to `fmi2Instantiate`.
const FMI2_CO_SIMULATION: c_int = 1;

type fmi2CallbackLogger =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, c_int, fmi2String, fmi2String, ...);
type fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
type fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
type fmi2StepFinished = unsafe extern "C" fn(fmi2ComponentEnvironment, c_int);

/// `fmi2CallbackFunctions`.
#[repr(C)]
struct CallbackFunctions {
    logger: Option<fmi2CallbackLogger>,
    allocate_memory: Option<fmi2CallbackAllocateMemory>,
    free_memory: Option<fmi2CallbackFreeMemory>,
    step_finished: Option<fmi2StepFinished>,
    component_environment: fmi2ComponentEnvironment,
}

extern "C" {
    /// The variadic logger of `logger.c`: formats the message and calls
    /// the [`LogSink`]'s `sink` with the text.
    fn dhn_fmi_logger(
        env: fmi2ComponentEnvironment,
        instance_name: fmi2String,
        status: c_int,
        category: fmi2String,
        message: fmi2String,
        ...
    );
}

/// One message the FMU logged.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct LogRecord {
    /// The raw `fmi2Status` the FMU gave the message.
    pub status: RawStatus,
    /// The category (may be empty).
    pub category: String,
    /// The formatted message.
    pub message: String,
}

type SinkFn = extern "C" fn(fmi2ComponentEnvironment, fmi2String, c_int, fmi2String, fmi2String);

/// The componentEnvironment of one instance: `logger.c` reads `sink` (the
/// first field, hence `repr(C)`) and calls it with the environment pointer,
/// which [`sink`] turns back into `&LogSink`. Pinned in a box owned by the
/// [`Component`], so the address the FMU keeps stays valid until after
/// `fmi2FreeInstance`.
#[repr(C)]
pub(crate) struct LogSink {
    sink: SinkFn,
    records: Mutex<Vec<LogRecord>>,
    _pinned: PhantomPinned,
}

impl LogSink {
    fn new() -> Pin<Box<Self>> {
        Box::pin(Self {
            sink,
            records: Mutex::new(Vec::new()),
            _pinned: PhantomPinned,
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<LogRecord>> {
        self.records.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// How many records are buffered.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Removes and returns the records from position `start` on.
    pub fn drain_from(&self, start: usize) -> Vec<LogRecord> {
        let mut records = self.lock();
        let start = start.min(records.len());
        records.drain(start..).collect()
    }
}

/// A C string argument as text (`""` for NULL).
///
/// # Safety
/// `s` is NULL or points to a NUL-terminated string valid for the call.
unsafe fn text(s: *const c_char) -> String {
    if s.is_null() {
        String::new()
    } else {
        // SAFETY: non-null and NUL-terminated by the caller's contract.
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}

/// The Rust end of the logger: appends the record to the [`LogSink`] that
/// `env` points to. Never unwinds into C.
extern "C" fn sink(
    env: fmi2ComponentEnvironment,
    _instance_name: fmi2String,
    status: c_int,
    category: fmi2String,
    message: fmi2String,
) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if env.is_null() {
            return;
        }
        // SAFETY: `env` is the componentEnvironment this module passed to
        // fmi2Instantiate: the address of a pinned `LogSink` that outlives
        // the component (dropped after fmi2FreeInstance). Only shared
        // access is taken; the buffer is behind a Mutex.
        let log = unsafe { &*env.cast::<LogSink>() };
        // SAFETY: logger.c passes the FMU's category (NULL or a C string)
        // and its own formatted, NUL-terminated buffer.
        let (category, message) = unsafe { (text(category), text(message)) };
        log.lock().push(LogRecord {
            status,
            category,
            message,
        });
    }));
}

/// `fmi2Get<Type>Status(component, kind, *value)`.
type StatusFn<T> = unsafe extern "C" fn(fmi2Component, c_int, *mut T) -> RawStatus;

/// `fmi2StatusKind` values.
pub(crate) const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
/// `fmi2Terminated`.
pub(crate) const FMI2_TERMINATED: c_int = 3;

/// The FMI functions of one loaded shared library.
pub(crate) struct Api {
    path: PathBuf,
    get_types_platform: unsafe extern "C" fn() -> *const c_char,
    get_version: unsafe extern "C" fn() -> *const c_char,
    instantiate: unsafe extern "C" fn(
        fmi2String,
        c_int,
        fmi2String,
        fmi2String,
        *const CallbackFunctions,
        fmi2Boolean,
        fmi2Boolean,
    ) -> fmi2Component,
    free_instance: unsafe extern "C" fn(fmi2Component),
    set_debug_logging:
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> RawStatus,
    setup_experiment:
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, f64, f64, fmi2Boolean, f64) -> RawStatus,
    enter_initialization_mode: unsafe extern "C" fn(fmi2Component) -> RawStatus,
    exit_initialization_mode: unsafe extern "C" fn(fmi2Component) -> RawStatus,
    terminate: unsafe extern "C" fn(fmi2Component) -> RawStatus,
    reset: unsafe extern "C" fn(fmi2Component) -> RawStatus,
    get_real: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut f64,
    ) -> RawStatus,
    get_integer: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut c_int,
    ) -> RawStatus,
    get_boolean: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2Boolean,
    ) -> RawStatus,
    get_string: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2String,
    ) -> RawStatus,
    set_real: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const f64,
    ) -> RawStatus,
    set_integer: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const c_int,
    ) -> RawStatus,
    set_boolean: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Boolean,
    ) -> RawStatus,
    set_string: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2String,
    ) -> RawStatus,
    do_step: unsafe extern "C" fn(fmi2Component, f64, f64, fmi2Boolean) -> RawStatus,
    /// `fmi2GetRealStatus` and `fmi2GetBooleanStatus`, asked after
    /// `fmi2DoStep` returned `fmi2Discard`; optional, as a library without
    /// them can still run (it cannot end a simulation early).
    get_real_status: Option<StatusFn<f64>>,
    get_boolean_status: Option<StatusFn<fmi2Boolean>>,
    // Last: the function pointers above point into it.
    _library: Library,
}

impl std::fmt::Debug for Api {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Api")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Api {
    /// Loads the shared library at `path` and resolves the functions of
    /// the Co-Simulation interface; the first one missing is an error.
    pub fn load(path: &Path) -> Result<Self, FmiError> {
        // SAFETY: loading a library runs its initialisers. An FMU's binary
        // is foreign code by definition; the importer trusts it as every
        // FMI importer must. It is kept loaded as long as any function
        // resolved from it can be called (`_library` lives in `Api`).
        let library = unsafe { Library::new(path) }.map_err(|e| FmiError::Load {
            library: path.to_owned(),
            message: e.to_string(),
        })?;
        macro_rules! resolve {
            ($name:literal) => {
                // SAFETY: the symbol is an FMI 2.0 function; its C signature
                // is fixed by fmi2FunctionTypes.h and matches the type of the
                // field it is assigned to. `Api` keeps the library loaded
                // while the pointer can be called.
                unsafe { resolve(&library, path, $name) }?
            };
        }
        Ok(Self {
            path: path.to_owned(),
            get_types_platform: resolve!("fmi2GetTypesPlatform"),
            get_version: resolve!("fmi2GetVersion"),
            instantiate: resolve!("fmi2Instantiate"),
            free_instance: resolve!("fmi2FreeInstance"),
            set_debug_logging: resolve!("fmi2SetDebugLogging"),
            setup_experiment: resolve!("fmi2SetupExperiment"),
            enter_initialization_mode: resolve!("fmi2EnterInitializationMode"),
            exit_initialization_mode: resolve!("fmi2ExitInitializationMode"),
            terminate: resolve!("fmi2Terminate"),
            reset: resolve!("fmi2Reset"),
            get_real: resolve!("fmi2GetReal"),
            get_integer: resolve!("fmi2GetInteger"),
            get_boolean: resolve!("fmi2GetBoolean"),
            get_string: resolve!("fmi2GetString"),
            set_real: resolve!("fmi2SetReal"),
            set_integer: resolve!("fmi2SetInteger"),
            set_boolean: resolve!("fmi2SetBoolean"),
            set_string: resolve!("fmi2SetString"),
            do_step: resolve!("fmi2DoStep"),
            // SAFETY: as for `resolve!`; the signatures are those of
            // fmi2GetRealStatusTYPE and fmi2GetBooleanStatusTYPE.
            get_real_status: unsafe { resolve(&library, path, "fmi2GetRealStatus") }.ok(),
            // SAFETY: as above.
            get_boolean_status: unsafe { resolve(&library, path, "fmi2GetBooleanStatus") }.ok(),
            _library: library,
        })
    }

    /// The library's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `fmi2GetVersion()`.
    pub fn version(&self) -> String {
        // SAFETY: fmi2GetVersion takes no argument and returns a static
        // string (or NULL from a broken FMU, which `text` handles).
        unsafe { text((self.get_version)()) }
    }

    /// `fmi2GetTypesPlatform()`.
    pub fn types_platform(&self) -> String {
        // SAFETY: as for `version`.
        unsafe { text((self.get_types_platform)()) }
    }
}

/// The function `name` of `library`, copied out of its symbol.
///
/// # Safety
/// `T` is the function pointer type of the symbol's C signature, and the
/// pointer is not called after `library` is unloaded.
unsafe fn resolve<T: Copy>(
    library: &Library,
    path: &Path,
    name: &'static str,
) -> Result<T, FmiError> {
    // SAFETY: the caller guarantees that `T` is the symbol's type.
    let symbol = unsafe { library.get::<T>(name.as_bytes()) };
    symbol.map(|s| *s).map_err(|_| FmiError::MissingFunction {
        library: path.to_owned(),
        name,
    })
}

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

/// A log record as `[status] category: message`.
pub(crate) fn format_record(r: &LogRecord) -> String {
    let status = super::Status::from_raw(r.status);
    if r.category.is_empty() {
        format!("[{status}] {}", r.message)
    } else {
        format!("[{status}] {}: {}", r.category, r.message)
    }
}
