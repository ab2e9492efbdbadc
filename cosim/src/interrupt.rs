//! Stopping a run cleanly on SIGINT (Ctrl-C) or SIGTERM.
//!
//! [`install`] (called by `dhn run`) replaces the default action of both
//! signals, which kills the process on the spot, leaving no `summary.json`
//! and the unpacked FMU folders in the temporary directory: a signal is
//! only recorded ([`requested`]), and the master stops at the next
//! communication point: the row of the current step is finished, the
//! summary written with `"status": "interrupted"`, the temporary folders
//! removed, and `dhn` exits with 128 + the signal's number. A second
//! signal while that happens ends the process at once (exit 128 + signal),
//! as the default action would.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

/// The signals that stop a run.
pub const SIGNALS: [i32; 2] = [SIGINT, SIGTERM];

/// The last stopping signal received (0: none).
static RECEIVED: AtomicUsize = AtomicUsize::new(0);
/// Whether a signal was received: a second one ends the process.
static ARMED: AtomicBool = AtomicBool::new(false);

/// Installs the handlers of [`SIGNALS`] for the whole process.
pub fn install() -> std::io::Result<()> {
    for signal in SIGNALS {
        // The shutdown goes first: it acts only once the flag is armed,
        // i.e. from the second signal on.
        signal_hook::flag::register_conditional_shutdown(signal, 128 + signal, &ARMED)?;
        signal_hook::flag::register(signal, &ARMED)?;
        let number = usize::try_from(signal).unwrap_or(usize::MAX);
        signal_hook::flag::register_usize(signal, &RECEIVED, number)?;
    }
    Ok(())
}

/// The stopping signal received since [`install`], if any.
pub fn requested() -> Option<i32> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        signal => i32::try_from(signal).ok(),
    }
}

/// The usual name of a signal (`SIGINT`), for messages.
pub fn signal_name(signal: i32) -> String {
    match signal {
        SIGINT => "SIGINT".to_owned(),
        SIGTERM => "SIGTERM".to_owned(),
        other => format!("signal {other}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_signal_no_request_and_names_read_as_usual() {
        assert_eq!(requested(), None);
        assert_eq!(signal_name(SIGINT), "SIGINT");
        assert_eq!(signal_name(SIGTERM), "SIGTERM");
        assert_eq!(signal_name(9), "signal 9");
    }
}
