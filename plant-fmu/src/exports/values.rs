//! fmi2Get/Set… of variable values, and the derivative functions this FMU
//! does not provide.
#![allow(non_snake_case)]

use super::{component, run, slice, slice_mut};
use crate::error::Error;
use crate::ffi::{
    fmi2Boolean, fmi2Component, fmi2Integer, fmi2Real, fmi2Status, fmi2String, fmi2ValueReference,
};

/// `fmi2GetReal`.
///
/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetReal", |comp| {
        // SAFETY: both arrays hold `nvr` elements (contract).
        let (vrs, values) = unsafe { (slice(vr, nvr, "vr")?, slice_mut(value, nvr, "value")?) };
        comp.instance.get_real(vrs, values)
    })
}

/// `fmi2GetInteger` (the Enumeration `HP.mode`).
///
/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetInteger", |comp| {
        // SAFETY: both arrays hold `nvr` elements (contract).
        let (vrs, values) = unsafe { (slice(vr, nvr, "vr")?, slice_mut(value, nvr, "value")?) };
        comp.instance.get_integer(vrs, values)
    })
}

/// `fmi2GetBoolean`: the FMU has no Boolean variables.
///
/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetBoolean", |comp| {
        // SAFETY: both arrays hold `nvr` elements (contract).
        let (vrs, _) = unsafe { (slice(vr, nvr, "vr")?, slice_mut(value, nvr, "value")?) };
        comp.instance
            .no_variables_of_type("fmi2GetBoolean", "Boolean", vrs)
    })
}

/// `fmi2GetString`: the FMU has no String variables.
///
/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetString", |comp| {
        // SAFETY: both arrays hold `nvr` elements (contract).
        let (vrs, _) = unsafe { (slice(vr, nvr, "vr")?, slice_mut(value, nvr, "value")?) };
        comp.instance
            .no_variables_of_type("fmi2GetString", "String", vrs)
    })
}

/// `fmi2SetReal`: all values are checked before any is applied.
///
/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SetReal", |comp| {
        // SAFETY: both arrays hold `nvr` elements (contract).
        let (vrs, values) = unsafe { (slice(vr, nvr, "vr")?, slice(value, nvr, "value")?) };
        comp.instance.set_real(vrs, values)
    })
}

/// `fmi2SetInteger` (the Enumeration `HP.mode`).
///
/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SetInteger", |comp| {
        // SAFETY: both arrays hold `nvr` elements (contract).
        let (vrs, values) = unsafe { (slice(vr, nvr, "vr")?, slice(value, nvr, "value")?) };
        comp.instance.set_integer(vrs, values)
    })
}

/// `fmi2SetBoolean`: the FMU has no Boolean variables.
///
/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SetBoolean", |comp| {
        // SAFETY: both arrays hold `nvr` elements (contract).
        let (vrs, _) = unsafe { (slice(vr, nvr, "vr")?, slice(value, nvr, "value")?) };
        comp.instance
            .no_variables_of_type("fmi2SetBoolean", "Boolean", vrs)
    })
}

/// `fmi2SetString`: the FMU has no String variables.
///
/// # Safety
/// `c` from fmi2Instantiate; `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SetString", |comp| {
        // SAFETY: both arrays hold `nvr` elements (contract).
        let (vrs, _) = unsafe { (slice(vr, nvr, "vr")?, slice(value, nvr, "value")?) };
        comp.instance
            .no_variables_of_type("fmi2SetString", "String", vrs)
    })
}

/// `fmi2GetDirectionalDerivative`: not provided
/// (`providesDirectionalDerivative="false"`).
///
/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(
        comp,
        "fmi2GetDirectionalDerivative",
        |_| -> Result<(), Error> {
            Err(Error::new(
            "not supported: the FMU does not provide directional derivatives (providesDirectionalDerivative=false)",
        ))
        },
    )
}

/// `fmi2SetRealInputDerivatives`: not supported (`canInterpolateInputs`
/// is false; inputs are held constant over a step).
///
/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(
        comp,
        "fmi2SetRealInputDerivatives",
        |_| -> Result<(), Error> {
            Err(Error::new(
                "not supported: inputs are held constant over a step (canInterpolateInputs=false)",
            ))
        },
    )
}

/// `fmi2GetRealOutputDerivatives`: not supported
/// (`maxOutputDerivativeOrder` = 0).
///
/// # Safety
/// `c` from fmi2Instantiate.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(
        comp,
        "fmi2GetRealOutputDerivatives",
        |_| -> Result<(), Error> {
            Err(Error::new(
            "not supported: the FMU provides no output derivatives (maxOutputDerivativeOrder=0)",
        ))
        },
    )
}
