//! `dhn solve`: one NMPC problem from a JSON instance (as written by `dhn
//! run --dump-instances`: a DecMPC building problem, or a CMPC network
//! problem), solved and reported.

use std::path::{Path, PathBuf};
use std::time::Instant;

use controller::nmpc::{Sqp, SqpResult, Termination};
use controller::{BuildingInstance, CmpcInstance};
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
    /// The planned flows u_0..u_{K−1} [kg/s] (of a CMPC instance: every
    /// building's first move).
    pub flows_kg_s: Vec<f64>,
    /// The whole plan z = [x_1..x_K, u_0..u_{K−1}].
    pub plan: Vec<f64>,
    /// Wall-clock time of the solve \[s\].
    pub solve_time_s: f64,
}

/// The most an instance file may hold: 16 MiB (`--dump-instances` writes
/// a few kB per problem).
pub const MAX_INSTANCE_FILE_BYTES: u64 = 16 * models::file::MIB;

/// Reads (a regular file of at most [`MAX_INSTANCE_FILE_BYTES`]), checks
/// (a building instance by [`BuildingInstance::validate`], a CMPC
/// instance's network as a network file), solves and reports the instance
/// in `path`.
pub fn solve_instance(path: &Path) -> Result<SolveReport, SolveError> {
    let text =
        models::file::read_bounded_text(path, MAX_INSTANCE_FILE_BYTES).map_err(|source| {
            SolveError::Read {
                path: path.to_owned(),
                source,
            }
        })?;
    let json_error = |err: serde_json::Error| SolveError::Json {
        path: path.to_owned(),
        line: err.line(),
        column: err.column(),
        message: err.to_string(),
    };
    if is_cmpc_instance(&text) {
        let instance: CmpcInstance = serde_json::from_str(&text).map_err(json_error)?;
        // As a network file is checked.
        instance
            .network
            .validate()
            .map_err(|e| SolveError::Invalid {
                path: path.to_owned(),
                message: format!("network: {e}"),
            })?;
        return solve_cmpc(path, &instance);
    }
    let instance: BuildingInstance = serde_json::from_str(&text).map_err(json_error)?;
    let clock = Instant::now();
    let solution = instance
        .solve(&mut Sqp::new())
        .map_err(|e| SolveError::Invalid {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
    let solve_time_s = clock.elapsed().as_secs_f64();
    Ok(SolveReport::of(
        solution.sqp,
        solution.flows_kg_s,
        solve_time_s,
    ))
}

/// Whether the instance's top-level object names a network (a CMPC
/// instance) rather than one building.
fn is_cmpc_instance(text: &str) -> bool {
    serde_json::from_str::<serde_json::Map<String, serde_json::Value>>(text)
        .is_ok_and(|o| o.contains_key("network"))
}

/// Solves a CMPC instance; the flows reported are every building's first
/// move, the plan the stacked plan of every building.
fn solve_cmpc(path: &Path, instance: &CmpcInstance) -> Result<SolveReport, SolveError> {
    let clock = Instant::now();
    let solution = instance
        .solve(&mut Sqp::new())
        .map_err(|e| SolveError::Invalid {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
    let solve_time_s = clock.elapsed().as_secs_f64();
    let flows_kg_s = solution.user_flows_kg_s.iter().map(|f| f[0]).collect();
    Ok(SolveReport::of(solution.sqp, flows_kg_s, solve_time_s))
}

impl SolveReport {
    fn of(sqp: SqpResult, flows_kg_s: Vec<f64>, solve_time_s: f64) -> Self {
        SolveReport {
            status: sqp.termination,
            iterations: sqp.iterations,
            qp_iterations: sqp.qp_iterations,
            cost: sqp.cost,
            violation: sqp.violation,
            flows_kg_s,
            plan: sqp.z,
            solve_time_s,
        }
    }
}
