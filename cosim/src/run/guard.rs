//! A panic inside a run (a bug in the controller or the master) as a
//! failure with its message, not an abort: the summary is still written
//! and the temporary FMU folders removed as the stack unwinds (the
//! workspace builds with `panic = "unwind"`, Rust's default; `abort` would
//! skip both).

use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Runs `f`; a panic becomes `Err` with its message. Whatever `f` touched
/// may be inconsistent afterwards: the caller stops the run.
pub(super) fn catching_panics<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| panic_message(payload.as_ref()))
}

/// The message a panic carries (`panic!("…")` gives a `&str` or a
/// `String`).
fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(text) = payload.downcast_ref::<&str>() {
        (*text).to_owned()
    } else if let Some(text) = payload.downcast_ref::<String>() {
        text.clone()
    } else {
        "a panic without a message".to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_its_message() {
        let quiet = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let text = catching_panics(|| -> u8 { panic!("min > max") });
        let formatted = catching_panics(|| -> u8 { panic!("index {} out of range", 7) });
        std::panic::set_hook(quiet);
        assert_eq!(text, Err("min > max".to_owned()));
        assert_eq!(formatted, Err("index 7 out of range".to_owned()));
        assert_eq!(catching_panics(|| 3), Ok(3));
    }
}
