//! The raw FMI 2.0 types of `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h`
//! this importer uses, and the constants it passes or asks for.

use std::ffi::{c_char, c_int, c_uint, c_void};

/// `fmi2Status` as the integer the FMU returns (an out-of-range value from
/// a foreign library must not become a Rust enum).
pub(crate) type RawStatus = c_int;
pub(super) type fmi2Component = *mut c_void;
pub(super) type fmi2ComponentEnvironment = *mut c_void;
pub(super) type fmi2ValueReference = c_uint;
pub(super) type fmi2Boolean = c_int;
pub(super) type fmi2String = *const c_char;

/// `fmi2CoSimulation` as passed to `fmi2Instantiate`.
pub(super) const FMI2_CO_SIMULATION: c_int = 1;

type fmi2CallbackLogger =
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, c_int, fmi2String, fmi2String, ...);
type fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
type fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
type fmi2StepFinished = unsafe extern "C" fn(fmi2ComponentEnvironment, c_int);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub(super) struct CallbackFunctions {
    pub(super) logger: Option<fmi2CallbackLogger>,
    pub(super) allocate_memory: Option<fmi2CallbackAllocateMemory>,
    pub(super) free_memory: Option<fmi2CallbackFreeMemory>,
    pub(super) step_finished: Option<fmi2StepFinished>,
    pub(super) component_environment: fmi2ComponentEnvironment,
}

/// `fmi2Get<Type>Status(component, kind, *value)`.
pub(super) type StatusFn<T> = unsafe extern "C" fn(fmi2Component, c_int, *mut T) -> RawStatus;

/// `fmi2StatusKind` values.
pub(crate) const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
/// `fmi2Terminated`.
pub(crate) const FMI2_TERMINATED: c_int = 3;
