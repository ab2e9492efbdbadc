//! Messages to the importer, through its `fmi2CallbackLogger` and never to
//! stderr, and the guard that keeps panics from crossing the C boundary.
//!
//! The logger is `printf`-like and C-variadic. A message is passed as the
//! single vararg of the format `"%s"`; when it holds no `%` it is also used
//! as the format itself (harmless: without a conversion it prints as is), so
//! that importers whose logger does not format (ctypes callbacks without a
//! formatting proxy) still see the text rather than `%s`.

use std::cell::{Cell, RefCell};
use std::ffi::{CStr, CString};
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

use crate::error::{Status, Warnings};
use crate::ffi::{fmi2CallbackFunctions, fmi2CallbackLogger, fmi2ComponentEnvironment, fmi2Status};

/// The log categories of the FMU (for the modelDescription's
/// `LogCategories`), with their descriptions. Warnings and errors are
/// always logged; `logEvents` only with debug logging on.
pub const LOG_CATEGORIES: [(&str, &str); 5] = [
    (
        "logEvents",
        "lifecycle: instantiation, initialization, termination, reset, FMU states",
    ),
    ("logStatusWarning", "calls that returned fmi2Warning"),
    ("logStatusDiscard", "calls that returned fmi2Discard"),
    ("logStatusError", "calls that returned fmi2Error"),
    ("logStatusFatal", "calls that returned fmi2Fatal"),
];

impl From<Status> for fmi2Status {
    fn from(status: Status) -> Self {
        match status {
            Status::Ok => fmi2Status::fmi2OK,
            Status::Warning => fmi2Status::fmi2Warning,
            Status::Discard => fmi2Status::fmi2Discard,
            Status::Error => fmi2Status::fmi2Error,
            Status::Fatal => fmi2Status::fmi2Fatal,
        }
    }
}

/// The importer's logger, bound to one instance.
#[derive(Debug)]
pub(crate) struct Logger {
    callback: Option<fmi2CallbackLogger>,
    environment: fmi2ComponentEnvironment,
    instance_name: CString,
    debug: bool,
    /// Categories enabled by fmi2SetDebugLogging (empty: all).
    categories: Vec<String>,
}

impl Logger {
    /// A logger from the importer's callbacks (which may be absent).
    pub(crate) fn new(
        functions: Option<&fmi2CallbackFunctions>,
        instance_name: CString,
        debug: bool,
    ) -> Self {
        Logger {
            callback: functions.and_then(|f| f.logger),
            environment: functions.map_or(std::ptr::null_mut(), |f| f.componentEnvironment),
            instance_name,
            debug,
            categories: Vec::new(),
        }
    }

    /// Logs a message with the category of its status. Warnings and worse
    /// always go out; `Ok` messages only with debug logging enabled for
    /// `logEvents`.
    #[allow(unsafe_code)] // calls the importer's C logger
    pub(crate) fn log(&self, status: Status, message: &str) {
        let category: &CStr = match status {
            Status::Ok => c"logEvents",
            Status::Warning => c"logStatusWarning",
            Status::Discard => c"logStatusDiscard",
            Status::Error => c"logStatusError",
            Status::Fatal => c"logStatusFatal",
        };
        if status == Status::Ok && !self.enabled("logEvents") {
            return;
        }
        let Some(callback) = self.callback else {
            return;
        };
        let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
        let format: &CStr = if message.contains('%') { c"%s" } else { &text };
        // SAFETY: the importer handed us this logger for this instance with
        // its environment (FMI 2.0 §2.1.5); every string is NUL-terminated
        // and outlives the call; the one vararg is a `char *` as `%s`
        // expects, and a format without `%` consumes no vararg.
        unsafe {
            callback(
                self.environment,
                self.instance_name.as_ptr(),
                status.into(),
                category.as_ptr(),
                format.as_ptr(),
                text.as_ptr(),
            );
        }
    }

    fn enabled(&self, category: &str) -> bool {
        self.debug && (self.categories.is_empty() || self.categories.iter().any(|c| c == category))
    }

    /// fmi2SetDebugLogging: switches debug messages and selects
    /// categories; unknown categories are ignored with a warning.
    pub(crate) fn set_debug(&mut self, on: bool, categories: Vec<String>) -> Warnings {
        let (known, unknown): (Vec<String>, Vec<String>) = categories
            .into_iter()
            .partition(|c| LOG_CATEGORIES.iter().any(|(name, _)| name == c));
        self.debug = on;
        self.categories = known;
        unknown
            .into_iter()
            .map(|c| format!("unknown log category {c:?} ignored"))
            .collect()
    }
}

thread_local! {
    static IN_GUARD: Cell<bool> = const { Cell::new(false) };
    static PANIC_MESSAGE: RefCell<Option<String>> = const { RefCell::new(None) };
}

static HOOK: Once = Once::new();

/// Runs `f`, turning a panic into `Err` with its message. While `f` runs
/// on this thread, the panic message is captured instead of printed (a
/// panic hook installed once, which defers to the previous hook for
/// panics outside the guard).
pub(crate) fn guarded<R>(f: impl FnOnce() -> R) -> Result<R, String> {
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            let inside = IN_GUARD.try_with(Cell::get).unwrap_or(false);
            if inside {
                let _ = PANIC_MESSAGE.try_with(|m| *m.borrow_mut() = Some(info.to_string()));
            } else {
                previous(info);
            }
        }));
    });
    let outer = IN_GUARD.with(|g| g.replace(true));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    IN_GUARD.with(|g| g.set(outer));
    result.map_err(|payload| {
        PANIC_MESSAGE
            .with(|m| m.borrow_mut().take())
            .or_else(|| payload.downcast_ref::<&str>().map(|s| (*s).to_owned()))
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_owned())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_an_error_with_its_message_and_location() {
        let err = guarded(|| -> u8 { panic!("boom {}", 42) }).expect_err("panicked");
        assert!(err.contains("boom 42"), "{err}");
        assert!(err.contains("logging.rs"), "{err}");
        assert_eq!(guarded(|| 7), Ok(7));
    }

    #[test]
    fn unknown_categories_are_reported_known_ones_kept() {
        let mut logger = Logger::new(None, CString::default(), false);
        let warnings = logger.set_debug(true, vec!["logEvents".into(), "bogus".into()]);
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("bogus"));
        assert!(logger.enabled("logEvents"));
        assert!(!logger.enabled("logStatusError"));
        logger.set_debug(false, Vec::new());
        assert!(!logger.enabled("logEvents"));
    }
}
