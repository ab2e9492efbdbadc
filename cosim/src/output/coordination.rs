//! `coordination.csv`: the per-round log of a DMPC run's coordination
//! (SPEC §3.3, §5.4, §6.3), one row per round of every decision:
//!
//! | column | meaning |
//! |---|---|
//! | `time` | t_k of the decision \[s\] |
//! | `round` | round at that step, from 1 |
//! | … | the method's own values: ADMM's `r_T`, `r_m` (primal residuals ‖r‖₂ \[K\], [kg/s]), `s_T`, `s_m` (dual residuals), `delta_T`, `delta_m` (penalties); ALADIN's `r_T`, `r_m` (the local solutions' mismatch), `s_T`, `s_m` (dual residuals ρ‖y − z‖), `sigma` (the coupled step's Levenberg term), `accepted` (0: rejected, the last accepted step retaken), `sweeps` (interior-point iterations of the coupled QP), `regularized` (pivots convexified), `sqp_max` (most SQP iterations of a local step), `bytes_per_edge` (sent along one edge in the round) |
//!
//! For ADMM the same rows are also written as `admm.csv` with an
//! `iteration` column (the paper's name). Deterministic (no wall-clock
//! figure), like `results.csv`; and the per-step summary
//! ([`CoordinationStep`], [`CoordinationSummary`]) that the convergence
//! plot and `summary.json` show.

use std::path::Path;

use controller::dmpc::CoordinationReport;
use serde::Serialize;

use super::{CsvLog, OutputError};

/// A per-round log, written step by step.
#[derive(Debug)]
pub struct CoordinationLog {
    csv: CsvLog,
    width: usize,
}

impl CoordinationLog {
    /// Creates `path` with the header `time`, `first` (the round's name),
    /// then `columns`.
    pub fn create(
        path: &Path,
        first: &str,
        columns: &[&str],
    ) -> Result<CoordinationLog, OutputError> {
        let header: Vec<String> = ["time", first]
            .iter()
            .chain(columns)
            .map(|c| (*c).to_owned())
            .collect();
        Ok(CoordinationLog {
            csv: CsvLog::create(path, &header)?,
            width: columns.len(),
        })
    }

    /// Writes every round of the decision at `time_s`.
    pub fn write(&mut self, time_s: f64, report: &CoordinationReport) -> Result<(), OutputError> {
        for (i, values) in report.rounds.iter().enumerate() {
            // Round counts are far below 2^53: the conversion is exact.
            let mut row = vec![Some(time_s), Some((i + 1) as f64)];
            row.extend((0..self.width).map(|c| values.get(c).copied()));
            self.csv.write_row(&row)?;
        }
        Ok(())
    }
}

/// One decision's coordination outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationStep {
    /// t_k \[s\].
    pub time_s: f64,
    /// Rounds done.
    pub rounds: usize,
    /// Whether the stopping rule held before the round limit.
    pub converged: bool,
    /// Final mismatch of the temperature couplings \[K\].
    pub primal_temp_k: f64,
    /// Final mismatch of the flow couplings [kg/s].
    pub primal_flow_kg_s: f64,
}

impl CoordinationStep {
    /// The summary of `report`, the decision at `time_s`.
    pub fn of(time_s: f64, report: &CoordinationReport) -> CoordinationStep {
        CoordinationStep {
            time_s,
            rounds: report.round_count(),
            converged: report.converged(),
            primal_temp_k: report.last("r_T"),
            primal_flow_kg_s: report.last("r_m"),
        }
    }
}

/// The coordination over a run, in `summary.json` (SPEC §5.4).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoordinationSummary {
    /// The method (`admm`, `aladin`).
    pub method: String,
    /// Decisions made.
    pub steps: usize,
    /// Mean rounds per step.
    pub mean_rounds: f64,
    /// Largest round count of a step.
    pub max_rounds: usize,
    /// Fraction of steps where the stopping rule held before the limit.
    pub converged_fraction: f64,
    /// The same over the steps from t = 1 h on.
    pub converged_fraction_after_first_hour: f64,
    /// Mean rounds from t = 1 h on.
    pub mean_rounds_after_first_hour: f64,
}

impl CoordinationSummary {
    /// The summary of `steps` of `method` (None when there are none).
    pub fn of(method: &str, steps: &[CoordinationStep]) -> Option<CoordinationSummary> {
        if steps.is_empty() {
            return None;
        }
        let mean = |s: &[&CoordinationStep]| {
            if s.is_empty() {
                f64::NAN
            } else {
                s.iter().map(|x| x.rounds as f64).sum::<f64>() / s.len() as f64
            }
        };
        let converged = |s: &[&CoordinationStep]| {
            if s.is_empty() {
                f64::NAN
            } else {
                s.iter().filter(|x| x.converged).count() as f64 / s.len() as f64
            }
        };
        let all: Vec<&CoordinationStep> = steps.iter().collect();
        let late: Vec<&CoordinationStep> = steps.iter().filter(|s| s.time_s >= 3600.0).collect();
        Some(CoordinationSummary {
            method: method.to_owned(),
            steps: steps.len(),
            mean_rounds: mean(&all),
            max_rounds: steps.iter().map(|s| s.rounds).max().unwrap_or(0),
            converged_fraction: converged(&all),
            converged_fraction_after_first_hour: converged(&late),
            mean_rounds_after_first_hour: mean(&late),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(time_s: f64, rounds: usize, converged: bool) -> CoordinationStep {
        CoordinationStep {
            time_s,
            rounds,
            converged,
            primal_temp_k: 0.1,
            primal_flow_kg_s: 0.01,
        }
    }

    #[test]
    fn the_summary_counts_steps_after_the_first_hour_apart() {
        assert_eq!(CoordinationSummary::of("admm", &[]), None);
        let s = CoordinationSummary::of(
            "admm",
            &[
                step(0.0, 30, false),
                step(3600.0, 10, true),
                step(4500.0, 20, false),
                step(5400.0, 12, true),
            ],
        )
        .expect("steps");
        assert_eq!(s.steps, 4);
        assert_eq!(s.max_rounds, 30);
        approx::assert_relative_eq!(s.mean_rounds, 18.0);
        approx::assert_relative_eq!(s.converged_fraction, 0.5);
        approx::assert_relative_eq!(s.converged_fraction_after_first_hour, 2.0 / 3.0);
        approx::assert_relative_eq!(s.mean_rounds_after_first_hour, 14.0);
    }
}
