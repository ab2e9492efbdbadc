//! The FMU's log: the C shim of the variadic logger (`logger.c`), the
//! [`LogSink`] each instance hands the FMU as its componentEnvironment, and
//! the Rust callback that buffers every record there.

use std::ffi::c_int;
use std::marker::PhantomPinned;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::pin::Pin;
use std::sync::{Mutex, PoisonError};

use super::text;
use super::types::{fmi2ComponentEnvironment, fmi2String, RawStatus};

extern "C" {
    /// The variadic logger of `logger.c`: formats the message and calls
    /// the [`LogSink`]'s `sink` with the text.
    pub(super) fn dhn_fmi_logger(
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
/// [`Component`](super::Component), so the address the FMU keeps stays
/// valid until after `fmi2FreeInstance`.
#[repr(C)]
pub(crate) struct LogSink {
    sink: SinkFn,
    records: Mutex<Vec<LogRecord>>,
    _pinned: PhantomPinned,
}

impl LogSink {
    pub(super) fn new() -> Pin<Box<Self>> {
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

/// A log record as `[status] category: message`.
pub(crate) fn format_record(r: &LogRecord) -> String {
    let status = crate::fmi::Status::from_raw(r.status);
    if r.category.is_empty() {
        format!("[{status}] {}", r.message)
    } else {
        format!("[{status}] {}: {}", r.category, r.message)
    }
}
