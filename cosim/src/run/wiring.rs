//! The plant's variables the master reads and writes, by FMU name, and the
//! check of a decision before it reaches the plant.

use models::graph::{Consumer, DemandReturn};
use models::{AnyNetwork, Network};

use super::plausible::{self, Plausible};
use super::record::{ConsumerPick, NetworkPicks, Picks};
use super::*;
use crate::scenario::producer_mode_name;
use crate::scenario::ConsumerInput;

/// Value references and positions the loop needs, looked up by name once.
#[derive(Debug)]
pub(super) struct Wiring {
    /// Every Real output: (name, value reference), in modelDescription order.
    pub(super) outputs: Vec<(String, u32)>,
    /// Positions in `outputs` of the measured temperatures, in
    /// [`StateLayout`] order (the lag slot reads `HP.T_supply`); empty for
    /// a graph network (its open loop measures nothing).
    pub(super) temps: Vec<usize>,
    pub(super) supply_temp: usize,
    pub(super) producer_flow: usize,
    /// Positions in `outputs` of every bypass's flow, in leaf order.
    pub(super) bypass_flows: Vec<usize>,
    pub(super) user_flows: Vec<usize>,
    pub(super) picks: Picks,
    /// The inputs set every step: (name, value reference), in the order
    /// `T_amb`, `HP.T_supply_set`, `HP.m_flow_set`, `<b>.m_flow_set`, then
    /// the scenario's own ([`Wiring::driven`]).
    pub(super) inputs: Vec<(String, u32)>,
    /// The inputs after the decision's: what the scenario itself drives, in
    /// the order of `inputs`' tail.
    pub(super) driven: Vec<Driven>,
    /// `HP.mode`'s value reference and the value of the scenario's mode:
    /// the item named as the scenario names the mode, numbered as the
    /// loaded FMU's modelDescription numbers it.
    pub(super) mode: (u32, i32),
    /// `<state>_start` parameters and their values \[K\], and the
    /// scenario's substation parameters (a demand's ΔT or return).
    pub(super) starts: Vec<(u32, f64)>,
    /// The plausible range of every output, in `outputs` order.
    plausible: Vec<Plausible>,
    /// The FMU's heats since the start, if it has them all (this project's
    /// FMUs do; a third party's may not): read at every point, kept out of
    /// `outputs` (and so of `results.csv`).
    pub(super) energy: Option<EnergyPicks>,
}

/// Value references of the cumulative heats \[J\]: `HP.E`,
/// `network.E_loss`, then each building's (`<b>.E_b`, a graph's `<n>.E`, in
/// the scenario's building order), then a graph's every consumer's (in node
/// order).
#[derive(Debug, Clone)]
pub(super) struct EnergyPicks {
    pub(super) vrs: Vec<u32>,
    pub(super) buildings: usize,
}

/// The names of the cumulative heats of [`EnergyPicks`], in its order.
fn energy_names(scenario: &Scenario) -> (Vec<String>, usize) {
    let mut names = vec!["HP.E".to_owned(), "network.E_loss".to_owned()];
    let buildings = scenario.building_names();
    match scenario.paper() {
        Some(_) => names.extend(buildings.iter().map(|b| format!("{b}.E_b"))),
        None => {
            names.extend(buildings.iter().map(|b| format!("{b}.E")));
            names.extend(
                scenario
                    .graph
                    .nodes
                    .iter()
                    .filter(|n| n.consumer.is_some())
                    .map(|n| format!("{}.E", n.name)),
            );
        }
    }
    (names, buildings.len())
}

/// An input the scenario drives itself, not the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Driven {
    /// `T_ground`: the ground profile, or the ambient's.
    Ground,
    /// Consumer `k`'s demand or flow (`scenario.consumers[k]`).
    Draw(usize),
    /// Flow substation `k`'s return temperature.
    Return(usize),
}

impl Driven {
    /// The input's value at `t_s`.
    pub(super) fn value_at(self, scenario: &Scenario, t_s: f64) -> f64 {
        let consumer = |k: usize| &scenario.consumers[k].input;
        match self {
            Driven::Ground => scenario
                .ground_k
                .as_ref()
                .unwrap_or(&scenario.ambient_k)
                .value_at(t_s),
            Driven::Draw(k) => match consumer(k) {
                ConsumerInput::Demand { heat_w, .. } => heat_w.value_at(t_s),
                ConsumerInput::Flow { flow_kg_s, .. } => flow_kg_s.value_at(t_s),
            },
            Driven::Return(k) => match consumer(k) {
                ConsumerInput::Flow { return_k, .. } => return_k.value_at(t_s),
                ConsumerInput::Demand { .. } => 0.0,
            },
        }
    }
}

/// Finds the FMU's variables by name; a missing one is a failure naming
/// the FMU, the variable and what was expected.
struct Lookup<'a> {
    md: &'a crate::fmi::ModelDescription,
    fmu_path: &'a Path,
    position: HashMap<&'a str, usize>,
}

impl Lookup<'_> {
    fn missing(&self, name: &str, expected: &str) -> Failure {
        Failure::Variable {
            fmu: self.fmu_path.to_owned(),
            name: name.to_owned(),
            expected: expected.to_owned(),
        }
    }

    /// The position of a Real output in the outputs.
    fn output(&self, name: &str) -> Result<usize, Failure> {
        self.position
            .get(name)
            .copied()
            .ok_or_else(|| self.missing(name, "Real output"))
    }

    fn variable(&self, name: &str, causality: Causality, expected: &str) -> Result<u32, Failure> {
        self.md
            .variable(name)
            .filter(|v| v.causality == causality)
            .map(|v| v.value_reference)
            .ok_or_else(|| self.missing(name, expected))
    }

    fn real(&self, name: &str, causality: Causality, expected: &str) -> Result<u32, Failure> {
        self.md
            .variable(name)
            .filter(|v| v.causality == causality)
            .filter(|v| matches!(v.value, VariableType::Real { .. }))
            .map(|v| v.value_reference)
            .ok_or_else(|| self.missing(name, expected))
    }

    fn parameter(&self, name: &str) -> Result<u32, Failure> {
        self.real(name, Causality::Parameter, "Real parameter")
    }

    fn input(&self, name: &str) -> Result<(String, u32), Failure> {
        Ok((
            name.to_owned(),
            self.real(name, Causality::Input, "Real input")?,
        ))
    }
}

/// What the two interfaces' wirings differ in.
struct Parts {
    temps: Vec<usize>,
    starts: Vec<(u32, f64)>,
    bypass_flows: Vec<usize>,
    inputs: Vec<(String, u32)>,
    driven: Vec<Driven>,
    heat: Vec<usize>,
    network: Option<NetworkPicks>,
}

impl Wiring {
    pub(super) fn new(fmu: &Fmu, fmu_path: &Path, scenario: &Scenario) -> Result<Wiring, Failure> {
        let md = fmu.model_description();
        let (energy_names, buildings) = energy_names(scenario);
        let energy_vrs: Option<Vec<u32>> = energy_names
            .iter()
            .map(|name| {
                md.variable(name)
                    .filter(|v| v.causality == Causality::Output)
                    .filter(|v| matches!(v.value, VariableType::Real { .. }))
                    .map(|v| v.value_reference)
            })
            .collect();
        let outputs: Vec<(String, u32)> = md
            .outputs()
            .into_iter()
            .filter(|v| matches!(v.value, VariableType::Real { .. }))
            .filter(|v| energy_vrs.is_none() || !energy_names.contains(&v.name))
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        let lookup = Lookup {
            md,
            fmu_path,
            position: outputs
                .iter()
                .enumerate()
                .map(|(i, (name, _))| (name.as_str(), i))
                .collect(),
        };
        let names = scenario.building_names();
        let supply_temp = lookup.output("HP.T_supply")?;
        let mut inputs = Vec::new();
        for name in ["T_amb", "HP.T_supply_set", "HP.m_flow_set"]
            .into_iter()
            .map(str::to_owned)
            .chain(names.iter().map(|b| format!("{b}.m_flow_set")))
        {
            inputs.push(lookup.input(&name)?);
        }
        let parts = match scenario.paper() {
            Some(network) => paper_parts(&lookup, scenario, network, supply_temp)?,
            None => graph_parts(&lookup, scenario)?,
        };
        inputs.extend(parts.inputs);
        let user_flows = names
            .iter()
            .map(|b| lookup.output(&format!("{b}.m_U")))
            .collect::<Result<Vec<_>, _>>()?;
        let picks = Picks {
            building_temp: names
                .iter()
                .map(|b| lookup.output(&format!("{b}.T_b")))
                .collect::<Result<_, _>>()?,
            building_heat: parts.heat,
            user_flow: user_flows.clone(),
            supply_temp,
            producer_flow: lookup.output("HP.m_flow")?,
            producer_heat: lookup.output("HP.Q")?,
            network: parts.network,
        };
        let mode = (
            lookup.variable("HP.mode", Causality::Parameter, "parameter")?,
            fmi(
                || {
                    format!(
                        "cannot set the producer mode of the FMU {}",
                        fmu_path.display()
                    )
                },
                md.enumeration_value("HP.mode", &producer_mode_name(scenario.producer.mode)),
            )?,
        );
        Ok(Wiring {
            temps: parts.temps,
            supply_temp,
            producer_flow: picks.producer_flow,
            bypass_flows: parts.bypass_flows,
            user_flows,
            picks,
            inputs,
            driven: parts.driven,
            mode,
            starts: parts.starts,
            plausible: plausible::ranges(
                md,
                &outputs.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
                &scenario.graph,
            ),
            outputs,
            energy: energy_vrs.map(|vrs| EnergyPicks { vrs, buildings }),
        })
    }

    /// Checks the outputs `y` read at `time_s` against their plausible
    /// ranges ([`plausible`]): the first one outside (a NaN among them)
    /// fails the run, named with its value.
    pub(super) fn check_outputs(&self, time_s: f64, y: &[f64]) -> Result<(), Failure> {
        match self
            .outputs
            .iter()
            .zip(&self.plausible)
            .zip(y)
            .find(|((_, range), &value)| !range.contains(value))
        {
            None => Ok(()),
            Some((((name, _), range), &value)) => Err(Failure::PlantOutput {
                time_s,
                name: name.clone(),
                value: range.shown(value),
                expected: range.expected(),
            }),
        }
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

/// The paper interface's measured temperatures (F, S1, S2, b, S3, R per
/// building, the bypasses, the lag read as `HP.T_supply`), start values and
/// bypass flows.
fn paper_parts(
    lookup: &Lookup<'_>,
    scenario: &Scenario,
    network: &models::Network,
    supply_temp: usize,
) -> Result<Parts, Failure> {
    let names = scenario.building_names();
    let topology = network.topology().map_err(|e| Failure::Variable {
        fmu: lookup.fmu_path.to_owned(),
        name: "network".to_owned(),
        expected: e.to_string(),
    })?;
    let layout = StateLayout::with_leaves(names.len(), topology.leaves().len());
    let mut temps = vec![0; layout.len()];
    let mut starts = Vec::with_capacity(layout.len() - 1);
    let init = &scenario.initial;
    for (i, name) in names.iter().enumerate() {
        for seg in Segment::ALL {
            let var = format!("{name}.T_{}", seg.label());
            temps[layout.at(i, seg)] = lookup.output(&var)?;
            let start_k = match seg {
                Segment::Building => init.buildings_k[i],
                Segment::R => init.return_k,
                Segment::F | Segment::S1 | Segment::S2 | Segment::S3 => init.pipes_k,
            };
            starts.push((lookup.parameter(&format!("{var}_start"))?, start_k));
        }
    }
    let mut bypass_flows = Vec::with_capacity(layout.bypasses());
    for j in 0..layout.bypasses() {
        let prefix = network.bypass_prefix(&topology, j);
        temps[layout.bypass(j)] = lookup.output(&format!("{prefix}.T"))?;
        starts.push((
            lookup.parameter(&format!("{prefix}.T_start"))?,
            init.return_k,
        ));
        bypass_flows.push(lookup.output(&format!("{prefix}.m_flow"))?);
    }
    temps[layout.producer_lag()] = supply_temp;
    Ok(Parts {
        temps,
        starts,
        bypass_flows,
        inputs: Vec::new(),
        driven: Vec::new(),
        heat: names
            .iter()
            .map(|b| lookup.output(&format!("{b}.Q_b")))
            .collect::<Result<_, _>>()?,
        network: None,
    })
}

/// The graph interface's start values (supply pipes and the buildings'
/// service pipes at `pipes_c`, return pipes and bypasses at `return_c`,
/// buildings at `buildings_c`), the scenario's own inputs (`T_ground`, each
/// demand or flow substation's) and parameters (a demand's return rule),
/// and the network-wide outputs.
fn graph_parts(lookup: &Lookup<'_>, scenario: &Scenario) -> Result<Parts, Failure> {
    use models::graph::Consumer;
    let init = &scenario.initial;
    let mut starts = Vec::new();
    let mut building = 0;
    let mut bypass_flows = Vec::new();
    for node in &scenario.graph.nodes {
        let n = &node.name;
        if node.pipe.is_some() {
            starts.push((
                lookup.parameter(&format!("{n}.T_supply_start"))?,
                init.pipes_k,
            ));
            starts.push((
                lookup.parameter(&format!("{n}.pipe.T_return_start"))?,
                init.return_k,
            ));
        }
        if let Some(Consumer::Building(_)) = node.consumer {
            for seg in ["S1", "S2", "S3"] {
                starts.push((
                    lookup.parameter(&format!("{n}.T_{seg}_start"))?,
                    init.pipes_k,
                ));
            }
            starts.push((
                lookup.parameter(&format!("{n}.T_b_start"))?,
                init.buildings_k[building],
            ));
            building += 1;
        }
        if node.bypass.is_some() {
            starts.push((
                lookup.parameter(&format!("{n}.bypass.T_start"))?,
                init.return_k,
            ));
            bypass_flows.push(lookup.output(&format!("{n}.bypass.m_flow"))?);
        }
    }
    let mut inputs = vec![lookup.input("T_ground")?];
    let mut driven = vec![Driven::Ground];
    let mut consumers = Vec::new();
    for (k, c) in scenario.consumers.iter().enumerate() {
        let n = &c.name;
        match &c.input {
            ConsumerInput::Demand { rule, .. } => {
                inputs.push(lookup.input(&format!("{n}.Q_flow_set"))?);
                driven.push(Driven::Draw(k));
                match rule {
                    Some(DemandReturn::DeltaT(dt)) => {
                        starts.push((lookup.parameter(&format!("{n}.dT"))?, *dt));
                    }
                    Some(DemandReturn::Fixed(t)) => {
                        starts.push((lookup.parameter(&format!("{n}.T_return_fixed"))?, *t));
                    }
                    None => {}
                }
            }
            ConsumerInput::Flow { .. } => {
                inputs.push(lookup.input(&format!("{n}.m_flow_set"))?);
                driven.push(Driven::Draw(k));
                inputs.push(lookup.input(&format!("{n}.T_return_set"))?);
                driven.push(Driven::Return(k));
            }
        }
    }
    for (i, node) in scenario.graph.nodes.iter().enumerate() {
        if node.consumer.is_some() {
            let n = &node.name;
            let unmet = match node.consumer {
                Some(Consumer::Demand(_)) => Some(lookup.output(&format!("{n}.Q_unmet"))?),
                _ => None,
            };
            consumers.push(ConsumerPick {
                node: i,
                heat: lookup.output(&format!("{n}.Q"))?,
                flow: lookup.output(&format!("{n}.m_U"))?,
                unmet,
            });
        }
    }
    let source = scenario.graph.source_index();
    let node_supply = scenario
        .graph
        .nodes
        .iter()
        .enumerate()
        .map(|(i, node)| {
            if i == source && node.name == models::graph::PAPER_SOURCE {
                lookup.output("HP.T_supply")
            } else {
                lookup.output(&format!("{}.T_supply", node.name))
            }
        })
        .collect::<Result<_, _>>()?;
    let heat = scenario
        .building_names()
        .iter()
        .map(|b| lookup.output(&format!("{b}.Q")))
        .collect::<Result<_, _>>()?;
    Ok(Parts {
        temps: graph_temps(lookup, scenario)?,
        starts,
        bypass_flows,
        inputs,
        driven,
        heat,
        network: Some(NetworkPicks {
            loss: lookup.output("network.Q_loss")?,
            critical_temp: lookup.output("network.T_critical")?,
            critical_dp: lookup.output("network.dp_critical")?,
            pump_power: lookup.output("HP.P_pump")?,
            consumers,
            node_supply,
        }),
    })
}

/// The temperatures an MPC measures on a graph network, in
/// [`controller::ControlNetwork::measured`] order: per node `<n>.T_supply`
/// (F), a building's `<n>.T_S1` … `<n>.T_S3`, `<n>.pipe.T_return` (R; the
/// source's `HP.T_return`); the leaves' `<n>.bypass.T`; `HP.T_supply`. None for the open loop, which
/// measures nothing.
fn graph_temps(lookup: &Lookup<'_>, scenario: &Scenario) -> Result<Vec<usize>, Failure> {
    use controller::MeasuredState as M;
    if matches!(
        scenario.controller,
        crate::scenario::ControllerConfig::OpenLoop(_)
    ) {
        return Ok(Vec::new());
    }
    let unfit = |why: String| Failure::Variable {
        fmu: lookup.fmu_path.to_owned(),
        name: "network".to_owned(),
        expected: why,
    };
    let network = scenario
        .control_network()
        .map_err(|e| unfit(e.to_string()))?;
    let order = network.measured().map_err(|e| unfit(e.to_string()))?;
    order
        .iter()
        .map(|&(node, state)| {
            let n = &network.nodes[node].name;
            let source = network.nodes[node].kind() == controller::NodeKind::Source;
            let name = match state {
                M::R if source => "HP.T_return".to_owned(),
                M::F => format!("{n}.T_supply"),
                M::S1 => format!("{n}.T_S1"),
                M::S2 => format!("{n}.T_S2"),
                M::Building => format!("{n}.T_b"),
                M::S3 => format!("{n}.T_S3"),
                M::R => format!("{n}.pipe.T_return"),
                M::Bypass => format!("{n}.bypass.T"),
                M::Producer => "HP.T_supply".to_owned(),
            };
            lookup.output(&name)
        })
        .collect()
}

/// Checks that the FMU was built for the scenario's network, before
/// anything is set: the network the FMU ships (`resources/network.json`,
/// where `dhn fmu` packs it), if it has one, must have the scenario's
/// buildings (a graph's nodes) in the scenario's order with the same
/// parents (else the master would drive some buildings and leave others
/// without flow); and every input of the FMU must be one the master sets
/// (an FMU of any origin: its variables tell). A shipped network that
/// differs in values only (a plant with other parameters than the
/// controller's model, on purpose or not) is a warning naming the first
/// field that differs.
pub(super) fn check_network(
    fmu: &Fmu,
    fmu_path: &Path,
    scenario: &Scenario,
) -> Result<Option<String>, Failure> {
    let mismatch = |what: String| Failure::NetworkMismatch {
        fmu: fmu_path.to_owned(),
        network: scenario.network_path.clone(),
        what,
    };
    let shipped = fmu.unpacked_dir().join(fmu_pack::network_entry());
    let theirs = models::file::read_bounded_text(&shipped, models::file::MAX_NETWORK_FILE_BYTES)
        .ok()
        .and_then(|text| AnyNetwork::from_json(&text).ok());
    if let Some(theirs) = &theirs {
        match (theirs, &scenario.network) {
            (AnyNetwork::Paper(theirs), AnyNetwork::Paper(_)) => {
                shipped_network_fits(theirs, scenario).map_err(mismatch)?;
            }
            _ => shipped_graph_fits(&theirs.graph(), &scenario.graph).map_err(mismatch)?,
        }
    }
    let settable = settable_inputs(scenario);
    if let Some(input) = fmu
        .model_description()
        .inputs()
        .into_iter()
        .find(|v| !settable.contains(&v.name))
    {
        let (what, whom) = match scenario.paper() {
            Some(_) => ("building or bypass", list_names(&scenario.building_names())),
            None => ("node", format!("{} nodes", scenario.graph.nodes.len())),
        };
        return Err(mismatch(format!(
            "the FMU has the input `{}`, which no {what} of the scenario's network ({whom}) sets",
            input.name,
        )));
    }
    let Some(theirs) = theirs else {
        return Ok(None);
    };
    let as_value = |n: &AnyNetwork| serde_json::from_str(&n.to_json()).unwrap_or_default();
    Ok(first_difference(
        &as_value(&theirs),
        &as_value(&scenario.network),
        String::new(),
    )
    .map(|(field, a, b)| {
        format!(
            "the FMU {} was built for the network {} with other values: `{field}` is {a} in \
             the FMU's, {b} in the scenario's (the plant runs with the FMU's)",
            fmu_path.display(),
            scenario.network_path.display()
        )
    }))
}

/// Every input the master sets for the scenario's network: the paper's
/// (SPEC §2) or the graph's (SPEC §7.2).
fn settable_inputs(scenario: &Scenario) -> Vec<String> {
    let mut settable: Vec<String> = ["T_amb", "HP.T_supply_set", "HP.m_flow_set"]
        .into_iter()
        .map(str::to_owned)
        .collect();
    if let (Some(network), Some(topology)) = (scenario.paper(), scenario.paper_topology()) {
        settable.extend(
            scenario
                .building_names()
                .iter()
                .map(|b| format!("{b}.m_flow_set")),
        );
        settable.extend(
            (0..topology.leaves().len())
                .map(|j| format!("{}.m_flow_set", network.bypass_prefix(&topology, j))),
        );
        return settable;
    }
    settable.push("T_ground".to_owned());
    for node in &scenario.graph.nodes {
        let n = &node.name;
        match node.consumer {
            Some(Consumer::Building(_)) => settable.push(format!("{n}.m_flow_set")),
            Some(Consumer::Demand(_)) => settable.push(format!("{n}.Q_flow_set")),
            Some(Consumer::Flow) => {
                settable.push(format!("{n}.m_flow_set"));
                settable.push(format!("{n}.T_return_set"));
            }
            None => {}
        }
        if node.bypass.is_some() {
            settable.push(format!("{n}.bypass.m_flow_set"));
        }
    }
    settable
}

/// Whether the graph an FMU ships has the scenario's nodes, in its order,
/// with their parents; else how they differ.
fn shipped_graph_fits(theirs: &models::Graph, ours: &models::Graph) -> Result<(), String> {
    let names =
        |g: &models::Graph| -> Vec<String> { g.nodes.iter().map(|n| n.name.clone()).collect() };
    let (a, b) = (names(theirs), names(ours));
    if a != b {
        let shown = |v: &[String]| match v {
            [] => "no nodes".to_owned(),
            [only] => format!("1 node {only}"),
            [first, .., last] => format!("{} nodes {first} … {last}", v.len()),
        };
        return Err(format!(
            "the FMU's network has {}, the scenario's {}",
            shown(&a),
            shown(&b)
        ));
    }
    if let Some((x, y)) = theirs
        .nodes
        .iter()
        .zip(&ours.nodes)
        .find(|(x, y)| x.parent != y.parent)
    {
        let parent = |p: &Option<String>| {
            p.as_ref()
                .map_or_else(|| "none (the source)".to_owned(), |p| format!("`{p}`"))
        };
        return Err(format!(
            "node `{}` has the parent {} in the FMU's network, {} in the scenario's",
            x.name,
            parent(&x.parent),
            parent(&y.parent)
        ));
    }
    Ok(())
}

/// Whether the network an FMU ships has the scenario's buildings, in its
/// order, with its parents; else how they differ.
fn shipped_network_fits(theirs: &Network, scenario: &Scenario) -> Result<(), String> {
    let names = scenario.building_names();
    let their_names: Vec<String> = theirs.buildings.iter().map(|b| b.name.clone()).collect();
    if their_names != names {
        return Err(format!(
            "the FMU's network has {}, the scenario's {}",
            list_names(&their_names),
            list_names(&names)
        ));
    }
    let parents = |n: &Network| -> Vec<Option<String>> {
        n.buildings.iter().map(|b| b.parent.clone()).collect()
    };
    if let Some((b, (theirs, ours))) = names
        .iter()
        .zip(
            parents(theirs)
                .into_iter()
                .zip(scenario.paper().map(parents).unwrap_or_default()),
        )
        .find(|(_, (a, b))| a != b)
    {
        let parent = |p: Option<String>| {
            p.map_or_else(|| "none (the root)".to_owned(), |p| format!("`{p}`"))
        };
        return Err(format!(
            "building `{b}` has the parent {} in the FMU's network, {} in the scenario's",
            parent(theirs),
            parent(ours)
        ));
    }
    Ok(())
}

/// `3 buildings A … C`, `1 building A`.
fn list_names(names: &[String]) -> String {
    match names {
        [] => "no buildings".to_owned(),
        [only] => format!("1 building {only}"),
        [first, .., last] => format!("{} buildings {first} … {last}", names.len()),
    }
}

/// The first field (in the order serde writes them) at which `a` and `b`
/// differ, with both values.
fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    at: String,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    let join = |key: &str| {
        if at.is_empty() {
            key.to_owned()
        } else {
            format!("{at}.{key}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) if x.len() == y.len() => {
            x.iter().find_map(|(k, v)| {
                y.get(k).map_or_else(
                    || Some((join(k), shown(v), "absent".to_owned())),
                    |w| first_difference(v, w, join(k)),
                )
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (v, w))| first_difference(v, w, format!("{at}[{i}]"))),
        _ if a == b => None,
        _ => Some((at, shown(a), shown(b))),
    }
}

/// A JSON value for a message: numbers in their shortest form.
fn shown(value: &serde_json::Value) -> String {
    match value.as_f64() {
        Some(x) => Num(x).to_string(),
        None => value.to_string(),
    }
}
