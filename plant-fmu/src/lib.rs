//! The district heating plant as an FMI 2.0 FMU (SPEC §2).
//!
//! * [`variables`] — the variable table generated from the network (value
//!   reference = index).
//! * [`Instance`] — one instance without any C: the FMI 2.0 state machine
//!   over `models::Plant` and `models::Stepper`.
//! * the `fmi2…` functions — the whole FMI 2.0 C API, Model Exchange and
//!   Co-Simulation, as thin shims over [`Instance`] (see [`ffi`] for the C
//!   types); they never let a panic through and log through the
//!   importer's logger only.
//!
//! `unsafe` is denied but where the C boundary needs it: the export shims
//! (`exports`), the call of the importer's logger and the `dladdr` lookup
//! of the library's own path, each allowed where it stands.
#![deny(unsafe_code)]

mod error;
// The `#[no_mangle] extern "C"` shims: raw pointers from the importer.
#[allow(unsafe_code)]
mod exports;
pub mod ffi;
mod guid;
mod instance;
mod logging;
pub mod model_description;
mod resources;
pub mod variables;

pub use error::{Error, Status, Warnings};
pub use exports::*;
pub use guid::{guid, MODEL_IDENTIFIER, NETWORK_RESOURCE};
pub use instance::{EventInfo, FmuKind, Instance, Machine, Snapshot, TIME_TOLERANCE};
pub use logging::LOG_CATEGORIES;
pub use model_description::model_description;
pub use resources::uri_to_path;
