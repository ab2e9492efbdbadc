//! The shared library of an FMU, loaded with libloading, and the FMI 2.0
//! functions of the Co-Simulation interface resolved from it once.

use std::ffi::{c_char, c_int};
use std::path::{Path, PathBuf};

use libloading::Library;

use super::text;
use super::types::{
    fmi2Boolean, fmi2Component, fmi2String, fmi2ValueReference, CallbackFunctions, RawStatus,
    StatusFn,
};
use crate::fmi::FmiError;

/// The FMI functions of one loaded shared library.
pub(crate) struct Api {
    path: PathBuf,
    get_types_platform: unsafe extern "C" fn() -> *const c_char,
    get_version: unsafe extern "C" fn() -> *const c_char,
    pub(super) instantiate: unsafe extern "C" fn(
        fmi2String,
        c_int,
        fmi2String,
        fmi2String,
        *const CallbackFunctions,
        fmi2Boolean,
        fmi2Boolean,
    ) -> fmi2Component,
    pub(super) free_instance: unsafe extern "C" fn(fmi2Component),
    pub(super) set_debug_logging:
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> RawStatus,
    pub(super) setup_experiment:
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, f64, f64, fmi2Boolean, f64) -> RawStatus,
    pub(super) enter_initialization_mode: unsafe extern "C" fn(fmi2Component) -> RawStatus,
    pub(super) exit_initialization_mode: unsafe extern "C" fn(fmi2Component) -> RawStatus,
    pub(super) terminate: unsafe extern "C" fn(fmi2Component) -> RawStatus,
    pub(super) reset: unsafe extern "C" fn(fmi2Component) -> RawStatus,
    pub(super) get_real: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut f64,
    ) -> RawStatus,
    pub(super) get_integer: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut c_int,
    ) -> RawStatus,
    pub(super) get_boolean: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2Boolean,
    ) -> RawStatus,
    pub(super) get_string: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2String,
    ) -> RawStatus,
    pub(super) set_real: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const f64,
    ) -> RawStatus,
    pub(super) set_integer: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const c_int,
    ) -> RawStatus,
    pub(super) set_boolean: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Boolean,
    ) -> RawStatus,
    pub(super) set_string: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2String,
    ) -> RawStatus,
    pub(super) do_step: unsafe extern "C" fn(fmi2Component, f64, f64, fmi2Boolean) -> RawStatus,
    /// `fmi2GetRealStatus` and `fmi2GetBooleanStatus`, asked after
    /// `fmi2DoStep` returned `fmi2Discard`; optional, as a library without
    /// them can still run (it cannot end a simulation early).
    pub(super) get_real_status: Option<StatusFn<f64>>,
    pub(super) get_boolean_status: Option<StatusFn<fmi2Boolean>>,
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
