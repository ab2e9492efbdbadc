//! `dhn solve`: one building NMPC problem from a JSON instance (as written
//! by `dhn run --dump-instances`), solved and reported.

use std::path::{Path, PathBuf};
use std::time::Instant;

use controller::nmpc::{Sqp, Termination};
use controller::BuildingInstance;
use serde::Serialize;

/// Why an instance cannot be solved.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    /// The file cannot be read.
    #[error("cannot read the instance {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The JSON is malformed or does not fit the schema.
    #[error("{}: line {line}, column {column}: {message}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// serde's description.
        message: String,
    },
    /// The instance is not a valid problem.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// What `dhn solve` prints (JSON).
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// Why the SQP stopped.
    pub status: Termination,
    /// SQP iterations.
    pub iterations: usize,
    /// Clarabel iterations over all QPs.
    pub qp_iterations: u32,
    /// Cost of the plan.
    pub cost: f64,
    /// Dynamics violation ‖r‖∞ of the plan.
    pub violation: f64,
    /// The planned flows u_0..u_{K−1} [kg/s].
    pub flows_kg_s: Vec<f64>,
    /// The whole plan z = [x_1..x_K, u_0..u_{K−1}].
    pub plan: Vec<f64>,
    /// Wall-clock time of the solve [s].
    pub solve_time_s: f64,
}

/// Reads, solves and reports the instance in `path`.
pub fn solve_instance(path: &Path) -> Result<SolveReport, SolveError> {
    let text = std::fs::read_to_string(path).map_err(|source| SolveError::Read {
        path: path.to_owned(),
        source,
    })?;
    let instance: BuildingInstance =
        serde_json::from_str(&text).map_err(|err| SolveError::Json {
            path: path.to_owned(),
            line: err.line(),
            column: err.column(),
            message: err.to_string(),
        })?;
    let clock = Instant::now();
    let solution = instance
        .solve(&mut Sqp::new())
        .map_err(|message| SolveError::Invalid {
            path: path.to_owned(),
            message,
        })?;
    let solve_time_s = clock.elapsed().as_secs_f64();
    Ok(SolveReport {
        status: solution.sqp.termination,
        iterations: solution.sqp.iterations,
        qp_iterations: solution.sqp.qp_iterations,
        cost: solution.sqp.cost,
        violation: solution.sqp.violation,
        flows_kg_s: solution.flows_kg_s,
        plan: solution.sqp.z,
        solve_time_s,
    })
}
