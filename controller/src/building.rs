//! The building NMPC of DecMPC (SPEC §3.1, §3.2): one building alone, its
//! measured supply temperature held over the horizon, solved by SQP.
//!
//! States T_S1, T_S2, T_b, T_S3; input ṁ_U. Cost over the horizon (states
//! k = 1..K, inputs k = 0..K−1):
//!
//! ```text
//! Σ_k Q_d (T_b,k − T_set,k)² + Σ_k Σ_{p ∈ S1, S3} Q_loss G_p (T_p,k − T_amb,k)² + Σ_k R_U ṁ_U,k²
//! ```
//!
//! with 0 ≤ ṁ_U ≤ ṁ_U^max and temperatures ≥ 0 K. x_k is compared with
//! T_set(t_0 + k T_s) and T_amb(t_0 + k T_s); interval k uses
//! T_amb(t_0 + k T_s), held.

use models::hydraulics::max_user_flow_kg_s;
use models::thermal::Inflow;
use models::{limits, Building, BuildingCoefficients, BuildingFlows, SegmentTemps, Water};
use serde::{Deserialize, Serialize};

use crate::error::{all_finite, at_least, in_range, positive, ControllerError};
use crate::nmpc::{Discretization, Dynamics, Horizon, Sqp, SqpResult, SqpSettings, Termination};

/// Tuning of the DecMPC building problem (paper Table IV).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DecMpcTuning {
    /// Comfort weight Q_d [1/K²].
    pub comfort_weight: f64,
    /// Loss weight Q_loss on S1 and S3 (multiplied by G_p).
    pub loss_weight: f64,
    /// Flow weight R_U [s²/kg²].
    pub flow_weight: f64,
    /// Horizon K \[steps\].
    pub horizon_steps: usize,
    /// Discretization of the prediction model.
    pub discretization: Discretization,
    /// SQP settings.
    pub sqp: SqpSettings,
}

impl Default for DecMpcTuning {
    fn default() -> Self {
        DecMpcTuning {
            comfort_weight: 11.0,
            loss_weight: 1.5e-3,
            flow_weight: 0.03,
            horizon_steps: 4,
            discretization: Discretization::ImplicitEuler,
            sqp: SqpSettings::default(),
        }
    }
}

impl DecMpcTuning {
    /// Checks the tuning; errors name the field (`sqp.tolerance`, …).
    pub fn validate(&self) -> Result<(), ControllerError> {
        for (name, v) in [
            ("comfort_weight", self.comfort_weight),
            ("loss_weight", self.loss_weight),
            ("flow_weight", self.flow_weight),
        ] {
            at_least(name, v, 0.0)?;
        }
        check_horizon_steps(self.horizon_steps)?;
        self.sqp.validate().map_err(|e| e.within("sqp"))
    }
}

/// One building NMPC problem, self-contained (what `dhn solve` reads and
/// `dhn run --dump-instances` writes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuildingInstance {
    /// Water properties.
    pub water: Water,
    /// The building (its pipes and thermal data).
    pub building: Building,
    /// Sampling time T_s \[s\].
    pub sample_time_s: f64,
    /// Measured T_S1, T_S2, T_b, T_S3 at t_0 \[K\].
    pub measured_k: [f64; 4],
    /// Measured supply node temperature T_F, held over the horizon \[K\].
    pub supply_temp_k: f64,
    /// T_amb(t_0 + k T_s), k = 0..=K \[K\].
    pub ambient_k: Vec<f64>,
    /// T_set(t_0 + k T_s), k = 1..=K \[K\].
    pub setpoint_k: Vec<f64>,
    /// Tuning.
    pub tuning: DecMpcTuning,
    /// Initial guess z = [x_1..x_K, u_0..u_{K−1}] (warm start), if any.
    #[serde(default)]
    pub initial_guess: Option<Vec<f64>>,
}

/// The building's prediction model: §1.3 restricted to S1, S2, b, S3.
#[derive(Debug, Clone)]
struct BuildingModel {
    coefficients: BuildingCoefficients,
    specific_heat: f64,
    supply_temp_k: f64,
    ambient_k: Vec<f64>,
}

impl Dynamics for BuildingModel {
    fn state_count(&self) -> usize {
        4
    }

    fn input_count(&self) -> usize {
        1
    }

    fn rate(&self, k: usize, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let m_u = u[0];
        // The main segments are not part of this model: F sits at the
        // measured supply temperature with no flow through it, R is unused.
        let temps = SegmentTemps {
            supply_k: self.supply_temp_k,
            service_supply_k: x[0],
            exchanger_k: x[1],
            building_k: x[2],
            service_return_k: x[3],
            return_k: 0.0,
        };
        let none = Inflow {
            mass_flow_kg_s: 0.0,
            temp_k: 0.0,
        };
        let flows = BuildingFlows {
            supply_kg_s: 0.0,
            user_kg_s: m_u,
            return_kg_s: 0.0,
            inlet: none,
            returns: &[none],
        };
        let r = self
            .coefficients
            .rates(self.specific_heat, &temps, &flows, self.ambient_k[k]);
        dx[0] = r.service_supply_k;
        dx[1] = r.exchanger_k;
        dx[2] = r.building_k;
        dx[3] = r.service_return_k;
    }
}

/// The outcome of one building solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BuildingSolution {
    /// The SQP's result (plan z, status, iterations).
    pub sqp: SqpResult,
    /// The planned flows u_0..u_{K−1} [kg/s].
    pub flows_kg_s: Vec<f64>,
    /// ṁ_U^max of the building [kg/s].
    pub max_flow_kg_s: f64,
}

impl BuildingInstance {
    /// Checks the instance's data by the rules of a network file: the
    /// water and the building against their plausible ranges
    /// (`models::limits`, through [`Water::validate`] and
    /// [`Building::validate`]: fields named `water.…` and `building.…`),
    /// the measured and supply temperatures against the plant's states'
    /// range, the ambient and set-point temperatures against theirs, and
    /// T_s positive. (The tuning and the lengths are checked when solving.)
    pub fn validate(&self) -> Result<(), ControllerError> {
        self.water.validate("water")?;
        self.building.validate("building")?;
        positive("sample_time_s", self.sample_time_s)?;
        in_range("measured_k", &self.measured_k, limits::STATE_TEMP_K)?;
        in_range("supply_temp_k", &[self.supply_temp_k], limits::STATE_TEMP_K)?;
        in_range("ambient_k", &self.ambient_k, limits::AMBIENT_TEMP_K)?;
        in_range("setpoint_k", &self.setpoint_k, limits::SETPOINT_TEMP_K)
    }

    fn model_and_horizon(&self) -> Result<(BuildingModel, Horizon, f64), ControllerError> {
        self.validate()?;
        self.tuning.validate().map_err(|e| e.within("tuning"))?;
        let k = self.tuning.horizon_steps;
        if self.ambient_k.len() != k + 1 {
            return Err(ControllerError::size(
                "ambient_k values",
                self.ambient_k.len(),
                k + 1,
            ));
        }
        if self.setpoint_k.len() != k {
            return Err(ControllerError::size(
                "setpoint_k values",
                self.setpoint_k.len(),
                k,
            ));
        }
        let coefficients = BuildingCoefficients::new(&self.water, &self.building);
        let max_flow = max_user_flow_kg_s(&self.water, &self.building);
        let model = BuildingModel {
            coefficients,
            specific_heat: self.water.specific_heat_j_kg_k,
            supply_temp_k: self.supply_temp_k,
            ambient_k: self.ambient_k[..k].to_vec(),
        };
        let mut h = Horizon::new(k, self.sample_time_s, 4, 1, self.measured_k.to_vec());
        h.discretization = self.tuning.discretization;
        let t = &self.tuning;
        let losses = [
            (0, coefficients.service_supply.conductance_w_k),
            (3, coefficients.service_return.conductance_w_k),
        ];
        for step in 1..=k {
            let amb = self.ambient_k[step];
            for i in 0..4 {
                let s = h.state(step, i);
                h.lower[s] = 0.0;
            }
            let b = h.state(step, 2);
            h.weights[b] = t.comfort_weight;
            h.references[b] = self.setpoint_k[step - 1];
            for (i, g) in losses {
                let s = h.state(step, i);
                h.weights[s] = t.loss_weight * g;
                h.references[s] = amb;
            }
        }
        for step in 0..k {
            let u = h.input(step, 0);
            h.weights[u] = t.flow_weight;
            h.lower[u] = 0.0;
            h.upper[u] = max_flow;
        }
        h.validate(&model)?;
        Ok((model, h, max_flow))
    }

    /// The default initial guess: states held at their measurements, 1 kg/s.
    pub fn cold_start(&self) -> Vec<f64> {
        let k = self.tuning.horizon_steps;
        let mut z = Vec::with_capacity(5 * k);
        for _ in 0..k {
            z.extend_from_slice(&self.measured_k);
        }
        z.extend(std::iter::repeat_n(1.0, k));
        z
    }

    /// Solves the instance with a fresh or a kept SQP solver.
    pub fn solve(&self, sqp: &mut Sqp) -> Result<BuildingSolution, ControllerError> {
        let (model, horizon, max_flow) = self.model_and_horizon()?;
        let guess = match &self.initial_guess {
            Some(z) if z.len() == horizon.variable_count() => {
                all_finite("initial_guess", z)?;
                z.clone()
            }
            Some(z) => {
                return Err(ControllerError::size(
                    "initial_guess values",
                    z.len(),
                    horizon.variable_count(),
                ))
            }
            None => self.cold_start(),
        };
        let result = sqp.solve(&horizon, &model, &guess, &self.tuning.sqp);
        let flows = (0..horizon.steps)
            .map(|k| result.z[horizon.input(k, 0)])
            .collect();
        Ok(BuildingSolution {
            sqp: result,
            flows_kg_s: flows,
            max_flow_kg_s: max_flow,
        })
    }
}

/// The SQP status as a number for diagnostics columns
/// ([`Termination::code`]).
pub fn termination_code(t: &Termination) -> f64 {
    t.code()
}

/// The longest horizon a tuning may ask for \[steps\]: 96 steps are a day at
/// the paper's 15 minutes, 200 are two days. The condensed QP is dense in
/// its K · (states + inputs) variables, so its memory grows with K²: at
/// 200 steps a DMPC building problem needs about 0.2 GB, at 10 000 it would
/// need hundreds.
pub const MAX_HORIZON_STEPS: usize = 200;

/// Checks a tuning's horizon length.
pub(crate) fn check_horizon_steps(steps: usize) -> Result<(), ControllerError> {
    if (1..=MAX_HORIZON_STEPS).contains(&steps) {
        Ok(())
    } else {
        Err(ControllerError::invalid(
            "horizon_steps",
            steps,
            format!("an integer from 1 to {MAX_HORIZON_STEPS}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmpc::linearize;
    use proptest::prelude::*;

    fn paper_building() -> (Water, Building) {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/networks/paper-3.json"
        );
        let network = models::Network::from_file(path.as_ref()).expect("paper network");
        (network.water, network.buildings[0].clone())
    }

    /// Building A at the start of the paper's DecMPC scenario (SPEC §5.2).
    fn decmpc_start() -> BuildingInstance {
        let (water, building) = paper_building();
        BuildingInstance {
            water,
            building,
            sample_time_s: 900.0,
            measured_k: [323.15, 323.15, 288.15, 323.15],
            supply_temp_k: 323.15,
            ambient_k: vec![268.15; 5],
            setpoint_k: vec![291.15; 4],
            tuning: DecMpcTuning::default(),
            initial_guess: None,
        }
    }

    #[test]
    fn a_cold_building_opens_its_valve_fully() {
        let inst = decmpc_start();
        let sol = inst.solve(&mut Sqp::new()).expect("solves");
        assert_eq!(sol.sqp.termination, Termination::Converged, "{:?}", sol.sqp);
        assert!(
            (sol.flows_kg_s[0] - sol.max_flow_kg_s).abs() < 1e-4,
            "{:?}",
            sol.flows_kg_s
        );
        for f in &sol.flows_kg_s {
            assert!(*f >= -1e-9 && *f <= sol.max_flow_kg_s + 1e-9);
        }
    }

    #[test]
    fn with_flows_fixed_the_problem_is_a_qp_solved_in_one_iteration() {
        let inst = decmpc_start();
        let (model, mut horizon, _) = inst.model_and_horizon().expect("valid");
        for (k, flow) in [3.0, 2.0, 5.0, 0.0].iter().enumerate() {
            let u = horizon.input(k, 0);
            horizon.lower[u] = *flow;
            horizon.upper[u] = *flow;
        }
        let result = Sqp::new().solve(
            &horizon,
            &model,
            &inst.cold_start(),
            &SqpSettings::default(),
        );
        assert_eq!(result.termination, Termination::Converged);
        assert_eq!(result.iterations, 1);
        assert!(result.violation < 1e-9, "{}", result.violation);
    }

    proptest! {
        /// The exact Jacobian of the dynamics residual against central
        /// finite differences, at random states and flows, both rules.
        #[test]
        fn linearization_matches_finite_differences(
            temps in proptest::collection::vec(270.0..350.0f64, 16),
            flows in proptest::collection::vec(0.0..8.0f64, 4),
            trapezoidal in any::<bool>(),
        ) {
            let mut inst = decmpc_start();
            if trapezoidal {
                inst.tuning.discretization = Discretization::Trapezoidal;
            }
            let (model, horizon, _) = inst.model_and_horizon().expect("valid");
            let mut z = temps.clone();
            z.extend(&flows);
            let lin = linearize(&horizon, &model, &z, None);
            let mut dense = vec![vec![0.0; z.len()]; lin.residual.len()];
            for ((r, c), v) in lin.jacobian_entries(&horizon) {
                dense[r][c] += v;
            }
            for j in 0..z.len() {
                let h = 1e-4;
                let mut plus = z.clone();
                plus[j] += h;
                let mut minus = z.clone();
                minus[j] -= h;
                let rp = crate::nmpc::residual_for_tests(&horizon, &model, &plus);
                let rm = crate::nmpc::residual_for_tests(&horizon, &model, &minus);
                for i in 0..lin.residual.len() {
                    let fd = (rp[i] - rm[i]) / (2.0 * h);
                    prop_assert!((fd - dense[i][j]).abs() <= 1e-6 * (1.0 + fd.abs()),
                        "d r{i}/d z{j}: exact {} vs fd {fd}", dense[i][j]);
                }
            }
        }
    }
}
