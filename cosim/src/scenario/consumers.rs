//! The `consumers` block of a scenario on a graph network (SPEC §7.2):
//! what each substation that no controller drives draws over time.
//!
//! ```json
//! "consumers": {
//!   "*":  { "heat_demand_w": {"kind": "csv", "file": "house.csv", "value_column": "Q"}, "delta_t_k": 20 },
//!   "D7": { "heat_demand_w": {"kind": "constant", "value": 19347}, "return_c": 40 },
//!   "F1": { "flow_kg_s": {"kind": "constant", "value": 0.5}, "return_c": 30 }
//! }
//! ```
//!
//! A `demand` substation takes `heat_demand_w` \[W\] with at most one of
//! `delta_t_k` (return at the supply temperature less ΔT) and `return_c`
//! (a fixed return temperature) — without either the network file's rule
//! holds; a `flow` substation takes `flow_kg_s` and `return_c` (a number
//! or a profile, °C). `"*"` applies to every such substation not named.
//! Building substations are the controller's and cannot be named.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

use controller::Profile;
use models::graph::{Consumer, DemandReturn};
use models::{Graph, Num};
use serde::Deserialize;

use super::bounds::Bounds;
use super::signal::Signal;
use super::ScenarioError;

/// The key of the entry that applies to every consumer not named.
pub const EVERY_CONSUMER: &str = "*";

/// What one consumer draws, as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsumerSpec {
    /// A demand substation's heat demand \[W\].
    #[serde(default)]
    pub heat_demand_w: Option<Signal>,
    /// A demand substation returns at its supply temperature less this \[K\].
    #[serde(default)]
    pub delta_t_k: Option<f64>,
    /// A demand substation's fixed return temperature, or a flow
    /// substation's return temperature [°C] (a number, or a profile for a
    /// flow substation).
    #[serde(default)]
    pub return_c: Option<serde_json::Value>,
    /// A flow substation's flow [kg/s].
    #[serde(default)]
    pub flow_kg_s: Option<Signal>,
}

/// What one consumer draws over the run, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub enum ConsumerInput {
    /// A demand substation.
    Demand {
        /// Its heat demand \[W\] (shared by the consumers of one entry).
        heat_w: Arc<Profile>,
        /// Its return rule, if the scenario sets one.
        rule: Option<DemandReturn>,
    },
    /// A flow substation.
    Flow {
        /// Its flow [kg/s] (shared by the consumers of one entry).
        flow_kg_s: Arc<Profile>,
        /// Its return temperature \[K\] (shared alike).
        return_k: Arc<Profile>,
    },
}

/// One resolved consumer: its node and what it draws.
#[derive(Debug, Clone, PartialEq)]
pub struct ConsumerSignals {
    /// The node's name.
    pub name: String,
    /// What it draws.
    pub input: ConsumerInput,
}

/// The signals of every demand and flow substation of `graph`, in node
/// order, from the scenario's `consumers` map (by name, or `"*"`).
pub fn resolve(
    map: &BTreeMap<String, ConsumerSpec>,
    graph: &Graph,
    scenario: &Path,
    dir: &Path,
) -> Result<Vec<ConsumerSignals>, ScenarioError> {
    let invalid = |field: &str, value: String, expected: String| ScenarioError::Invalid {
        file: scenario.to_owned(),
        field: field.to_owned(),
        value,
        expected,
    };
    let driven: Vec<(&str, &Consumer)> = graph
        .nodes
        .iter()
        .filter_map(|n| n.consumer.as_ref().map(|c| (n.name.as_str(), c)))
        .filter(|(_, c)| !matches!(c, Consumer::Building(_)))
        .collect();
    for key in map.keys() {
        if key == EVERY_CONSUMER {
            continue;
        }
        match graph.node_index(key).and_then(|i| graph.nodes[i].consumer) {
            Some(Consumer::Building(_)) => {
                return Err(invalid(
                    &format!("consumers.{key}"),
                    format!("building `{key}`"),
                    "a demand or flow substation (a building's flow is the controller's)"
                        .to_owned(),
                ))
            }
            Some(_) => {}
            None => {
                let names: Vec<&str> = driven.iter().map(|(n, _)| *n).collect();
                return Err(invalid(
                    &format!("consumers.{key}"),
                    format!("`{key}`"),
                    format!(
                        "a demand or flow substation of the network ({}) or `*`",
                        if names.is_empty() {
                            "it has none".to_owned()
                        } else {
                            names.join(", ")
                        }
                    ),
                ));
            }
        }
    }
    // Each entry's profiles, read once and shared by the consumers it
    // applies to (`"*"`'s CSV of a year is read once, not per consumer),
    // by the field's path.
    let mut read: HashMap<String, Arc<Profile>> = HashMap::new();
    let mut profile = |field: String,
                       make: &dyn Fn(&str) -> Result<Profile, ScenarioError>|
     -> Result<Arc<Profile>, ScenarioError> {
        if let Some(p) = read.get(&field) {
            return Ok(Arc::clone(p));
        }
        let p = Arc::new(make(&field)?);
        read.insert(field, Arc::clone(&p));
        Ok(p)
    };
    let mut out = Vec::with_capacity(driven.len());
    for (name, consumer) in driven {
        let (key, spec) = match map.get(name) {
            Some(spec) => (name.to_owned(), spec),
            None => match map.get(EVERY_CONSUMER) {
                Some(spec) => (EVERY_CONSUMER.to_owned(), spec),
                None => {
                    return Err(invalid(
                        &format!("consumers.{name}"),
                        "missing".to_owned(),
                        format!(
                            "what the {} substation {name} draws (an entry `{name}` or `*` in `consumers`)",
                            consumer.kind()
                        ),
                    ))
                }
            },
        };
        let field = |sub: &str| format!("consumers.{key}.{sub}");
        let input = match consumer {
            Consumer::Demand(_) => {
                let Some(heat) = &spec.heat_demand_w else {
                    return Err(invalid(
                        &field("heat_demand_w"),
                        "missing".to_owned(),
                        format!("the heat demand of the demand substation {name} [W]"),
                    ));
                };
                if spec.flow_kg_s.is_some() {
                    return Err(invalid(
                        &field("flow_kg_s"),
                        "a flow".to_owned(),
                        format!(
                            "no flow: {name} is a demand substation (it takes `heat_demand_w`)"
                        ),
                    ));
                }
                let rule = match (spec.delta_t_k, &spec.return_c) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            &field("delta_t_k"),
                            "both delta_t_k and return_c".to_owned(),
                            "at most one of delta_t_k and return_c".to_owned(),
                        ))
                    }
                    (Some(dt), None) => {
                        let range = models::ParamKind::DeltaT.range();
                        if !range.contains(dt) {
                            return Err(invalid(
                                &field("delta_t_k"),
                                Num(dt).to_string(),
                                range.expected(),
                            ));
                        }
                        Some(DemandReturn::DeltaT(dt))
                    }
                    (None, Some(value)) => {
                        let c = value.as_f64().ok_or_else(|| {
                            invalid(
                                &field("return_c"),
                                value.to_string(),
                                "a number (°C): a demand substation returns at a fixed temperature"
                                    .to_owned(),
                            )
                        })?;
                        if !Bounds::WATER.contains(c) {
                            return Err(invalid(
                                &field("return_c"),
                                Num(c).to_string(),
                                Bounds::WATER.expected(),
                            ));
                        }
                        Some(DemandReturn::Fixed(Bounds::WATER.to_si(c)))
                    }
                    (None, None) => None,
                };
                ConsumerInput::Demand {
                    heat_w: profile(field("heat_demand_w"), &|f| {
                        heat.to_profile(scenario, dir, f, &Bounds::HEAT)
                    })?,
                    rule,
                }
            }
            Consumer::Flow => {
                let Some(flow) = &spec.flow_kg_s else {
                    return Err(invalid(
                        &field("flow_kg_s"),
                        "missing".to_owned(),
                        format!("the flow of the flow substation {name} [kg/s]"),
                    ));
                };
                if spec.heat_demand_w.is_some() || spec.delta_t_k.is_some() {
                    return Err(invalid(
                        &field("heat_demand_w"),
                        "a heat demand".to_owned(),
                        format!("only flow_kg_s and return_c: {name} is a flow substation"),
                    ));
                }
                let Some(value) = &spec.return_c else {
                    return Err(invalid(
                        &field("return_c"),
                        "missing".to_owned(),
                        format!("the temperature the flow substation {name} returns at [°C]"),
                    ));
                };
                let signal: Signal = match value.as_f64() {
                    Some(c) => Signal::Constant { value: c },
                    None => serde_json::from_value(value.clone()).map_err(|e| {
                        invalid(
                            &field("return_c"),
                            value.to_string(),
                            format!("a number or a profile ({e})"),
                        )
                    })?,
                };
                let return_k = profile(field("return_c"), &|f| {
                    Ok(signal
                        .to_profile(scenario, dir, f, &Bounds::WATER)?
                        .map_values(|c| Bounds::WATER.to_si(c)))
                })?;
                ConsumerInput::Flow {
                    flow_kg_s: profile(field("flow_kg_s"), &|f| {
                        flow.to_profile(scenario, dir, f, &Bounds::FLOW)
                    })?,
                    return_k,
                }
            }
            Consumer::Building(_) => continue,
        };
        out.push(ConsumerSignals {
            name: name.to_owned(),
            input,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_consumers_of_one_entry_share_its_profiles() {
        let graph = models::generate::street(30, 1, models::generate::StreetConsumers::Demand)
            .expect("a street");
        let map: BTreeMap<String, ConsumerSpec> = serde_json::from_str(
            r#"{"*": {"heat_demand_w": {"kind": "schedule", "points": [[0, 5000], [3600, 8000]]},
                      "delta_t_k": 20}}"#,
        )
        .expect("a consumers block");
        let resolved = resolve(&map, &graph, Path::new("s.json"), Path::new(".")).expect("ok");
        assert_eq!(resolved.len(), 30);
        let heat = |c: &ConsumerSignals| match &c.input {
            ConsumerInput::Demand { heat_w, .. } => Arc::clone(heat_w),
            other => panic!("{other:?}"),
        };
        let first = heat(&resolved[0]);
        assert_eq!(first.value_at(4000.0), 8000.0);
        // One copy: a year's CSV under `*` is read and kept once, not per
        // consumer (10 000 consumers took 11.8 GB and 116 s to load).
        assert!(resolved.iter().all(|c| Arc::ptr_eq(&heat(c), &first)));
    }
}
