//! Tuning of DMPC and CMPC (SPEC §3.3, §3.4): the building cost weights,
//! the producer rate limits, and the ADMM settings of both variants.

use serde::{Deserialize, Serialize};

use super::coordination::Coordination;
use crate::building::check_horizon_steps;
use crate::error::{at_least, positive, ControllerError};
use crate::nmpc::{Discretization, SqpSettings, MAX_SQP_ITERATIONS};

/// Cost weights of a building's DMPC problem (paper Table III and the
/// authors' code). Each loss weight is multiplied by the segment's h A.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DmpcWeights {
    /// Comfort weight Q_d on (T_b − T_set)².
    pub comfort: f64,
    /// Loss weight Q_loss on the supply main segment F.
    pub loss_supply: f64,
    /// Loss weight Q_loss on the hot service pipe S1.
    pub loss_service_supply: f64,
    /// Loss weight Q_loss on the cold service pipe S3.
    pub loss_service_return: f64,
    /// Loss weight Q_loss on the return main segment R.
    pub loss_return: f64,
    /// User flow weight R_U on ṁ_U².
    pub user_flow: f64,
    /// Bypass flow weight R_B on ṁ_B² (the last building).
    pub bypass_flow: f64,
}

impl Default for DmpcWeights {
    fn default() -> Self {
        DmpcWeights {
            comfort: 2e5,
            loss_supply: 0.01,
            loss_service_supply: 0.01,
            loss_service_return: 0.1,
            loss_return: 0.8,
            user_flow: 20.0,
            bypass_flow: 3e4,
        }
    }
}

/// The producer's rate limits (SPEC §3.1): |ΔT_HP| and |Δṁ_HP| per step,
/// against the previously applied value and between successive moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RateLimits {
    /// Whether the limits are imposed.
    pub enabled: bool,
    /// Largest supply temperature change per step \[K\].
    pub supply_temp_k: f64,
    /// Largest producer flow change per step [kg/s].
    pub flow_kg_s: f64,
}

impl Default for RateLimits {
    fn default() -> Self {
        RateLimits {
            enabled: true,
            supply_temp_k: 4.0,
            flow_kg_s: 2.0,
        }
    }
}

/// How the multipliers are updated, λ ← λ + α r.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DualStep {
    /// Standard ADMM: α = δ of the quantity's class.
    Penalty,
    /// A fixed step per class (the paper's α_T, α_ṁ).
    Fixed {
        /// α for temperatures.
        temp: f64,
        /// α for flows.
        flow: f64,
    },
}

/// Residual balancing (Boyd et al. 2011, §3.4.1) on normalized residuals
/// r̂ = ‖r‖/ε_pri, ŝ = ‖s‖/ε_dual, per class: δ ← τ δ if r̂ > μ ŝ, δ ← δ/τ
/// if ŝ > μ r̂; and a stall safeguard: δ ← τ δ when ‖r‖ has not fallen
/// below θ times its previous value (while the primal test fails).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Balancing {
    /// Imbalance ratio μ that triggers a change.
    pub mu: f64,
    /// Change factor τ.
    pub tau: f64,
    /// Stall ratio θ.
    pub stall: f64,
    /// δ stays within [δ_0 / cap, δ_0 · cap] of its initial value.
    pub cap: f64,
}

impl Default for Balancing {
    fn default() -> Self {
        Balancing {
            mu: 10.0,
            tau: 2.0,
            stall: 0.9,
            cap: 1e3,
        }
    }
}

/// When ADMM stops (before the iteration limit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Stopping {
    /// Per class with p coupled entries: ‖r‖₂ ≤ √p ε_abs + ε_rel max(‖x_u‖₂,
    /// ‖x_d‖₂) and s = δ ‖Δ downstream copies‖₂ ≤ √p ε_dual + ε_dual,rel ‖λ‖₂.
    PrimalDual {
        /// ε_abs of temperatures \[K\].
        abs_temp_k: f64,
        /// ε_abs of flows [kg/s].
        abs_flow_kg_s: f64,
        /// ε_rel of temperatures.
        rel_temp: f64,
        /// ε_rel of flows.
        rel_flow: f64,
        /// Absolute dual tolerance per entry (cost units per variable unit).
        dual_abs: f64,
        /// Relative dual tolerance (fraction of ‖λ‖₂).
        dual_rel: f64,
    },
    /// The paper's: Σ over edges of ‖r‖₂ below a bound per class.
    PrimalSum {
        /// Bound on the temperature residuals \[K\].
        temp_k: f64,
        /// Bound on the flow residuals [kg/s].
        flow_kg_s: f64,
    },
}

/// ADMM settings (SPEC §3.3). [`Default`] is the converging variant;
/// [`AdmmSettings::paper`] the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdmmSettings {
    /// Initial penalty δ_T of temperature couplings.
    pub penalty_temp: f64,
    /// Initial penalty δ_ṁ of flow couplings.
    pub penalty_flow: f64,
    /// Multiplier update.
    pub dual_step: DualStep,
    /// Penalty adaptation; None keeps δ fixed.
    pub balancing: Option<Balancing>,
    /// Stopping rule.
    pub stopping: Stopping,
    /// Iteration limit i_max per time step.
    pub max_iterations: usize,
    /// SQP iterations of a subproblem per ADMM iteration. A subproblem need
    /// not be solved exactly within ADMM: the next ADMM iteration continues
    /// from its plan (inexact ADMM). Two cost little in accuracy (the paper
    /// scenarios' ADMM statistics and the CMPC gap are unchanged) and keep
    /// the slow subproblem from dominating the time.
    #[serde(default = "default_subproblem_iterations")]
    pub subproblem_iterations: usize,
}

fn default_subproblem_iterations() -> usize {
    2
}

impl Default for AdmmSettings {
    fn default() -> Self {
        AdmmSettings {
            penalty_temp: 1.5e3,
            penalty_flow: 6e3,
            dual_step: DualStep::Penalty,
            balancing: Some(Balancing::default()),
            stopping: Stopping::PrimalDual {
                abs_temp_k: 0.05,
                abs_flow_kg_s: 0.02,
                rel_temp: 0.0,
                rel_flow: 0.01,
                dual_abs: 100.0,
                dual_rel: 0.01,
            },
            max_iterations: 30,
            subproblem_iterations: default_subproblem_iterations(),
        }
    }
}

impl AdmmSettings {
    /// The paper's tuning (a penalty method with α ≪ δ, SPEC §3.3).
    pub fn paper() -> Self {
        AdmmSettings {
            penalty_temp: 1.5e5,
            penalty_flow: 6e5,
            dual_step: DualStep::Fixed {
                temp: 0.05,
                flow: 0.2,
            },
            balancing: None,
            stopping: Stopping::PrimalSum {
                temp_k: 0.17,
                flow_kg_s: 0.03,
            },
            max_iterations: 60,
            subproblem_iterations: default_subproblem_iterations(),
        }
    }

    /// Checks the settings; names the offending field.
    pub fn validate(&self) -> Result<(), ControllerError> {
        positive("penalty_temp", self.penalty_temp)?;
        positive("penalty_flow", self.penalty_flow)?;
        count(
            "subproblem_iterations",
            self.subproblem_iterations,
            MAX_SQP_ITERATIONS,
        )?;
        count("max_iterations", self.max_iterations, MAX_ROUNDS)?;
        if let DualStep::Fixed { temp, flow } = self.dual_step {
            positive("dual_step.temp", temp)?;
            positive("dual_step.flow", flow)?;
        }
        if let Some(b) = self.balancing {
            above_one("balancing.mu", b.mu, false)?;
            above_one("balancing.tau", b.tau, false)?;
            if !(b.stall.is_finite() && b.stall > 0.0 && b.stall <= 1.0) {
                return Err(ControllerError::invalid(
                    "balancing.stall",
                    b.stall,
                    "a number in (0, 1]",
                ));
            }
            above_one("balancing.cap", b.cap, true)?;
        }
        match self.stopping {
            Stopping::PrimalDual {
                abs_temp_k,
                abs_flow_kg_s,
                rel_temp,
                rel_flow,
                dual_abs,
                dual_rel,
            } => {
                positive("stopping.abs_temp_k", abs_temp_k)?;
                positive("stopping.abs_flow_kg_s", abs_flow_kg_s)?;
                at_least("stopping.rel_temp", rel_temp, 0.0)?;
                at_least("stopping.rel_flow", rel_flow, 0.0)?;
                positive("stopping.dual_abs", dual_abs)?;
                at_least("stopping.dual_rel", dual_rel, 0.0)?;
            }
            Stopping::PrimalSum { temp_k, flow_kg_s } => {
                positive("stopping.temp_k", temp_k)?;
                positive("stopping.flow_kg_s", flow_kg_s)?;
            }
        }
        Ok(())
    }
}

/// The largest number of coordination rounds per time step a setting may
/// ask for.
pub const MAX_ROUNDS: usize = 10_000;

/// Checks a count in 1..=max.
pub(crate) fn count(field: &str, value: usize, max: usize) -> Result<(), ControllerError> {
    if (1..=max).contains(&value) {
        Ok(())
    } else {
        Err(ControllerError::invalid(
            field,
            value,
            format!("an integer from 1 to {max}"),
        ))
    }
}

/// Checks v > 1 (or ≥ 1 when `inclusive`), finite.
fn above_one(field: &str, v: f64, inclusive: bool) -> Result<(), ControllerError> {
    let ok = v.is_finite() && if inclusive { v >= 1.0 } else { v > 1.0 };
    if ok {
        Ok(())
    } else {
        let bound = if inclusive { ">= 1" } else { "> 1" };
        Err(ControllerError::invalid(
            field,
            v,
            format!("a finite number {bound}"),
        ))
    }
}

/// Tuning of DMPC (and of CMPC, which ignores [`DmpcTuning::coordination`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DmpcTuning {
    /// Cost weights.
    pub weights: DmpcWeights,
    /// Producer rate limits.
    pub rate_limits: RateLimits,
    /// Horizon K \[steps\].
    pub horizon_steps: usize,
    /// Discretization of the prediction models.
    pub discretization: Discretization,
    /// SQP settings of every NLP solve (a DMPC subproblem's iterations per
    /// ADMM iteration are capped by `admm.subproblem_iterations`).
    pub sqp: SqpSettings,
    /// How the buildings are coordinated (DMPC; CMPC ignores it).
    pub coordination: Coordination,
    /// CMPC: a solve that stops short of converging is tried again from
    /// the t = 0 guess and from every valve closed, and the cheapest
    /// usable plan kept (the NLP is multimodal, SPEC §3.4). Off by
    /// default, which keeps the paper's CMPC runs as they were; on
    /// DESTEST-16 of paper buildings it cut the night's worst discomfort
    /// from 34.9 to 21.1 K h (the t = 0 guess) and to 16.2 (both).
    pub second_start: bool,
}

impl Default for DmpcTuning {
    fn default() -> Self {
        DmpcTuning {
            weights: DmpcWeights::default(),
            rate_limits: RateLimits::default(),
            horizon_steps: 4,
            discretization: Discretization::ImplicitEuler,
            sqp: SqpSettings::default(),
            coordination: Coordination::default(),
            second_start: false,
        }
    }
}

impl DmpcTuning {
    /// Checks the tuning; names the offending field (`weights.comfort`,
    /// `sqp.tolerance`, `admm.max_iterations`, …).
    pub fn validate(&self) -> Result<(), ControllerError> {
        let w = &self.weights;
        for (name, v) in [
            ("comfort", w.comfort),
            ("loss_supply", w.loss_supply),
            ("loss_service_supply", w.loss_service_supply),
            ("loss_service_return", w.loss_service_return),
            ("loss_return", w.loss_return),
            ("user_flow", w.user_flow),
            ("bypass_flow", w.bypass_flow),
        ] {
            at_least(name, v, 0.0).map_err(|e| e.within("weights"))?;
        }
        let r = &self.rate_limits;
        for (name, v) in [
            ("supply_temp_k", r.supply_temp_k),
            ("flow_kg_s", r.flow_kg_s),
        ] {
            positive(name, v).map_err(|e| e.within("rate_limits"))?;
        }
        check_horizon_steps(self.horizon_steps)?;
        self.sqp.validate().map_err(|e| e.within("sqp"))?;
        self.coordination
            .validate()
            .map_err(|e| e.within("coordination"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_variants_are_valid_and_bad_fields_are_named() {
        assert!(DmpcTuning::default().validate().is_ok());
        assert!(AdmmSettings::paper().validate().is_ok());
        let mut s = AdmmSettings {
            penalty_temp: -1.0,
            ..AdmmSettings::default()
        };
        assert!(s
            .validate()
            .expect_err("invalid")
            .to_string()
            .contains("penalty_temp"));
        s = AdmmSettings {
            max_iterations: 0,
            ..AdmmSettings::default()
        };
        assert!(s
            .validate()
            .expect_err("invalid")
            .to_string()
            .contains("max_iterations"));
        s.max_iterations = 30;
        s.balancing = Some(Balancing {
            tau: 1.0,
            ..Balancing::default()
        });
        assert!(s
            .validate()
            .expect_err("invalid")
            .to_string()
            .contains("tau"));
        s = AdmmSettings::paper();
        s.dual_step = DualStep::Fixed {
            temp: 0.05,
            flow: f64::NAN,
        };
        assert!(s
            .validate()
            .expect_err("invalid")
            .to_string()
            .contains("dual_step.flow"));
        let mut t = DmpcTuning::default();
        t.weights.loss_return = f64::INFINITY;
        assert!(t
            .validate()
            .expect_err("invalid")
            .to_string()
            .contains("loss_return"));
        t = DmpcTuning::default();
        t.rate_limits.flow_kg_s = 0.0;
        assert!(t
            .validate()
            .expect_err("invalid")
            .to_string()
            .contains("rate_limits.flow_kg_s"));
    }
}
