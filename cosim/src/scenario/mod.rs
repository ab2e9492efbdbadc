//! Scenario files (SPEC §4, §5): what `dhn run` simulates, as JSON.
//!
//! ```json
//! {
//!   "network": "../networks/paper-3.json",
//!   "duration_s": 86400, "sample_time_s": 900,
//!   "initial": { "pipes_c": 50, "return_c": 30, "buildings_c": 16 },
//!   "producer": { "mode": "setpoint", "initial_supply_temp_c": 50, "initial_flow_kg_s": 15 },
//!   "ambient_c": { "kind": "half_sine", "base": -5, "amplitude": 10, "half_period_s": 86400 },
//!   "setpoint_c": { "kind": "schedule", "points": [[0, 18], [21600, 23], [64800, 18]] },
//!   "controller": { "kind": "open_loop", … }
//! }
//! ```
//!
//! Parsing is strict (unknown fields are rejected) and every value is
//! checked after parsing; each error names the file, the field path, the
//! bad value and what was expected. Temperatures are °C in the file
//! (fields ending in `_c`) and K from [`Scenario`] on.

mod bounds;
mod consumers;
mod controller;
mod locate;
mod signal;
pub(crate) mod steps;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ::controller::{ControlNetwork, DrawForecast, OpenLoop, Profile};
use models::graph::Consumer;
use models::{AnyNetwork, Graph, Network, Num, ProducerMode, Topology};
use serde::Deserialize;

pub use bounds::Bounds;
pub use consumers::{ConsumerInput, ConsumerSignals, ConsumerSpec, EVERY_CONSUMER};
pub use controller::{
    BuiltController, ControllerConfig, ControllerSpec, DecMpcSpec, DmpcSpec, OpenLoopSpec,
};
pub use signal::{Interpolation, PerBuilding, Signal, MAX_PROFILE_CSV_BYTES};
pub use steps::{Limits, DEFAULT_MAX_STEPS, MAX_EXACT_STEPS};

/// The most a scenario file may hold: 16 MiB (scenarios are a few kB;
/// long series belong in CSV profiles).
pub const MAX_SCENARIO_FILE_BYTES: u64 = 16 * models::file::MIB;

/// Why a scenario cannot be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The scenario file cannot be read.
    #[error("cannot read the scenario file {}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The JSON is malformed or does not fit the schema.
    #[error("{}: line {line}, column {column}: {}{message}", file.display(), field_prefix(field))]
    Json {
        /// The file.
        file: PathBuf,
        /// Line of the error (1-based).
        line: usize,
        /// Column of the error (1-based).
        column: usize,
        /// Path of the field being read (`.` for the top level).
        field: String,
        /// serde's description.
        message: String,
    },
    /// A value is out of its valid range.
    #[error("{}: `{field}` = {value}: expected {expected}", file.display())]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Path of the field, such as `initial.buildings_c.A`.
        field: String,
        /// The offending value.
        value: String,
        /// What a valid value looks like.
        expected: String,
    },
    /// The scenario asks for more steps than allowed.
    #[error(
        "{}: `duration_s` = {} with `sample_time_s` = {} is {} steps: expected at most {max_steps} (run with `dhn run --max-steps N` to allow more)",
        file.display(),
        Num(*duration_s),
        Num(*sample_time_s),
        Num(*steps)
    )]
    TooManySteps {
        /// The file.
        file: PathBuf,
        /// Its duration \[s\].
        duration_s: f64,
        /// Its T_s \[s\].
        sample_time_s: f64,
        /// duration / T_s.
        steps: f64,
        /// The limit.
        max_steps: usize,
    },
    /// A profile cannot be used.
    #[error("{}: `{field}`: {message}", file.display())]
    Profile {
        /// The file.
        file: PathBuf,
        /// Path of the profile.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// The network file named by the scenario cannot be loaded.
    #[error("{}: `network`: cannot load the network {}", file.display(), network.display())]
    Network {
        /// The scenario file.
        file: PathBuf,
        /// The network file.
        network: PathBuf,
        /// Why.
        #[source]
        source: Box<models::ModelError>,
    },
}

fn field_prefix(field: &str) -> String {
    if field.is_empty() {
        String::new()
    } else {
        format!("`{field}`: ")
    }
}

/// The scenario file as written (°C, paths relative to the file).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// The network file, relative to the scenario file's directory.
    pub network: PathBuf,
    /// A prebuilt plant FMU, relative to the scenario file's directory;
    /// by default `dhn run` packs one for the network.
    #[serde(default)]
    pub fmu: Option<PathBuf>,
    /// Simulated time \[s\] (> 0).
    pub duration_s: f64,
    /// Communication step T_s \[s\] (> 0, dividing the duration).
    pub sample_time_s: f64,
    /// Initial temperatures.
    pub initial: InitialSpec,
    /// The producer's mode and starting set-points.
    pub producer: ProducerSpec,
    /// Ambient temperature [°C].
    pub ambient_c: Signal,
    /// Ground temperature [°C] around a graph network's pipes (default:
    /// the ambient).
    #[serde(default)]
    pub ground_c: Option<Signal>,
    /// Indoor set-point of every building [°C] (required when the network
    /// has buildings).
    #[serde(default)]
    pub setpoint_c: Option<Signal>,
    /// Set-points of single buildings [°C], overriding `setpoint_c`.
    #[serde(default)]
    pub setpoints_c: BTreeMap<String, Signal>,
    /// What each demand and flow substation of a graph network draws, by
    /// name or `"*"` for every one not named.
    #[serde(default)]
    pub consumers: BTreeMap<String, ConsumerSpec>,
    /// The controller and its tuning.
    pub controller: ControllerSpec,
    /// Output options.
    #[serde(default)]
    pub output: OutputSpec,
    /// DMPC: where the buildings' agents run (`{"mode": "processes",
    /// "timeout_s": 5}`; by default threads).
    #[serde(default)]
    pub agents: crate::agents::AgentSettings,
}

/// Initial temperatures [°C].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Supply-side segments F, S1, S2, S3 of every building.
    pub pipes_c: f64,
    /// Return segments R and the bypass (default: `pipes_c`).
    #[serde(default)]
    pub return_c: Option<f64>,
    /// Buildings: one number for all or a map by building name (required
    /// when the network has buildings).
    #[serde(default)]
    pub buildings_c: Option<PerBuilding<f64>>,
}

/// The producer.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProducerSpec {
    /// `setpoint`, `reactive` (SPEC §1.4) or `demand` (§7.3).
    pub mode: ProducerMode,
    /// Supply temperature set-point before the first decision [°C]; the
    /// controllers' rate limits start from it (SPEC §3.1).
    pub initial_supply_temp_c: f64,
    /// Producer flow set-point before the first decision [kg/s].
    pub initial_flow_kg_s: f64,
}

/// Output options.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Whether to draw the plots (default true).
    #[serde(default = "yes")]
    pub plots: bool,
    /// The time a graph network's map shows \[s\] (default: the end).
    #[serde(default)]
    pub map_time_s: Option<f64>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            plots: true,
            map_time_s: None,
        }
    }
}

fn yes() -> bool {
    true
}

/// Initial temperatures of the plant \[K\].
#[derive(Debug, Clone, PartialEq)]
pub struct InitialState {
    /// F, S1, S2, S3 of every building.
    pub pipes_k: f64,
    /// R of every building and the bypass.
    pub return_k: f64,
    /// T_b of every building, in network order.
    pub buildings_k: Vec<f64>,
}

/// The producer's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProducerSettings {
    /// Mode of the plant's producer.
    pub mode: ProducerMode,
    /// Supply temperature set-point before the first decision \[K\].
    pub initial_supply_temp_k: f64,
    /// Producer flow set-point before the first decision [kg/s].
    pub initial_flow_kg_s: f64,
}

/// A loaded and checked scenario, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The scenario file.
    pub path: PathBuf,
    /// The network file (resolved against the scenario's directory).
    pub network_path: PathBuf,
    /// The network, in its form (the paper's, or a graph's).
    pub network: AnyNetwork,
    /// The network as the graph the plant reads.
    pub graph: Graph,
    /// A prebuilt FMU to load instead of packing one (resolved).
    pub fmu: Option<PathBuf>,
    /// Simulated time \[s\].
    pub duration_s: f64,
    /// Communication step T_s \[s\].
    pub sample_time_s: f64,
    /// Number of steps N = duration / T_s.
    pub steps: usize,
    /// Initial temperatures.
    pub initial: InitialState,
    /// The producer.
    pub producer: ProducerSettings,
    /// Ambient temperature \[K\].
    pub ambient_k: Profile,
    /// Ground temperature \[K\] (a graph network's; `None`: the ambient).
    pub ground_k: Option<Profile>,
    /// Set-point of every building \[K\], in network order.
    pub setpoints_k: Vec<Profile>,
    /// What each demand and flow substation draws, in node order.
    pub consumers: Vec<ConsumerSignals>,
    /// The controller.
    pub controller: ControllerConfig,
    /// Whether to draw plots.
    pub plots: bool,
    /// DMPC: where the buildings' agents run.
    pub agents: crate::agents::AgentSettings,
    /// The time a graph network's map shows \[s\] (`None`: the end).
    pub map_time_s: Option<f64>,
}

impl Scenario {
    /// Reads, parses and checks the scenario file at `path`, within the
    /// default [`Limits`].
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        Scenario::load_with(path, &Limits::default())
    }

    /// Reads (a regular file of at most [`MAX_SCENARIO_FILE_BYTES`]),
    /// parses and checks the scenario file at `path`, within `limits`.
    pub fn load_with(path: &Path, limits: &Limits) -> Result<Scenario, ScenarioError> {
        let text =
            models::file::read_bounded_text(path, MAX_SCENARIO_FILE_BYTES).map_err(|source| {
                ScenarioError::Read {
                    file: path.to_owned(),
                    source,
                }
            })?;
        let file = parse(path, &text)?;
        Scenario::from_file(path, file, limits)
    }

    /// Checks a parsed scenario file (`path` is where it was read, for
    /// relative paths and errors) within `limits`: every value, and every
    /// value each profile can take, in its plausible range ([`Bounds`]).
    pub fn from_file(
        path: &Path,
        file: ScenarioFile,
        limits: &Limits,
    ) -> Result<Scenario, ScenarioError> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let invalid = |field: &str, value: f64, expected: &str| ScenarioError::Invalid {
            file: path.to_owned(),
            field: field.to_owned(),
            value: Num(value).to_string(),
            expected: expected.to_owned(),
        };
        let positive = |field: &str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(value)
            } else {
                Err(invalid(field, value, "a number of seconds > 0"))
            }
        };
        let within = |field: &str, value: f64, bounds: Bounds| {
            if bounds.contains(value) {
                Ok(bounds.to_si(value))
            } else {
                Err(invalid(field, value, &bounds.expected()))
            }
        };
        let temperature = |field: &str, value: f64| within(field, value, Bounds::WATER);

        let duration_s = positive("duration_s", file.duration_s)?;
        let sample_time_s = positive("sample_time_s", file.sample_time_s)?;
        let steps = steps::step_count(path, duration_s, sample_time_s, limits)?;

        let network_path = dir.join(&file.network);
        if let Err(e) = models::file::check_regular(&network_path) {
            let why = if e.kind() == std::io::ErrorKind::NotFound {
                format!("{} does not exist", network_path.display())
            } else {
                format!("{}: {e}", network_path.display())
            };
            return Err(ScenarioError::Invalid {
                file: path.to_owned(),
                field: "network".to_owned(),
                value: format!("{:?}", file.network.display().to_string()),
                expected: format!("a network file relative to the scenario's directory ({why})"),
            });
        }
        let network_error = |source| ScenarioError::Network {
            file: path.to_owned(),
            network: network_path.clone(),
            source: Box::new(source),
        };
        let network = AnyNetwork::from_file(&network_path).map_err(network_error)?;
        let graph = network.graph();
        let names = building_names(&network);

        let pipes_k = temperature("initial.pipes_c", file.initial.pipes_c)?;
        let return_k = match file.initial.return_c {
            Some(c) => temperature("initial.return_c", c)?,
            None => pipes_k,
        };
        let buildings_c =
            match &file.initial.buildings_c {
                Some(b) => b.clone(),
                None if names.is_empty() => PerBuilding::Each(BTreeMap::new()),
                None => return Err(ScenarioError::Invalid {
                    file: path.to_owned(),
                    field: "initial.buildings_c".to_owned(),
                    value: "missing".to_owned(),
                    expected:
                        "the buildings' initial temperature [°C] (one number or a map by building)"
                            .to_owned(),
                }),
            };
        let buildings_k = buildings_c
            .resolve(&names, path, "initial.buildings_c")?
            .into_iter()
            .zip(&names)
            .map(|(c, name)| {
                let field = match &buildings_c {
                    PerBuilding::All(_) => "initial.buildings_c".to_owned(),
                    PerBuilding::Each(_) => format!("initial.buildings_c.{name}"),
                };
                temperature(&field, *c)
            })
            .collect::<Result<Vec<_>, _>>()?;

        let producer = ProducerSettings {
            mode: file.producer.mode,
            initial_supply_temp_k: temperature(
                "producer.initial_supply_temp_c",
                file.producer.initial_supply_temp_c,
            )?,
            initial_flow_kg_s: within(
                "producer.initial_flow_kg_s",
                file.producer.initial_flow_kg_s,
                Bounds::PRODUCER_FLOW,
            )?,
        };

        let kelvin = |signal: &Signal, field: &str, bounds: Bounds| {
            signal
                .to_profile(path, dir, field, &bounds)
                .map(|p| p.map_values(|v| bounds.to_si(v)))
        };
        let ambient_k = kelvin(&file.ambient_c, "ambient_c", Bounds::AMBIENT)?;
        let ground_k = match &file.ground_c {
            None => None,
            Some(_) if network.paper().is_some() => {
                return Err(ScenarioError::Invalid {
                    file: path.to_owned(),
                    field: "ground_c".to_owned(),
                    value: "a ground temperature".to_owned(),
                    expected: "no ground temperature: this network has the paper's form (every node a building), whose pipes lose heat to the ambient (SPEC §2); a graph network's pipes lose heat to the ground".to_owned(),
                })
            }
            Some(signal) => Some(kelvin(signal, "ground_c", Bounds::GROUND)?),
        };
        let default_setpoint_k = match &file.setpoint_c {
            Some(signal) => Some(kelvin(signal, "setpoint_c", Bounds::SETPOINT)?),
            None if names.is_empty() => None,
            None => {
                return Err(ScenarioError::Invalid {
                    file: path.to_owned(),
                    field: "setpoint_c".to_owned(),
                    value: "missing".to_owned(),
                    expected: "an indoor set-point profile [°C] for the buildings".to_owned(),
                })
            }
        };
        signal::check_names(&file.setpoints_c, &names, path, "setpoints_c")?;
        let setpoints_k = names
            .iter()
            .map(
                |name| match (file.setpoints_c.get(name), &default_setpoint_k) {
                    (Some(signal), _) => {
                        kelvin(signal, &format!("setpoints_c.{name}"), Bounds::SETPOINT)
                    }
                    (None, Some(default)) => Ok(default.clone()),
                    (None, None) => unreachable_setpoint(path),
                },
            )
            .collect::<Result<Vec<_>, _>>()?;
        if network.paper().is_some() && !file.consumers.is_empty() {
            return Err(ScenarioError::Invalid {
                file: path.to_owned(),
                field: "consumers".to_owned(),
                value: "a consumers block".to_owned(),
                expected:
                    "none: every node of this network is a building, whose flow is the controller's"
                        .to_owned(),
            });
        }
        let consumers = consumers::resolve(&file.consumers, &graph, path, dir)?;

        let controller = match &file.controller {
            ControllerSpec::OpenLoop(OpenLoopSpec {
                supply_temp_c,
                producer_flow_kg_s,
                flow_requests_kg_s,
            }) => {
                let no_requests = PerBuilding::All(Signal::Constant { value: 0.0 });
                let flow_requests_kg_s = flow_requests_kg_s.as_ref().unwrap_or(&no_requests);
                let requests =
                    flow_requests_kg_s.resolve(&names, path, "controller.flow_requests_kg_s")?;
                let flow_requests_kg_s = requests
                    .into_iter()
                    .zip(&names)
                    .map(|(signal, name)| {
                        let field = match flow_requests_kg_s {
                            PerBuilding::All(_) => "controller.flow_requests_kg_s".to_owned(),
                            PerBuilding::Each(_) => {
                                format!("controller.flow_requests_kg_s.{name}")
                            }
                        };
                        signal.to_profile(path, dir, &field, &Bounds::FLOW)
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                ControllerConfig::OpenLoop(OpenLoop {
                    supply_temp_k: kelvin(
                        supply_temp_c,
                        "controller.supply_temp_c",
                        Bounds::WATER,
                    )?,
                    producer_flow_kg_s: producer_flow_kg_s.to_profile(
                        path,
                        dir,
                        "controller.producer_flow_kg_s",
                        &Bounds::PRODUCER_FLOW,
                    )?,
                    flow_requests_kg_s,
                })
            }
            ControllerSpec::DecMpc(_) | ControllerSpec::Dmpc(_) | ControllerSpec::Cmpc(_)
                if building_names(&network).is_empty() =>
            {
                return Err(ScenarioError::Invalid {
                    file: path.to_owned(),
                    field: "controller.kind".to_owned(),
                    value: format!("{:?}", file.controller.kind()),
                    expected: "\"open_loop\": DecMPC, DMPC and CMPC control building substations, and this network has none".to_owned(),
                });
            }
            ControllerSpec::DecMpc(DecMpcSpec { tuning }) => {
                controller::check_tuning(path, "sqp.", || tuning.sqp.validate())?;
                controller::check_tuning(path, "", || tuning.validate())?;
                ControllerConfig::DecMpc(*tuning)
            }
            ControllerSpec::Dmpc(DmpcSpec { tuning })
            | ControllerSpec::Cmpc(DmpcSpec { tuning }) => {
                let (kind, config) = match &file.controller {
                    ControllerSpec::Dmpc(_) => ("dmpc", ControllerConfig::Dmpc(*tuning)),
                    _ => ("cmpc", ControllerConfig::Cmpc(*tuning)),
                };
                controller::check_tuning(path, "sqp.", || tuning.sqp.validate())?;
                controller::check_tuning(path, "", || tuning.validate())?;
                // The first building (a graph's source) plans the producer's
                // set-points, or its supply temperature when the pump
                // follows the network.
                if producer.mode == ProducerMode::Reactive {
                    return Err(ScenarioError::Invalid {
                        file: path.to_owned(),
                        field: "producer.mode".to_owned(),
                        value: format!("{:?}", producer_mode_name(producer.mode)),
                        expected: format!(
                            "\"setpoint\" or \"demand\" for the `{kind}` controller (it plans the producer's supply temperature, and in setpoint mode its flow)"
                        ),
                    });
                }
                config
            }
        };

        if producer.mode != ProducerMode::Demand && !graph.has_bypass() {
            return Err(ScenarioError::Invalid {
                file: path.to_owned(),
                field: "producer.mode".to_owned(),
                value: format!("{:?}", producer_mode_name(producer.mode)),
                expected: "\"demand\": the network has no bypass, so the producer can only pump what the substations draw".to_owned(),
            });
        }
        Ok(Scenario {
            path: path.to_owned(),
            network_path,
            network,
            graph,
            fmu: file.fmu.map(|f| dir.join(f)),
            duration_s,
            sample_time_s,
            steps,
            initial: InitialState {
                pipes_k,
                return_k,
                buildings_k,
            },
            producer,
            ambient_k,
            ground_k,
            setpoints_k,
            consumers,
            controller,
            plots: file.output.plots,
            agents: file.agents,
            map_time_s: match file.output.map_time_s {
                Some(t) if !(t.is_finite() && (0.0..=duration_s).contains(&t)) => {
                    return Err(invalid(
                        "output.map_time_s",
                        t,
                        &format!("a time in [0, {}] s (the run)", Num(duration_s)),
                    ))
                }
                other => other,
            },
        })
    }

    /// t_k = k · T_s \[s\], from the integer k (never accumulated).
    pub fn time_s(&self, k: usize) -> f64 {
        // Step counts are far below 2^53: the conversion is exact.
        k as f64 * self.sample_time_s
    }

    /// The building names, in network order (a graph's building
    /// substations, in node order).
    pub fn building_names(&self) -> Vec<String> {
        building_names(&self.network)
    }

    /// The network in the paper's form, if it has that form.
    pub fn paper(&self) -> Option<&Network> {
        self.network.paper()
    }

    /// The network as the controllers predict it: the paper's form, or the
    /// graph with the consumers' profiles as perfect forecasts of what they
    /// draw and the ground the pipes lose heat to.
    pub fn control_network(&self) -> Result<ControlNetwork, ScenarioError> {
        if let Some(network) = self.paper() {
            return Ok(network.clone().into());
        }
        let draws: Vec<(String, DrawForecast)> = self
            .consumers
            .iter()
            .map(|c| {
                let forecast = match &c.input {
                    ConsumerInput::Demand { heat_w, rule } => {
                        DrawForecast::Demand(Arc::clone(heat_w), *rule)
                    }
                    ConsumerInput::Flow {
                        flow_kg_s,
                        return_k,
                    } => DrawForecast::Flow(Arc::clone(flow_kg_s), Arc::clone(return_k)),
                };
                (c.name.clone(), forecast)
            })
            .collect();
        ControlNetwork::from_graph(&self.graph, &draws, self.ground_k.clone()).map_err(|why| {
            ScenarioError::Invalid {
                file: self.network_path.clone(),
                field: "network".to_owned(),
                value: why.to_string(),
                expected: "a network the controllers can predict".to_owned(),
            }
        })
    }

    /// Who feeds whom among the buildings of a network in the paper's form.
    pub fn paper_topology(&self) -> Option<Topology> {
        self.paper().and_then(|n| n.topology().ok())
    }
}

/// The buildings of a network: a paper network's, or a graph's building
/// substations in node order.
fn building_names(network: &AnyNetwork) -> Vec<String> {
    match network {
        AnyNetwork::Paper(n) => n.buildings.iter().map(|b| b.name.clone()).collect(),
        AnyNetwork::Graph(g) => g
            .nodes
            .iter()
            .filter(|n| matches!(n.consumer, Some(Consumer::Building(_))))
            .map(|n| n.name.clone())
            .collect(),
    }
}

/// Every building has a set-point when there are buildings: the default
/// exists (checked above), so this is never reached.
fn unreachable_setpoint(path: &Path) -> Result<Profile, ScenarioError> {
    Err(ScenarioError::Invalid {
        file: path.to_owned(),
        field: "setpoint_c".to_owned(),
        value: "missing".to_owned(),
        expected: "an indoor set-point profile [°C] for the buildings".to_owned(),
    })
}

/// The name of a producer mode as a scenario writes it (and as the plant
/// FMU names the items of `HP.mode`).
pub(crate) fn producer_mode_name(mode: ProducerMode) -> String {
    serde_json::to_value(mode)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_else(|| format!("{mode:?}"))
}

/// Parses scenario JSON, errors carrying the field path and the position.
fn parse(path: &Path, text: &str) -> Result<ScenarioFile, ScenarioError> {
    let json_error = |field: String, err: serde_json::Error| {
        let full = err.to_string();
        let suffix = format!(" at line {} column {}", err.line(), err.column());
        let message = full.strip_suffix(&suffix).unwrap_or(&full);
        let (inner, message) = signal::split_path(message);
        let field = signal::join_path(&field, inner);
        // A block read through a buffer reports its errors at its end:
        // place them at the value they are about.
        let offset = text
            .split_inclusive('\n')
            .take(err.line().saturating_sub(1))
            .map(str::len)
            .sum::<usize>()
            + err.column().saturating_sub(1);
        let (field, line, column) = match err.classify() {
            serde_json::error::Category::Data => locate::refine(text, &field, offset, message),
            _ => None,
        }
        .unwrap_or((field, err.line(), err.column()));
        ScenarioError::Json {
            file: path.to_owned(),
            line,
            column,
            field,
            message: message.to_owned(),
        }
    };
    let mut de = serde_json::Deserializer::from_str(text);
    let file: ScenarioFile = serde_path_to_error::deserialize(&mut de).map_err(|err| {
        let field = err.path().to_string();
        json_error(field, err.into_inner())
    })?;
    de.end().map_err(|err| json_error(".".to_owned(), err))?;
    Ok(file)
}
