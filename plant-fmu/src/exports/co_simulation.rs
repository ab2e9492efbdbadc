//! The Co-Simulation functions: the FMU steps itself, synchronously.
#![allow(non_snake_case, non_upper_case_globals)]

use super::{component, out, run};
use crate::error::Error;
use crate::ffi::{
    fmi2Boolean, fmi2Component, fmi2DoStepStatus, fmi2Integer, fmi2LastSuccessfulTime,
    fmi2PendingStatus, fmi2Real, fmi2Status, fmi2StatusKind, fmi2String, fmi2Terminated,
    to_fmi2_boolean,
};

/// `fmi2DoStep`: advances exactly over `communicationStepSize` with the
/// inputs held.
///
/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2DoStep", |comp| {
        comp.instance
            .do_step(currentCommunicationPoint, communicationStepSize)
    })
}

/// `fmi2CancelStep`: steps are synchronous, there is nothing to cancel.
///
/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2CancelStep", |_| -> Result<(), Error> {
        Err(Error::new(
            "not supported: fmi2DoStep is synchronous and never returns fmi2Pending",
        ))
    })
}

fn kind_name(kind: fmi2StatusKind) -> String {
    match kind {
        fmi2DoStepStatus => "fmi2DoStepStatus".to_owned(),
        fmi2PendingStatus => "fmi2PendingStatus".to_owned(),
        fmi2LastSuccessfulTime => "fmi2LastSuccessfulTime".to_owned(),
        fmi2Terminated => "fmi2Terminated".to_owned(),
        other => format!("{other} (not an fmi2StatusKind)"),
    }
}

/// `fmi2GetStatus`: no status is available (no asynchronous steps).
///
/// # Safety
/// `c` from fmi2Instantiate; `value` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetStatus", |comp| {
        // SAFETY: writable pointer (contract), NULL checked.
        unsafe { out(value, "value") }?;
        comp.instance
            .unavailable_status("fmi2GetStatus", &kind_name(s))
    })
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is the FMU's time.
///
/// # Safety
/// `c` from fmi2Instantiate; `value` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetRealStatus", |comp| {
        // SAFETY: writable pointer (contract), NULL checked.
        let value = unsafe { out(value, "value") }?;
        if s == fmi2LastSuccessfulTime {
            *value = comp.instance.last_successful_time_s()?;
            Ok(())
        } else {
            comp.instance
                .unavailable_status("fmi2GetRealStatus", &kind_name(s))
        }
    })
}

/// `fmi2GetIntegerStatus`: no integer status exists.
///
/// # Safety
/// `c` from fmi2Instantiate; `value` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetIntegerStatus", |comp| {
        // SAFETY: writable pointer (contract), NULL checked.
        unsafe { out(value, "value") }?;
        comp.instance
            .unavailable_status("fmi2GetIntegerStatus", &kind_name(s))
    })
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is always false.
///
/// # Safety
/// `c` from fmi2Instantiate; `value` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetBooleanStatus", |comp| {
        // SAFETY: writable pointer (contract), NULL checked.
        let value = unsafe { out(value, "value") }?;
        if s == fmi2Terminated {
            *value = to_fmi2_boolean(comp.instance.terminated()?);
            Ok(())
        } else {
            comp.instance
                .unavailable_status("fmi2GetBooleanStatus", &kind_name(s))
        }
    })
}

/// `fmi2GetStringStatus`: no string status is available.
///
/// # Safety
/// `c` from fmi2Instantiate; `value` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetStringStatus", |comp| {
        // SAFETY: writable pointer (contract), NULL checked.
        unsafe { out(value, "value") }?;
        comp.instance
            .unavailable_status("fmi2GetStringStatus", &kind_name(s))
    })
}
