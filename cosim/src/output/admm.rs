//! `admm.csv`: the residual and penalty history of every ADMM iteration of
//! a DMPC run (SPEC §3.3, §5.4), one row per iteration:
//!
//! | column | meaning |
//! |---|---|
//! | `time` | t_k of the decision [s] |
//! | `iteration` | ADMM iteration at that step, from 1 |
//! | `r_T`, `r_m` | primal residuals ‖r‖₂ of the temperature [K] and flow [kg/s] couplings |
//! | `s_T`, `s_m` | dual residuals s = δ ‖Δ downstream copies‖₂ per class |
//! | `delta_T`, `delta_m` | penalties δ used in that iteration |
//!
//! Deterministic (no wall-clock figure), like `results.csv`; and the
//! per-step summary ([`AdmmStep`], [`AdmmSummary`]) that the convergence
//! plot and `summary.json` show.

use std::path::Path;

use controller::dmpc::{AdmmReport, AdmmTermination};
use serde::Serialize;

use super::{CsvLog, OutputError};

/// The columns of `admm.csv`.
pub const ADMM_COLUMNS: [&str; 8] = [
    "time",
    "iteration",
    "r_T",
    "r_m",
    "s_T",
    "s_m",
    "delta_T",
    "delta_m",
];

/// `admm.csv`, written step by step.
#[derive(Debug)]
pub struct AdmmLog {
    csv: CsvLog,
}

impl AdmmLog {
    /// Creates `path` and writes the header.
    pub fn create(path: &Path) -> Result<AdmmLog, OutputError> {
        let header: Vec<String> = ADMM_COLUMNS.iter().map(|c| (*c).to_owned()).collect();
        Ok(AdmmLog {
            csv: CsvLog::create(path, &header)?,
        })
    }

    /// Writes every iteration of the decision at `time_s`.
    pub fn write(&mut self, time_s: f64, report: &AdmmReport) -> Result<(), OutputError> {
        for r in &report.history {
            // Iteration counts are far below 2^53: the conversion is exact.
            self.csv.write_row(&[
                Some(time_s),
                Some(r.iteration as f64),
                Some(r.primal_temp_k),
                Some(r.primal_flow_kg_s),
                Some(r.dual_temp),
                Some(r.dual_flow),
                Some(r.penalty_temp),
                Some(r.penalty_flow),
            ])?;
        }
        Ok(())
    }
}

/// One decision's ADMM outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdmmStep {
    /// t_k [s].
    pub time_s: f64,
    /// Iterations done.
    pub iterations: usize,
    /// Whether the stopping rule was met before i_max.
    pub converged: bool,
    /// Final primal residual of the temperature couplings [K].
    pub primal_temp_k: f64,
    /// Final primal residual of the flow couplings [kg/s].
    pub primal_flow_kg_s: f64,
}

impl AdmmStep {
    /// The summary of `report`, the decision at `time_s`.
    pub fn of(time_s: f64, report: &AdmmReport) -> AdmmStep {
        let last = report.last();
        AdmmStep {
            time_s,
            iterations: report.iterations(),
            converged: report.termination == AdmmTermination::Converged,
            primal_temp_k: last.map_or(f64::NAN, |r| r.primal_temp_k),
            primal_flow_kg_s: last.map_or(f64::NAN, |r| r.primal_flow_kg_s),
        }
    }
}

/// ADMM over a run, in `summary.json` (SPEC §5.4).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdmmSummary {
    /// Decisions made.
    pub steps: usize,
    /// Mean ADMM iterations per step.
    pub mean_iterations: f64,
    /// Largest iteration count of a step.
    pub max_iterations: usize,
    /// Fraction of steps where the stopping rule was met before i_max.
    pub converged_fraction: f64,
    /// The same over the steps from t = 1 h on (the criterion).
    pub converged_fraction_after_first_hour: f64,
    /// Mean iterations from t = 1 h on.
    pub mean_iterations_after_first_hour: f64,
}

impl AdmmSummary {
    /// The summary of `steps` (None when there are none).
    pub fn of(steps: &[AdmmStep]) -> Option<AdmmSummary> {
        if steps.is_empty() {
            return None;
        }
        let mean = |s: &[&AdmmStep]| {
            if s.is_empty() {
                f64::NAN
            } else {
                s.iter().map(|x| x.iterations as f64).sum::<f64>() / s.len() as f64
            }
        };
        let converged = |s: &[&AdmmStep]| {
            if s.is_empty() {
                f64::NAN
            } else {
                s.iter().filter(|x| x.converged).count() as f64 / s.len() as f64
            }
        };
        let all: Vec<&AdmmStep> = steps.iter().collect();
        let late: Vec<&AdmmStep> = steps.iter().filter(|s| s.time_s >= 3600.0).collect();
        Some(AdmmSummary {
            steps: steps.len(),
            mean_iterations: mean(&all),
            max_iterations: steps.iter().map(|s| s.iterations).max().unwrap_or(0),
            converged_fraction: converged(&all),
            converged_fraction_after_first_hour: converged(&late),
            mean_iterations_after_first_hour: mean(&late),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(time_s: f64, iterations: usize, converged: bool) -> AdmmStep {
        AdmmStep {
            time_s,
            iterations,
            converged,
            primal_temp_k: 0.1,
            primal_flow_kg_s: 0.01,
        }
    }

    #[test]
    fn the_summary_counts_steps_after_the_first_hour_apart() {
        assert_eq!(AdmmSummary::of(&[]), None);
        let s = AdmmSummary::of(&[
            step(0.0, 30, false),
            step(3600.0, 10, true),
            step(4500.0, 20, false),
            step(5400.0, 12, true),
        ])
        .expect("steps");
        assert_eq!(s.steps, 4);
        assert_eq!(s.max_iterations, 30);
        approx::assert_relative_eq!(s.mean_iterations, 18.0);
        approx::assert_relative_eq!(s.converged_fraction, 0.5);
        approx::assert_relative_eq!(s.converged_fraction_after_first_hour, 2.0 / 3.0);
        approx::assert_relative_eq!(s.mean_iterations_after_first_hour, 14.0);
    }
}
