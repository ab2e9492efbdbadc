//! `summary.json`: how the run ended, and its metrics (SPEC §5.4).

use std::path::Path;

use serde::Serialize;

use super::{ControllerHealth, CoordinationSummary, Metrics, OutputError};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Every step was taken.
    Completed,
    /// The run stopped at an error.
    Failed,
    /// The run was stopped by a signal (SIGINT, SIGTERM) at a
    /// communication point.
    Interrupted,
    /// The plant FMU ended the simulation before the last step
    /// (`fmi2DoStep` returned `fmi2Discard` with `fmi2Terminated`): the
    /// results up to the time it reached, then a normal end.
    #[serde(rename = "terminated_early")]
    TerminatedEarly,
}

/// Wall-clock figures of a run \[s\] (they differ from run to run).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingSummary {
    /// The whole run, from loading the FMU to the last step.
    pub total_s: f64,
    /// Mean controller time per step.
    pub controller_mean_s: f64,
    /// Largest controller time of a step.
    pub controller_max_s: f64,
    /// Mean plant time per step (setting inputs, `fmi2DoStep`, reading outputs).
    pub plant_mean_s: f64,
}

/// The summary of a run, written as `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// The scenario file.
    pub scenario: String,
    /// The controller's name.
    pub controller: String,
    /// How the run ended.
    pub status: RunStatus,
    /// The error that stopped the run, with the FMU's log lines.
    pub error: Option<String>,
    /// Steps taken.
    pub steps_done: usize,
    /// Steps of the scenario N.
    pub steps: usize,
    /// Communication step T_s \[s\].
    pub sample_time_s: f64,
    /// Simulated time reached \[s\].
    pub simulated_s: f64,
    /// Metrics over the communication points reached.
    pub metrics: Metrics,
    /// ADMM iterations and stopping of a DMPC run (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coordination: Option<CoordinationSummary>,
    /// The controller's solves, failures and fallbacks over the run.
    pub controller_health: ControllerHealth,
    /// Warnings: first what degraded the controller's decisions (see
    /// [`ControllerHealth::warnings`]), then what the FMU or the master
    /// reported.
    pub warnings: Vec<String>,
    /// Wall-clock figures.
    pub timing: TimingSummary,
}

impl RunSummary {
    /// Writes the summary as pretty JSON.
    pub fn write(&self, path: &Path) -> Result<(), OutputError> {
        let io = |source| OutputError::Io {
            path: path.to_owned(),
            source,
        };
        let mut text = serde_json::to_string_pretty(self).map_err(|e| io(e.into()))?;
        text.push('\n');
        std::fs::write(path, text).map_err(io)
    }
}
