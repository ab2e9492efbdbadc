//! The exported FMI 2.0 functions, Model Exchange and Co-Simulation in one
//! library. Each is a thin shim: null-check the pointers, convert, call a
//! safe [`Instance`] method, map its `Result` to `fmi2Status`, log through
//! the importer's logger, all under [`guarded`] so that no panic crosses
//! into the importer.

mod co_simulation;
mod lifecycle;
mod model_exchange;
mod state;
mod values;

use std::ffi::{c_char, CStr};

use crate::error::{Error, Status, Warnings};
use crate::ffi::{fmi2Component, fmi2Status};
use crate::instance::Instance;
use crate::logging::{guarded, Logger};

pub use co_simulation::*;
pub use lifecycle::*;
pub use model_exchange::*;
pub use state::*;
pub use values::*;

/// Marks a live component (a cheap guard against foreign pointers).
const COMPONENT_MAGIC: u64 = 0x0d4e_f3c0_0f0b_a5e1;

/// What an `fmi2Component` points to.
#[derive(Debug)]
pub(crate) struct Component {
    magic: u64,
    logger: Logger,
    instance: Instance,
}

/// What a safe call returns: nothing, or remarks (`fmi2Warning`).
trait Reply {
    fn into_reply(self) -> Result<Warnings, Error>;
}

impl Reply for Result<(), Error> {
    fn into_reply(self) -> Result<Warnings, Error> {
        self.map(|()| Vec::new())
    }
}

impl Reply for Result<Warnings, Error> {
    fn into_reply(self) -> Result<Warnings, Error> {
        self
    }
}

/// The component behind `c`: `None` for NULL or a foreign pointer.
///
/// # Safety
/// `c` is NULL or a component returned by `fmi2Instantiate` and not yet
/// freed, not used by another thread during the call (FMI 2.0 §2.1.5).
unsafe fn component<'a>(c: fmi2Component) -> Option<&'a mut Component> {
    // SAFETY: per this function's contract, a non-NULL `c` is a live
    // `Box<Component>` from fmi2Instantiate, used by this thread only.
    let component = unsafe { c.cast::<Component>().as_mut() }?;
    (component.magic == COMPONENT_MAGIC).then_some(component)
}

/// Runs `f` on a component and reports its outcome: logs the warnings or
/// the error, prefixed with `function`, and returns the status. No
/// component (NULL or foreign pointer) gives `fmi2Error`: there is no
/// logger to tell. A panic moves the instance to the Error state.
fn run<R: Reply>(
    component: Option<&mut Component>,
    function: &str,
    f: impl FnOnce(&mut Component) -> R,
) -> fmi2Status {
    let Some(component) = component else {
        return fmi2Status::fmi2Error;
    };
    match guarded(|| f(&mut *component).into_reply()) {
        Ok(Ok(warnings)) if warnings.is_empty() => fmi2Status::fmi2OK,
        Ok(Ok(warnings)) => {
            for w in &warnings {
                component
                    .logger
                    .log(Status::Warning, &prefixed(function, w));
            }
            fmi2Status::fmi2Warning
        }
        Ok(Err(err)) => {
            component
                .logger
                .log(err.status, &prefixed(function, &err.message));
            err.status.into()
        }
        Err(panic) => {
            component.instance.mark_error();
            component.logger.log(
                Status::Error,
                &format!("{function}: internal error, the instance is now in state Error: {panic}"),
            );
            fmi2Status::fmi2Error
        }
    }
}

/// `message` led by the name of the function that failed.
fn prefixed(function: &str, message: &str) -> String {
    if message.starts_with(function) {
        message.to_owned()
    } else {
        format!("{function}: {message}")
    }
}

/// A C array as a slice; NULL is accepted only for an empty array.
///
/// # Safety
/// A non-NULL `ptr` points to `n` initialized values, valid and not
/// written by others for `'a`.
unsafe fn slice<'a, T>(ptr: *const T, n: usize, what: &str) -> Result<&'a [T], Error> {
    if n == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(Error::new(format!("{what} is NULL but its length is {n}")));
    }
    // SAFETY: non-NULL with `n` values, per this function's contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// A writable C array as a slice; NULL is accepted only for an empty array.
///
/// # Safety
/// A non-NULL `ptr` points to `n` writable values, not accessed by others
/// for `'a`.
unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize, what: &str) -> Result<&'a mut [T], Error> {
    if n == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(Error::new(format!("{what} is NULL but its length is {n}")));
    }
    // SAFETY: non-NULL with `n` writable values, per this function's contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// A writable out-parameter.
///
/// # Safety
/// A non-NULL `ptr` points to a writable `T` not accessed by others for `'a`.
unsafe fn out<'a, T>(ptr: *mut T, what: &str) -> Result<&'a mut T, Error> {
    // SAFETY: per this function's contract.
    unsafe { ptr.as_mut() }.ok_or_else(|| Error::new(format!("{what} is NULL")))
}

/// A C string as UTF-8 text.
///
/// # Safety
/// A non-NULL `ptr` points to a NUL-terminated string valid for `'a`.
unsafe fn text<'a>(ptr: *const c_char, what: &str) -> Result<&'a str, Error> {
    if ptr.is_null() {
        return Err(Error::new(format!("{what} is NULL")));
    }
    // SAFETY: non-NULL and NUL-terminated, per this function's contract.
    let s = unsafe { CStr::from_ptr(ptr) };
    s.to_str()
        .map_err(|_| Error::new(format!("{what} is not UTF-8: {s:?}")))
}
