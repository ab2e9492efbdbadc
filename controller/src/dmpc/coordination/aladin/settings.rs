//! ALADIN's settings and their checks.

use serde::{Deserialize, Serialize};

use crate::dmpc::tuning::count;
use crate::error::{positive, ControllerError};

/// ALADIN's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AladinSettings {
    /// Proximal weight ρ_T of the temperature inputs (copies of the
    /// neighbours' temperatures) [cost/K²].
    pub proximal_temp: f64,
    /// Proximal weight ρ_ṁ of the flow inputs [cost/(kg/s)²].
    pub proximal_flow: f64,
    /// The coupled step's slack penalty μ per squared level of the
    /// network's depth D, the longest chain of buildings from a leaf to
    /// the root: μ = this × D². A slack on each of a chain's D edges
    /// softens the coupling once more, so μ must grow with D; measured,
    /// grown as D it was too soft on long lines and right on shallow
    /// trees: `line-100` took 2127 Newton systems at 3e6 (3e4 D), 1565
    /// at 3e7, 1515 at 7.5e7 (this D²) and 1381 at 1e9, while `tree-40`
    /// (D = 4) took 2840 at 1.2e5 (this D²) and 3683–5800 at
    /// 2.4e5–1.2e6.
    pub slack_penalty_per_depth_squared: f64,
    /// The slack penalty μ itself, instead of
    /// `slack_penalty_per_depth_squared` × D² (large: the couplings nearly
    /// hard).
    pub slack_penalty: Option<f64>,
    /// Stopping: the mismatch and the displacement per coupled temperature
    /// entry \[K\].
    pub tolerance_temp_k: f64,
    /// Stopping: the same per flow entry [kg/s].
    pub tolerance_flow_kg_s: f64,
    /// Stopping: the dual residual ρ ‖y − z‖ per coupled entry (cost per
    /// unit of the quantity).
    pub tolerance_dual: f64,
    /// Stopping: the dual residual's tolerance relative to ‖λ‖ per class.
    pub tolerance_dual_rel: f64,
    /// The most rounds of one time step.
    pub max_rounds: usize,
    /// The Levenberg term σ I a rejected round's step is retaken with, at
    /// first (then ×10 per rejection; ÷10 after every accepted round that
    /// lowered the level, back to 0 below this) [cost per unit²]. Under σ
    /// the multipliers move by `levenberg_start` / σ of their step, so a σ
    /// kept until a round cut the level by 4 (as before) left the rounds
    /// creeping at 0.9 a round once they were accepted: the street of 1000
    /// at step 0 30 rounds unconverged, now 10.
    pub levenberg_start: f64,
    /// The largest σ: beyond it the rounds stop (the best round stands).
    pub levenberg_max: f64,
    /// The iteration limit of a local step's SQP (the tuning's
    /// `sqp.max_iterations` is ADMM's and CMPC's). At 100 instead of 30
    /// the junctions among demand substations of DESTEST-16 (half its
    /// houses demands) stop failing their local steps in the morning, but
    /// the all-building day does worse (89 % of its steps within 1 % of
    /// the optimum instead of 96 %, worst discomfort 29.7 K h instead of
    /// 16.9): 30 stays the default.
    pub local_max_iterations: usize,
    /// After a time step whose rounds did not converge, the next starts
    /// every building cold (SPEC §3.3's t = 0 guess, multipliers zero)
    /// instead of from the shifted plans and multipliers, which such a
    /// step leaves mismatched (temperature copies hundreds of kelvin
    /// apart). On DESTEST-16's houses, where the coordination fails while
    /// no water flows from 18:00, warm starts from those steps kept it
    /// failing until midnight (worst discomfort 36.4 K h, 74 % of the
    /// steps converged); starting cold it converges again once the
    /// valves open (16.24 K h against CMPC's 16.2, 95 %).
    pub restart_after_failure: bool,
    /// The coupled step eliminates the mass balances of the buildings at
    /// the ends of branches once per QP (their step on the inputs the
    /// balances leave free) instead of holding them as rows of every
    /// Newton system's pivot. The balances then hold exactly, and a
    /// consumer's pivot has 16 rows on 8 inputs instead of 28 on 20: the
    /// street of 1000's later steps took 2.96–3.03 s instead of about
    /// 3.9, `street-300`'s run 30 s of controller time instead of 38, with
    /// the same rounds and discomfort. Off by default: on `destest/
    /// mixed-24h` the slightly different steps moved the evening (17:00–
    /// 19:30) into the round limit, 92 % of the steps within 1 % of CMPC
    /// instead of 99 %.
    pub eliminate_balances: bool,
}

impl Default for AladinSettings {
    fn default() -> Self {
        AladinSettings {
            proximal_temp: 1e5,
            proximal_flow: 1e5,
            slack_penalty_per_depth_squared: 7.5e3,
            slack_penalty: None,
            tolerance_temp_k: 0.005,
            tolerance_flow_kg_s: 0.0025,
            tolerance_dual: 100.0,
            tolerance_dual_rel: 0.0,
            max_rounds: 30,
            levenberg_start: 1e2,
            levenberg_max: 1e9,
            local_max_iterations: 30,
            restart_after_failure: true,
            eliminate_balances: false,
        }
    }
}

impl AladinSettings {
    /// Checks the settings; errors name the field.
    pub fn validate(&self) -> Result<(), ControllerError> {
        for (name, v) in [
            ("proximal_temp", self.proximal_temp),
            ("proximal_flow", self.proximal_flow),
            (
                "slack_penalty_per_depth_squared",
                self.slack_penalty_per_depth_squared,
            ),
            ("tolerance_temp_k", self.tolerance_temp_k),
            ("tolerance_flow_kg_s", self.tolerance_flow_kg_s),
            ("tolerance_dual", self.tolerance_dual),
            ("levenberg_start", self.levenberg_start),
            ("levenberg_max", self.levenberg_max),
        ] {
            positive(name, v)?;
        }
        if let Some(mu) = self.slack_penalty {
            positive("slack_penalty", mu)?;
        }
        if !(self.tolerance_dual_rel >= 0.0 && self.tolerance_dual_rel.is_finite()) {
            return Err(ControllerError::invalid(
                "tolerance_dual_rel",
                self.tolerance_dual_rel,
                "a finite number >= 0",
            ));
        }
        if self.levenberg_max < self.levenberg_start {
            return Err(ControllerError::invalid(
                "levenberg_max",
                self.levenberg_max,
                "a number at least levenberg_start",
            ));
        }
        count(
            "max_rounds",
            self.max_rounds,
            crate::dmpc::tuning::MAX_ROUNDS,
        )?;
        count(
            "local_max_iterations",
            self.local_max_iterations,
            crate::nmpc::MAX_SQP_ITERATIONS,
        )
    }
}
