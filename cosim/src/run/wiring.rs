//! The plant's variables the master reads and writes, by FMU name, and the
//! check of a decision before it reaches the plant.

use super::record::Picks;
use super::*;
use crate::scenario::producer_mode_name;

/// Value references and positions the loop needs, looked up by name once.
#[derive(Debug)]
pub(super) struct Wiring {
    /// Every Real output: (name, value reference), in modelDescription order.
    pub(super) outputs: Vec<(String, u32)>,
    /// Positions in `outputs` of the measured temperatures, in
    /// [`StateLayout`] order (the lag slot reads `HP.T_supply`).
    pub(super) temps: Vec<usize>,
    pub(super) supply_temp: usize,
    pub(super) producer_flow: usize,
    /// Positions in `outputs` of every bypass's flow, in leaf order.
    pub(super) bypass_flows: Vec<usize>,
    pub(super) user_flows: Vec<usize>,
    pub(super) picks: Picks,
    /// The inputs set every step: (name, value reference), in the order
    /// `T_amb`, `HP.T_supply_set`, `HP.m_flow_set`, `<b>.m_flow_set`.
    pub(super) inputs: Vec<(String, u32)>,
    /// `HP.mode`'s value reference and the value of the scenario's mode:
    /// the item named as the scenario names the mode, numbered as the
    /// loaded FMU's modelDescription numbers it.
    pub(super) mode: (u32, i32),
    /// `<state>_start` parameters and their values \[K\].
    pub(super) starts: Vec<(u32, f64)>,
}

impl Wiring {
    pub(super) fn new(fmu: &Fmu, fmu_path: &Path, scenario: &Scenario) -> Result<Wiring, Failure> {
        let md = fmu.model_description();
        let outputs: Vec<(String, u32)> = md
            .outputs()
            .into_iter()
            .filter(|v| matches!(v.value, VariableType::Real { .. }))
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        let position: HashMap<&str, usize> = outputs
            .iter()
            .enumerate()
            .map(|(i, (name, _))| (name.as_str(), i))
            .collect();
        let missing = |name: &str, expected: &str| Failure::Variable {
            fmu: fmu_path.to_owned(),
            name: name.to_owned(),
            expected: expected.to_owned(),
        };
        let output = |name: &str| {
            position
                .get(name)
                .copied()
                .ok_or_else(|| missing(name, "Real output"))
        };
        let variable = |name: &str, causality: Causality, expected: &str| {
            md.variable(name)
                .filter(|v| v.causality == causality)
                .map(|v| v.value_reference)
                .ok_or_else(|| missing(name, expected))
        };
        let real = |name: &str, causality: Causality, expected: &str| {
            md.variable(name)
                .filter(|v| v.causality == causality)
                .filter(|v| matches!(v.value, VariableType::Real { .. }))
                .map(|v| v.value_reference)
                .ok_or_else(|| missing(name, expected))
        };

        let names = scenario.building_names();
        let (network, topology) = (&scenario.network, &scenario.topology);
        let layout = StateLayout::with_leaves(names.len(), topology.leaves().len());
        let mut temps = vec![0; layout.len()];
        let mut starts = Vec::with_capacity(layout.len() - 1);
        let init = &scenario.initial;
        for (i, name) in names.iter().enumerate() {
            for seg in Segment::ALL {
                let var = format!("{name}.T_{}", seg.label());
                temps[layout.at(i, seg)] = output(&var)?;
                let start_k = match seg {
                    Segment::Building => init.buildings_k[i],
                    Segment::R => init.return_k,
                    Segment::F | Segment::S1 | Segment::S2 | Segment::S3 => init.pipes_k,
                };
                let start = format!("{var}_start");
                starts.push((
                    real(&start, Causality::Parameter, "Real parameter")?,
                    start_k,
                ));
            }
        }
        let mut bypass_flows = Vec::with_capacity(layout.bypasses());
        for j in 0..layout.bypasses() {
            let prefix = network.bypass_prefix(topology, j);
            temps[layout.bypass(j)] = output(&format!("{prefix}.T"))?;
            starts.push((
                real(
                    &format!("{prefix}.T_start"),
                    Causality::Parameter,
                    "Real parameter",
                )?,
                init.return_k,
            ));
            bypass_flows.push(output(&format!("{prefix}.m_flow"))?);
        }
        let supply_temp = output("HP.T_supply")?;
        temps[layout.producer_lag()] = supply_temp;

        let mut inputs = Vec::new();
        for name in ["T_amb", "HP.T_supply_set", "HP.m_flow_set"]
            .into_iter()
            .map(str::to_owned)
            .chain(names.iter().map(|b| format!("{b}.m_flow_set")))
        {
            let vr = real(&name, Causality::Input, "Real input")?;
            inputs.push((name, vr));
        }
        let user_flows = names
            .iter()
            .map(|b| output(&format!("{b}.m_U")))
            .collect::<Result<Vec<_>, _>>()?;
        let picks = Picks {
            building_temp: names
                .iter()
                .map(|b| output(&format!("{b}.T_b")))
                .collect::<Result<_, _>>()?,
            building_heat: names
                .iter()
                .map(|b| output(&format!("{b}.Q_b")))
                .collect::<Result<_, _>>()?,
            user_flow: user_flows.clone(),
            supply_temp,
            producer_flow: output("HP.m_flow")?,
            producer_heat: output("HP.Q")?,
        };
        Ok(Wiring {
            temps,
            supply_temp,
            producer_flow: picks.producer_flow,
            bypass_flows,
            user_flows,
            picks,
            inputs,
            mode: (
                variable("HP.mode", Causality::Parameter, "parameter")?,
                fmi(
                    || {
                        format!(
                            "cannot set the producer mode of the FMU {}",
                            fmu_path.display()
                        )
                    },
                    md.enumeration_value("HP.mode", &producer_mode_name(scenario.producer.mode)),
                )?,
            ),
            starts,
            outputs,
        })
    }

    pub(super) fn measurement(&self, time_s: f64, y: &[f64]) -> Measurement {
        Measurement {
            time_s,
            temps_k: self.temps.iter().map(|&i| y[i]).collect(),
            supply_temp_k: y[self.supply_temp],
            producer_flow_kg_s: y[self.producer_flow],
            user_flows_kg_s: self.user_flows.iter().map(|&i| y[i]).collect(),
            bypass_flows_kg_s: self.bypass_flows.iter().map(|&i| y[i]).collect(),
        }
    }
}

/// Checks a decision before it reaches the plant: finite numbers, one
/// request per building, one value per diagnostic name. `inputs` names the
/// plant inputs the decision sets, in the order `HP.T_supply_set`,
/// `HP.m_flow_set`, `<b>.m_flow_set`.
pub(super) fn check_decision(
    decision: &Decision,
    inputs: &[String],
    diagnostics: usize,
) -> Result<(), String> {
    let buildings = inputs.len().saturating_sub(2);
    if decision.flow_requests_kg_s.len() != buildings {
        return Err(format!(
            "{} flow requests for {buildings} buildings",
            decision.flow_requests_kg_s.len()
        ));
    }
    if decision.diagnostics.len() != diagnostics {
        return Err(format!(
            "{} diagnostics for {diagnostics} names",
            decision.diagnostics.len()
        ));
    }
    let values = [decision.supply_temp_set_k, decision.producer_flow_set_kg_s]
        .into_iter()
        .chain(decision.flow_requests_kg_s.iter().copied());
    for (name, value) in inputs.iter().zip(values) {
        if !value.is_finite() {
            return Err(format!("{name} = {value}: expected a finite number"));
        }
    }
    Ok(())
}
