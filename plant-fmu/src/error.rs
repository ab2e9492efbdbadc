//! The outcome of an FMU call, independent of the C types: a [`Status`] and,
//! when something went wrong, an [`Error`] that says what and why.

/// How a call ended (the safe mirror of `fmi2Status`, without `Pending`:
/// this FMU never steps asynchronously).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    /// All well.
    Ok,
    /// Done, with a remark.
    Warning,
    /// Not done; the instance is unchanged and may be used further.
    Discard,
    /// Not done; the call was misused or its arguments are invalid.
    Error,
    /// The FMU cannot be used any more.
    Fatal,
}

/// A failed call: its status and a message for the importer's log.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct Error {
    /// `Discard`, `Error` or `Fatal`.
    pub status: Status,
    /// What went wrong, naming the variable or argument concerned.
    pub message: String,
}

impl Error {
    /// An `fmi2Error` with this message.
    pub fn new(message: impl Into<String>) -> Self {
        Error {
            status: Status::Error,
            message: message.into(),
        }
    }

    /// An `fmi2Discard` with this message.
    pub fn discard(message: impl Into<String>) -> Self {
        Error {
            status: Status::Discard,
            message: message.into(),
        }
    }
}

/// Remarks of a call that succeeded with `fmi2Warning` (empty: `fmi2OK`).
pub type Warnings = Vec<String>;
