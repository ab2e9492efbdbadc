//! Tuning of DMPC and CMPC (SPEC §3.3, §3.4): the building cost weights,
//! the producer rate limits, and the ADMM settings of both variants.

use serde::{Deserialize, Serialize};

use crate::nmpc::{Discretization, SqpSettings};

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
    /// Largest supply temperature change per step [K].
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
        /// ε_abs of temperatures [K].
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
        /// Bound on the temperature residuals [K].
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
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("admm.{name} = {v}: expected a finite number > 0"))
            }
        };
        let non_negative = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("admm.{name} = {v}: expected a finite number >= 0"))
            }
        };
        positive("penalty_temp", self.penalty_temp)?;
        positive("penalty_flow", self.penalty_flow)?;
        if self.subproblem_iterations == 0 {
            return Err("admm.subproblem_iterations = 0: expected at least 1".to_owned());
        }
        if self.max_iterations == 0 {
            return Err("admm.max_iterations = 0: expected at least 1".to_owned());
        }
        if let DualStep::Fixed { temp, flow } = self.dual_step {
            positive("dual_step.temp", temp)?;
            positive("dual_step.flow", flow)?;
        }
        if let Some(b) = self.balancing {
            if !(b.mu.is_finite() && b.mu > 1.0) {
                return Err(format!("admm.balancing.mu = {}: expected > 1", b.mu));
            }
            if !(b.tau.is_finite() && b.tau > 1.0) {
                return Err(format!("admm.balancing.tau = {}: expected > 1", b.tau));
            }
            if !(b.stall.is_finite() && b.stall > 0.0 && b.stall <= 1.0) {
                return Err(format!(
                    "admm.balancing.stall = {}: expected a number in (0, 1]",
                    b.stall
                ));
            }
            if !(b.cap.is_finite() && b.cap >= 1.0) {
                return Err(format!("admm.balancing.cap = {}: expected >= 1", b.cap));
            }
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
                non_negative("stopping.rel_temp", rel_temp)?;
                non_negative("stopping.rel_flow", rel_flow)?;
                positive("stopping.dual_abs", dual_abs)?;
                non_negative("stopping.dual_rel", dual_rel)?;
            }
            Stopping::PrimalSum { temp_k, flow_kg_s } => {
                positive("stopping.temp_k", temp_k)?;
                positive("stopping.flow_kg_s", flow_kg_s)?;
            }
        }
        Ok(())
    }
}

/// Tuning of DMPC (and of CMPC, which ignores [`DmpcTuning::admm`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DmpcTuning {
    /// Cost weights.
    pub weights: DmpcWeights,
    /// Producer rate limits.
    pub rate_limits: RateLimits,
    /// Horizon K [steps].
    pub horizon_steps: usize,
    /// Discretization of the prediction models.
    pub discretization: Discretization,
    /// SQP settings of every NLP solve (a DMPC subproblem's iterations per
    /// ADMM iteration are capped by `admm.subproblem_iterations`).
    pub sqp: SqpSettings,
    /// ADMM settings.
    pub admm: AdmmSettings,
}

impl Default for DmpcTuning {
    fn default() -> Self {
        DmpcTuning {
            weights: DmpcWeights::default(),
            rate_limits: RateLimits::default(),
            horizon_steps: 4,
            discretization: Discretization::ImplicitEuler,
            sqp: SqpSettings::default(),
            admm: AdmmSettings::default(),
        }
    }
}

impl DmpcTuning {
    /// Checks the tuning; names the offending field.
    pub fn validate(&self) -> Result<(), String> {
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
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "weights.{name} = {v}: expected a finite number >= 0"
                ));
            }
        }
        let r = &self.rate_limits;
        for (name, v) in [
            ("supply_temp_k", r.supply_temp_k),
            ("flow_kg_s", r.flow_kg_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "rate_limits.{name} = {v}: expected a finite number > 0"
                ));
            }
        }
        if self.horizon_steps == 0 {
            return Err("horizon_steps = 0: expected at least 1".to_owned());
        }
        self.sqp.validate()?;
        self.admm.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_variants_are_valid_and_bad_fields_are_named() {
        assert_eq!(DmpcTuning::default().validate(), Ok(()));
        assert_eq!(AdmmSettings::paper().validate(), Ok(()));
        let mut s = AdmmSettings {
            penalty_temp: -1.0,
            ..AdmmSettings::default()
        };
        assert!(s.validate().expect_err("invalid").contains("penalty_temp"));
        s = AdmmSettings {
            max_iterations: 0,
            ..AdmmSettings::default()
        };
        assert!(s
            .validate()
            .expect_err("invalid")
            .contains("max_iterations"));
        s.max_iterations = 30;
        s.balancing = Some(Balancing {
            tau: 1.0,
            ..Balancing::default()
        });
        assert!(s.validate().expect_err("invalid").contains("tau"));
        s = AdmmSettings::paper();
        s.dual_step = DualStep::Fixed {
            temp: 0.05,
            flow: f64::NAN,
        };
        assert!(s
            .validate()
            .expect_err("invalid")
            .contains("dual_step.flow"));
        let mut t = DmpcTuning::default();
        t.weights.loss_return = f64::INFINITY;
        assert!(t.validate().expect_err("invalid").contains("loss_return"));
        t = DmpcTuning::default();
        t.rate_limits.flow_kg_s = 0.0;
        assert!(t
            .validate()
            .expect_err("invalid")
            .contains("rate_limits.flow_kg_s"));
    }
}
