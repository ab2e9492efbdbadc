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

mod api;
mod component;
mod logging;
mod types;

use std::ffi::{c_char, CStr};

pub(crate) use api::Api;
pub(crate) use component::{Component, InstantiateArgs};
pub(crate) use logging::format_record;
pub(crate) use types::{RawStatus, FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED};

/// A C string argument as text (`""` for NULL).
///
/// # Safety
/// `s` is NULL or points to a NUL-terminated string valid for the call.
pub(super) unsafe fn text(s: *const c_char) -> String {
    if s.is_null() {
        String::new()
    } else {
        // SAFETY: non-null and NUL-terminated by the caller's contract.
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}
