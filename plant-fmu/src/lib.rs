//! The district heating plant as an FMI 2.0 FMU (SPEC §2).
#![allow(unsafe_code)]

mod guid;
pub mod variables;

pub use guid::{guid, MODEL_IDENTIFIER, NETWORK_RESOURCE};
