//! The Model Exchange functions: the importer integrates the ODEs.
#![allow(non_snake_case)]

use super::{component, out, run, slice, slice_mut};
use crate::ffi::{
    fmi2Boolean, fmi2Component, fmi2EventInfo, fmi2Real, fmi2Status, to_fmi2_boolean,
};

/// `fmi2EnterEventMode`.
///
/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2EnterEventMode", |comp| {
        comp.instance.enter_event_mode()
    })
}

/// `fmi2NewDiscreteStates`: no events, every flag false.
///
/// # Safety
/// `c` from fmi2Instantiate; `fmi2eventInfo` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2NewDiscreteStates(
    c: fmi2Component,
    fmi2eventInfo: *mut fmi2EventInfo,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2NewDiscreteStates", |comp| {
        // SAFETY: writable pointer (contract), NULL checked.
        let info = unsafe { out(fmi2eventInfo, "fmi2eventInfo") }?;
        let e = comp.instance.new_discrete_states()?;
        *info = fmi2EventInfo {
            newDiscreteStatesNeeded: to_fmi2_boolean(e.new_discrete_states_needed),
            terminateSimulation: to_fmi2_boolean(e.terminate_simulation),
            nominalsOfContinuousStatesChanged: to_fmi2_boolean(e.nominals_changed),
            valuesOfContinuousStatesChanged: to_fmi2_boolean(e.values_changed),
            nextEventTimeDefined: to_fmi2_boolean(false),
            nextEventTime: 0.0,
        };
        Ok(())
    })
}

/// `fmi2EnterContinuousTimeMode`.
///
/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2EnterContinuousTimeMode", |comp| {
        comp.instance.enter_continuous_time_mode()
    })
}

/// `fmi2CompletedIntegratorStep`: never asks for an event or to stop.
///
/// # Safety
/// `c` from fmi2Instantiate; both out-pointers writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    enterEventMode: *mut fmi2Boolean,
    terminateSimulation: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2CompletedIntegratorStep", |comp| {
        // SAFETY: writable pointers (contract), NULL checked.
        let (event, stop) = unsafe {
            (
                out(enterEventMode, "enterEventMode")?,
                out(terminateSimulation, "terminateSimulation")?,
            )
        };
        let (e, t) = comp.instance.completed_integrator_step()?;
        *event = to_fmi2_boolean(e);
        *stop = to_fmi2_boolean(t);
        Ok(())
    })
}

/// `fmi2SetTime`.
///
/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SetTime", |comp| comp.instance.set_time(time))
}

/// `fmi2SetContinuousStates`.
///
/// # Safety
/// `c` from fmi2Instantiate; `x` holds `nx` values.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetContinuousStates(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SetContinuousStates", |comp| {
        // SAFETY: `x` holds `nx` values (contract), NULL checked.
        let x = unsafe { slice(x, nx, "x") }?;
        comp.instance.set_continuous_states(x)
    })
}

/// `fmi2GetDerivatives`.
///
/// # Safety
/// `c` from fmi2Instantiate; `derivatives` holds `nx` writable values.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDerivatives(
    c: fmi2Component,
    derivatives: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetDerivatives", |comp| {
        // SAFETY: `nx` writable values (contract), NULL checked.
        let dx = unsafe { slice_mut(derivatives, nx, "derivatives") }?;
        comp.instance.get_derivatives(dx)
    })
}

/// `fmi2GetEventIndicators`: there are none (`ni` must be 0).
///
/// # Safety
/// `c` from fmi2Instantiate; `eventIndicators` holds `ni` writable values.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetEventIndicators(
    c: fmi2Component,
    eventIndicators: *mut fmi2Real,
    ni: usize,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetEventIndicators", |comp| {
        // SAFETY: `ni` writable values (contract), NULL checked.
        let z = unsafe { slice_mut(eventIndicators, ni, "eventIndicators") }?;
        comp.instance.get_event_indicators(z)
    })
}

/// `fmi2GetContinuousStates`.
///
/// # Safety
/// `c` from fmi2Instantiate; `x` holds `nx` writable values.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetContinuousStates(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetContinuousStates", |comp| {
        // SAFETY: `nx` writable values (contract), NULL checked.
        let x = unsafe { slice_mut(x, nx, "x") }?;
        comp.instance.get_continuous_states(x)
    })
}

/// `fmi2GetNominalsOfContinuousStates`.
///
/// # Safety
/// `c` from fmi2Instantiate; `x_nominal` holds `nx` writable values.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: fmi2Component,
    x_nominal: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetNominalsOfContinuousStates", |comp| {
        // SAFETY: `nx` writable values (contract), NULL checked.
        let nominals = unsafe { slice_mut(x_nominal, nx, "x_nominal") }?;
        comp.instance.get_nominals(nominals)
    })
}
