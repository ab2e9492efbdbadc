//! The DHN co-simulation master and its command line `dhn` (SPEC §4).
//!
//! It packs the plant FMU ([`write_fmu`]): the network file, the generated
//! `modelDescription.xml` and the `plant-fmu` shared library; and it runs
//! closed-loop scenarios ([`run_scenario`], `dhn run`): a [`Scenario`] file,
//! a controller, and the plant reached only through the FMU it loads, with
//! `results.csv`, `timings.csv`, `summary.json` and plots as outputs.
#![deny(unsafe_code)]

pub mod fmi;
mod output;
mod package;
mod run;
pub mod scenario;
pub mod simulate;
mod solve;

pub use output::{BuildingMetrics, Metrics, RunStatus, RunSummary};
pub use package::{
    find_library, fmu_bytes, write_fmu, PackageError, Packed, DEFAULT_NETWORK, PLANT_LIBRARY_ENV,
    PLANT_LIBRARY_FILE,
};
pub use run::{default_out_dir, run_scenario, RunError, RunOptions, DEFAULT_SCENARIO};
pub use scenario::{Scenario, ScenarioError};
pub use solve::{solve_instance, SolveError, SolveReport};
