//! The district heating plant as an FMI 2.0 FMU (SPEC §2).
#![allow(unsafe_code)]

pub mod variables;
