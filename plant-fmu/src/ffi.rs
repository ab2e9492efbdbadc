//! The raw C types of the FMI 2.0 API (`fmi2TypesPlatform.h`,
//! `fmi2FunctionTypes.h`), as the importer sees them.
//!
//! Enumerations the importer hands *in* (`fmi2Type`, `fmi2StatusKind`) are
//! plain integers here, not Rust enums: a C caller may pass any value, and an
//! out-of-range value in a Rust enum would be undefined behaviour. Only
//! [`fmi2Status`], which this library produces, is a Rust enum.
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]

use std::ffi::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: the instance handle (a boxed `Component`).
pub type fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the importer's opaque pointer, handed back to
/// its callbacks.
pub type fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: a boxed snapshot of an instance.
pub type fmi2FMUstate = *mut c_void;
/// `fmi2ValueReference`.
pub type fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type fmi2Real = f64;
/// `fmi2Integer`.
pub type fmi2Integer = c_int;
/// `fmi2Boolean` (`fmi2True` = 1, `fmi2False` = 0).
pub type fmi2Boolean = c_int;
/// `fmi2Char`.
pub type fmi2Char = c_char;
/// `fmi2String`.
pub type fmi2String = *const fmi2Char;
/// `fmi2Byte`.
pub type fmi2Byte = c_char;

/// `fmi2True`.
pub const fmi2True: fmi2Boolean = 1;
/// `fmi2False`.
pub const fmi2False: fmi2Boolean = 0;

/// `fmi2Status`: the result of every call.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum fmi2Status {
    /// All well.
    fmi2OK = 0,
    /// Done, but something was not as expected (see the log).
    fmi2Warning = 1,
    /// The call could not be carried out; the instance is unchanged.
    fmi2Discard = 2,
    /// The call failed; see the log.
    fmi2Error = 3,
    /// The FMU is unusable.
    fmi2Fatal = 4,
    /// An asynchronous step is running (never returned here).
    fmi2Pending = 5,
}

/// `fmi2Type` as passed to `fmi2Instantiate` (an `int`).
pub type fmi2Type = c_int;
/// `fmi2ModelExchange`.
pub const fmi2ModelExchange: fmi2Type = 0;
/// `fmi2CoSimulation`.
pub const fmi2CoSimulation: fmi2Type = 1;

/// `fmi2StatusKind` as passed to `fmi2Get*Status` (an `int`).
pub type fmi2StatusKind = c_int;
/// `fmi2DoStepStatus`.
pub const fmi2DoStepStatus: fmi2StatusKind = 0;
/// `fmi2PendingStatus`.
pub const fmi2PendingStatus: fmi2StatusKind = 1;
/// `fmi2LastSuccessfulTime`.
pub const fmi2LastSuccessfulTime: fmi2StatusKind = 2;
/// `fmi2Terminated`.
pub const fmi2Terminated: fmi2StatusKind = 3;

/// `fmi2CallbackLogger`: C-variadic, `printf`-style.
pub type fmi2CallbackLogger = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);
/// `fmi2CallbackAllocateMemory` (never used: memory is allocated by Rust).
pub type fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
/// `fmi2CallbackFreeMemory` (never used).
pub type fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
/// `fmi2StepFinished` (never used: steps are synchronous).
pub type fmi2StepFinished = unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status);

/// `fmi2CallbackFunctions`. Every pointer may be NULL.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct fmi2CallbackFunctions {
    /// The importer's logger.
    pub logger: Option<fmi2CallbackLogger>,
    /// The importer's allocator.
    pub allocateMemory: Option<fmi2CallbackAllocateMemory>,
    /// The importer's deallocator.
    pub freeMemory: Option<fmi2CallbackFreeMemory>,
    /// Called when an asynchronous step ends.
    pub stepFinished: Option<fmi2StepFinished>,
    /// Handed back as the logger's first argument.
    pub componentEnvironment: fmi2ComponentEnvironment,
}

/// `fmi2EventInfo`, filled by `fmi2NewDiscreteStates`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct fmi2EventInfo {
    /// Another event iteration is needed.
    pub newDiscreteStatesNeeded: fmi2Boolean,
    /// The FMU asks to stop the simulation.
    pub terminateSimulation: fmi2Boolean,
    /// The nominals of the continuous states changed.
    pub nominalsOfContinuousStatesChanged: fmi2Boolean,
    /// The continuous states changed at the event.
    pub valuesOfContinuousStatesChanged: fmi2Boolean,
    /// `nextEventTime` is meaningful.
    pub nextEventTimeDefined: fmi2Boolean,
    /// Time of the next time event.
    pub nextEventTime: fmi2Real,
}

/// The C `bool` of an `fmi2Boolean`.
pub fn to_fmi2_boolean(value: bool) -> fmi2Boolean {
    if value {
        fmi2True
    } else {
        fmi2False
    }
}
