//! `dhn`: the command line of the DHN co-simulation.
//!
//! `dhn fmu [--network FILE] --out PATH [--library PATH]` packs the plant
//! FMU of a network; `dhn run [SCENARIO.json] [--out DIR] [--quiet] [--fmu
//! FILE] [--cmpc-gap] [--max-steps N]` runs a closed-loop scenario (by
//! default the paper's 24 h DMPC day, `scenarios/paper/dmpc-24h.json`);
//! Ctrl-C or SIGTERM stops it at the next communication point with its
//! summary written (exit status 128 + the signal).
//! `dhn simulate FMU --stop-time S --step H [--input FILE.csv]
//! [--input-interpolation linear|hold] [--max-steps N] [--start
//! NAME=VALUE]... [--out FILE.csv]` runs any FMI 2.0 Co-Simulation FMU at
//! a fixed step, like fmpy. `dhn network line --buildings N --out FILE
//! [--template FILE]` writes the generated network `line-N` (SPEC §6.1);
//! `dhn network tree --depth D --branching B --out FILE` a full tree (§6.4).

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};

/// `dhn --version`: the version and the FMI standard of the FMUs it packs.
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (packs FMI 2.0 FMUs: Co-Simulation and Model Exchange; Co-Simulation only with plug flow)"
);

#[derive(Debug, Parser)]
#[command(
    name = "dhn",
    version = VERSION,
    about = "District heating network co-simulation",
    after_help = "Example: dhn run scenarios/paper/dmpc-10h.json --out out/dmpc-10h"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Where `dhn run`'s DMPC agents run.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum AgentsArg {
    /// On threads of the master's process.
    Threads,
    /// Each building in its own process, over MQTT.
    Processes,
}

#[derive(Debug, Subcommand)]
enum AgentsCommand {
    /// Write a Mosquitto configuration for a scenario's agents:
    /// DIR/mosquitto.conf (a listener on 127.0.0.1:PORT), its password and
    /// ACL files, and DIR/agents.json (every agent's login, for `dhn run
    /// --broker mqtt://127.0.0.1:PORT --credentials DIR/agents.json`).
    #[command(
        after_help = "Example: dhn agents credentials --scenario scenarios/paper/dmpc-10h.json --out broker --port 1884"
    )]
    Credentials {
        /// The scenario whose buildings get a login.
        #[arg(long)]
        scenario: PathBuf,
        /// The folder to write into.
        #[arg(long)]
        out: PathBuf,
        /// The listener's port.
        #[arg(long, default_value_t = 1883)]
        port: u16,
    },
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Pack the plant of a network as an FMI 2.0 FMU (Co-Simulation and
    /// Model Exchange).
    #[command(after_help = "Example: dhn fmu --out out/dhn_plant.fmu")]
    Fmu {
        /// The network file (JSON), relative to the current directory.
        #[arg(long, default_value = fmu_pack::DEFAULT_NETWORK)]
        network: PathBuf,
        /// The FMU to write, e.g. `out/dhn_plant.fmu`.
        #[arg(long)]
        out: PathBuf,
        /// The plant's shared library (`libplant_fmu.so`); by default
        /// `$DHN_PLANT_LIBRARY`, else the one next to this executable.
        #[arg(long)]
        library: Option<PathBuf>,
    },
    /// Run a closed-loop scenario through the plant FMU: writes
    /// `results.csv`, `timings.csv`, `summary.json` and the plots (and
    /// `admm.csv` with the `admm` plot for DMPC).
    #[command(
        after_help = "Example: dhn run scenarios/paper/decmpc-10h.json --out out/decmpc --dump-instances --quiet"
    )]
    Run {
        /// The scenario file (JSON), relative to the current directory.
        #[arg(default_value = cosim::DEFAULT_SCENARIO)]
        scenario: PathBuf,
        /// Output directory (default `out/<scenario stem>/`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bar and no per-step warnings on stderr (what degraded
        /// the controller's decisions, such as fallbacks, is still printed
        /// at the end).
        #[arg(long)]
        quiet: bool,
        /// A prebuilt plant FMU to load instead of packing one for the
        /// scenario's network.
        #[arg(long)]
        fmu: Option<PathBuf>,
        /// Write every optimization problem the controller solves to
        /// DIR/instances/ (replay one with `dhn solve`): DecMPC's and CMPC's;
        /// DMPC and the open loop have none to write (a warning says so).
        #[arg(long)]
        dump_instances: bool,
        /// DMPC only: after every decision solve CMPC from the same state,
        /// started from the DMPC plan (and, if that stops short, from
        /// CMPC's second starts, keeping the cheapest), and write the
        /// relative gap of the plan's centralized cost as `ctrl.cmpc_gap`
        /// (slow: one to three centralized NLPs per step).
        #[arg(long)]
        cmpc_gap: bool,
        /// Allow a run of up to N steps (default 100000, at most 2^53 =
        /// 9007199254740992, where t_k = k·T_s stops being exact); a
        /// scenario asking for more is refused before anything is written.
        #[arg(long, value_name = "N", value_parser = max_steps_parser())]
        max_steps: Option<u64>,
        /// DMPC: run the buildings' local work of a round on N threads
        /// (default: the machine's cores); results do not depend on N.
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=1024))]
        threads: Option<u16>,
        /// DMPC: run the buildings' agents on threads of this process (the
        /// default) or each in its own `dhn agent` process over MQTT
        /// (overrides the scenario's `agents.mode`).
        #[arg(long, value_enum)]
        agents: Option<AgentsArg>,
        /// With `--agents processes`: an external broker, mqtt://HOST:PORT,
        /// instead of the embedded one on 127.0.0.1.
        #[arg(long, value_name = "URL")]
        broker: Option<cosim::agents::BrokerAddress>,
        /// With `--broker`: the logins of the master and the agents
        /// (`agents.json` of `dhn agents credentials`).
        #[arg(long, value_name = "FILE")]
        credentials: Option<PathBuf>,
        /// With `--agents processes`: the bound of every wait, in
        /// milliseconds (default: the scenario's `agents.timeout_s`, else
        /// a tenth of the sample time, at most 60 s).
        #[arg(long, value_name = "MS")]
        agent_timeout_ms: Option<u64>,
    },
    /// One building's DMPC agent as a process (started by `dhn run
    /// --agents processes`): FILE holds its own data, forecasts, broker
    /// and run.
    #[command(
        after_help = "Example: dhn agent out/dmpc-10h/agents/A.json (started by dhn run --agents processes)"
    )]
    Agent {
        /// The agent's file (`DIR/agents/<building>.json`).
        file: PathBuf,
    },
    /// Agents in processes: the files an external broker needs.
    #[command(
        after_help = "Example: dhn agents credentials --scenario scenarios/paper/dmpc-10h.json --out broker"
    )]
    Agents {
        #[command(subcommand)]
        what: AgentsCommand,
    },
    /// Solve one building NMPC problem given as a JSON instance (as written
    /// by `dhn run --dump-instances`) and print the solution, status,
    /// iterations and solve time.
    #[command(after_help = "Example: dhn solve out/decmpc/instances/step-00000-A.json")]
    Solve {
        /// The instance file (JSON).
        instance: PathBuf,
    },
    /// Run any FMI 2.0 Co-Simulation FMU at a fixed step, like `fmpy
    /// simulate`: inputs from a CSV (read as fmpy reads it, or held), start
    /// values by name; writes `time` and every output variable at each
    /// communication point t_k = t_0 + k·H (t_0: the FMU's
    /// DefaultExperiment startTime, else 0), and at each input event in
    /// between when the FMU can vary its step. An FMU that ends the
    /// simulation early (fmi2Discard with fmi2Terminated) ends the run
    /// normally, its last row at fmi2LastSuccessfulTime.
    #[command(
        after_help = "Example: dhn simulate out/dhn_plant.fmu --stop-time 3600 --step 60 --start HP.mode=reactive --out out/plant.csv"
    )]
    Simulate {
        /// The FMU file.
        fmu: PathBuf,
        /// Stop time in s; must be t_0 plus a whole number of steps (no
        /// partial last step is taken: anything else is an error).
        #[arg(long, allow_negative_numbers = true)]
        stop_time: f64,
        /// Communication step H in s, above the time resolution at the stop
        /// time.
        #[arg(long, allow_negative_numbers = true)]
        step: f64,
        /// Input CSV: a `time` column (s, never decreasing), then input
        /// variables by name.
        #[arg(long)]
        input: Option<PathBuf>,
        /// How the input CSV is read between its rows. `linear` (fmpy's
        /// way): continuous Real inputs interpolated linearly, a repeated
        /// time a step change, every other input (and a discrete Real)
        /// held from its row, and an input event (a repeated time, a
        /// change of a discrete input) a communication point of its own
        /// when the FMU can vary its step. `hold`: every input held from
        /// its row to the next, a change between communication points
        /// taken at the next one, times increasing.
        #[arg(long, value_enum, default_value_t)]
        input_interpolation: cosim::simulate::Interpolation,
        /// Allow a run of up to N regular steps (default 100000, at most
        /// 2^53 = 9007199254740992); a longer one is refused before the FMU
        /// is instantiated.
        #[arg(long, value_name = "N", value_parser = max_steps_parser())]
        max_steps: Option<u64>,
        /// A start value, applied before initialization (repeatable); an
        /// Enumeration takes an item's name or its value
        /// (`HP.mode=reactive`).
        #[arg(long = "start", value_name = "NAME=VALUE")]
        start: Vec<cosim::simulate::StartValue>,
        /// Output CSV (default `<FMU stem>_out.csv`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write a generated network file (SPEC §6.1).
    #[command(after_help = "Example: dhn network line --buildings 10 --out my-line.json")]
    Network {
        #[command(subcommand)]
        shape: NetworkShape,
    },
}

#[derive(Debug, Subcommand)]
enum NetworkShape {
    /// `line-N`: N copies of the template's first building on one line,
    /// named A … Z, AA, AB, …, the template's bypass at the end, the
    /// producer's flow limit 5 kg/s per building (its reactive nominal
    /// flows scaled alike). Writes pretty JSON, replacing FILE.
    #[command(after_help = "Example: dhn network line --buildings 10 --out my-line.json")]
    Line {
        /// Number of buildings N, from 1 to 4000 (the producer's 5N kg/s
        /// stays within the plausible 20 000 kg/s).
        #[arg(long)]
        buildings: usize,
        /// The network file to write, e.g. `scenarios/networks/line-30.json`.
        #[arg(long)]
        out: PathBuf,
        /// The template network, relative to the current directory.
        #[arg(long, default_value = cosim::network::DEFAULT_TEMPLATE)]
        template: PathBuf,
    },
    /// A full tree (SPEC §6.4): DEPTH levels, every building above the last
    /// with BRANCHING children ((B^D − 1)/(B − 1) buildings: depth 4,
    /// branching 3 gives 40), copies of the template's first building
    /// listed and named in pre-order, each naming its parent; every leaf
    /// gets the template's bypass, the producer 5 kg/s per building.
    #[command(after_help = "Example: dhn network tree --depth 2 --branching 2 --out my-tree.json")]
    Tree {
        /// Levels, from 1 (a lone building).
        #[arg(long)]
        depth: usize,
        /// Children per building, from 1 (a line with explicit parents).
        #[arg(long)]
        branching: usize,
        /// The network file to write, e.g. `scenarios/networks/tree-40.json`.
        #[arg(long)]
        out: PathBuf,
        /// The template network, relative to the current directory.
        #[arg(long, default_value = cosim::network::DEFAULT_TEMPLATE)]
        template: PathBuf,
    },
    /// A street-like graph network of N consumers (SPEC §7): mains along
    /// x with a junction every 40–80 m, side streets along ±y, 1–4
    /// consumers of 6–30 kW peak per street junction on service pipes;
    /// every pipe the smallest EN 253 size at 250 Pa/m for its subtree's
    /// peak flow at a 20 K design difference; the producer in `demand` mode
    /// up to twice the total peak flow. The same seed gives the same file.
    /// Example: `dhn network generate --consumers 300 --seed 1 --out
    /// street-300.json`.
    #[command(
        after_help = "Example: dhn network generate --consumers 300 --seed 1 --out street-300.json"
    )]
    Generate {
        /// Number of consumers N, from 1.
        #[arg(long)]
        consumers: usize,
        /// The seed of the layout and the loads.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The network file to write.
        #[arg(long)]
        out: PathBuf,
        /// The consumers' substation: `demand` (a heat demand at the design
        /// difference) or `building` (the template's first building).
        #[arg(long, value_enum, default_value_t = cosim::import::SubstationKind::Demand)]
        substation: cosim::import::SubstationKind,
        /// The network whose first building a `building` substation copies.
        #[arg(long, default_value = cosim::network::DEFAULT_TEMPLATE)]
        template: PathBuf,
        /// How every pipe's water is modelled (as for `import`).
        #[arg(long, value_enum, default_value_t = PipeModelArg::Volumes)]
        pipe_model: PipeModelArg,
        /// The cells of a `volumes` pipe: a whole number from 1 or `auto`.
        #[arg(long, value_parser = parse_cells)]
        cells: Option<models::graph::Cells>,
    },
    /// A utility's node and pipe tables (the layout of the IBPSA DESTEST)
    /// as a graph network file (SPEC §7.4): the tree of the pipes rooted at
    /// the source, consumers at the leaves. Example: `dhn network import
    /// --nodes "Node data.csv" --pipes Pipe_data.csv --source i --out
    /// destest-16.json`.
    #[command(
        after_help = "Example: dhn network import --nodes \"scenarios/destest/tables/Node data.csv\" --pipes scenarios/destest/tables/Pipe_data.csv --source i --out destest-16.json"
    )]
    Import {
        /// The node table: `Node`, `X-Position [m]`, `Y-Position [m]`,
        /// `Peak power [kW]`.
        #[arg(long)]
        nodes: PathBuf,
        /// The pipe table: `Beginning Node`, `Ending Node`, `Length [m]`,
        /// `Inner Diameter [m]`, `Insulation Thickness [m]`, `Peak Load
        /// [kW]`, `Total pressure loss [Pa/m]`, `U-value [W/mK]` (the
        /// insulation's conductivity), optionally `Thermal resistance
        /// [mK/W]`, `Wall thickness [m]`, `Wall density [kg/m3]`, `Wall heat
        /// capacity [J/kgK]`, `Roughness [m]`.
        #[arg(long)]
        pipes: PathBuf,
        /// The node the producer feeds the network from.
        #[arg(long)]
        source: String,
        /// The network file to write.
        #[arg(long)]
        out: PathBuf,
        /// Inner nodes that also get a substation (the leaves always do),
        /// comma-separated.
        #[arg(long, value_delimiter = ',')]
        consumers: Vec<String>,
        /// The consumers' substation.
        #[arg(long, value_enum, default_value_t = cosim::import::SubstationKind::Demand)]
        substation: cosim::import::SubstationKind,
        /// The network whose first building a `building` substation copies.
        #[arg(long, default_value = cosim::network::DEFAULT_TEMPLATE)]
        template: PathBuf,
        /// Water density [kg/m3].
        #[arg(long, default_value_t = 995.6)]
        density: f64,
        /// Water specific heat [J/(kg K)].
        #[arg(long, default_value_t = 4184.0)]
        specific_heat: f64,
        /// Water kinematic viscosity [m2/s].
        #[arg(long, default_value_t = 0.45e-6)]
        viscosity: f64,
        /// Pipe roughness in m (a pipe's own `Roughness [m]` wins).
        #[arg(long, default_value_t = 5e-5)]
        roughness: f64,
        /// The consumers' design temperature difference in K: a demand
        /// substation returns at it and draws at most twice its peak
        /// power's flow at it; the producer pumps at most twice the total.
        #[arg(long, default_value_t = 20.0)]
        design_delta_t: f64,
        /// How every pipe's water is modelled (SPEC §7.5): `volumes`
        /// (mixed volumes in series; `--cells`) or `plug_flow` (parcels
        /// that take the pipe's transport delay, the wall a mixed volume at
        /// the outlet; Co-Simulation only).
        #[arg(long, value_enum, default_value_t = PipeModelArg::Volumes)]
        pipe_model: PipeModelArg,
        /// The cells of a `volumes` pipe: a whole number from 1 or `auto`
        /// (a front spreads over a fifth of the delay).
        #[arg(long, value_parser = parse_cells)]
        cells: Option<models::graph::Cells>,
    },
}

/// `--pipe-model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PipeModelArg {
    /// Mixed volumes in series.
    Volumes,
    /// Plug flow.
    #[value(name = "plug_flow", alias = "plug-flow")]
    PlugFlow,
}

/// `--cells N | auto`.
fn parse_cells(text: &str) -> Result<models::graph::Cells, String> {
    serde_json::from_str::<models::graph::Cells>(&if text == "auto" {
        "\"auto\"".to_owned()
    } else {
        text.to_owned()
    })
    .map_err(|err| err.to_string())
}

/// The most messages of the FMU `dhn simulate` shows on stderr.
const MAX_SHOWN_MESSAGES: usize = 1000;

/// Writes `line` to stderr, ignoring a failure (a terminal gone after
/// SIGHUP must not turn the last message into a panic).
fn stderr_line(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// Prints a line of a command's report on standard output, like
/// `println!`, but a closed pipe (`dhn network line … | head -0`) loses
/// only the report, not the work it reports (already done): no panic, no
/// error; another write error is a warning on standard error.
macro_rules! say {
    ($($arg:tt)*) => {
        stdout_line(&format!($($arg)*))
    };
}

/// [`say!`]'s line.
fn stdout_line(line: &str) {
    match writeln!(std::io::stdout(), "{line}") {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            stderr_line(&format!(
                "dhn: warning: cannot write to standard output: {e}"
            ));
        }
        _ => {}
    }
}

/// `--max-steps`: a count of steps up to 2^53, where t_k = k·T_s stops
/// being exact (a larger one is refused, not lowered).
fn max_steps_parser() -> clap::builder::RangedU64ValueParser<u64> {
    clap::value_parser!(u64).range(0..=cosim::scenario::MAX_EXACT_STEPS as u64)
}

/// The exit status of a run a signal stopped: 128 + its number, as the
/// shell reports a process the signal killed.
fn interrupted_status(error: &anyhow::Error) -> Option<u8> {
    let signal = match (
        error.downcast_ref::<cosim::RunError>(),
        error.downcast_ref::<cosim::simulate::SimulateError>(),
    ) {
        (Some(cosim::RunError::Interrupted { signal, .. }), _)
        | (_, Some(cosim::simulate::SimulateError::Interrupted { signal, .. })) => *signal,
        _ => return None,
    };
    u8::try_from(128 + signal).ok()
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Fmu {
            network,
            out,
            library,
        } => {
            let packed = fmu_pack::write_fmu(&network, &out, library.as_deref())
                .with_context(|| format!("cannot pack the FMU {}", out.display()))?;
            say!(
                "wrote {} (network {}, library {}, GUID {})",
                out.display(),
                network.display(),
                packed.library.display(),
                packed.guid
            );
            Ok(())
        }
        Command::Run {
            scenario,
            out,
            quiet,
            fmu,
            dump_instances,
            cmpc_gap,
            max_steps,
            threads,
            agents,
            broker,
            credentials,
            agent_timeout_ms,
        } => {
            if scenario.as_os_str() == cosim::DEFAULT_SCENARIO && !scenario.is_file() {
                anyhow::bail!(
                    "no scenario given, and the default {} is not in the current directory {}: \
                     run `dhn run` from the repository's root or name a scenario (`dhn run SCENARIO.json`)",
                    cosim::DEFAULT_SCENARIO,
                    std::env::current_dir().map_or_else(|_| "?".to_owned(), |d| d.display().to_string())
                );
            }
            let out = match out {
                Some(out) => out,
                None => cosim::default_out_dir(&scenario)?,
            };
            let options = cosim::RunOptions {
                fmu,
                quiet,
                dump_instances,
                cmpc_gap,
                // At most 2^53 (parsed so), which fits a usize on 64-bit
                // targets.
                max_steps: max_steps.map(|n| usize::try_from(n).unwrap_or(usize::MAX)),
                threads: threads.map(usize::from),
                agents: agents.map(|a| match a {
                    AgentsArg::Threads => cosim::agents::AgentsMode::Threads,
                    AgentsArg::Processes => cosim::agents::AgentsMode::Processes,
                }),
                broker,
                credentials,
                agent_timeout_ms,
            };
            cosim::interrupt::install()
                .context("cannot install the handlers of SIGINT, SIGTERM, SIGHUP and SIGXFSZ")?;
            let summary = cosim::run_scenario(&scenario, &out, &options)?;
            if !quiet {
                say!(
                    "{}: {} steps of {} s; results in {}",
                    scenario.display(),
                    summary.steps_done,
                    models::Num(summary.sample_time_s),
                    out.display()
                );
            }
            Ok(())
        }
        Command::Agent { file } => Ok(cosim::agents::agent::run_agent(&file)?),
        Command::Agents {
            what:
                AgentsCommand::Credentials {
                    scenario,
                    out,
                    port,
                },
        } => {
            let loaded = cosim::Scenario::load(&scenario)?;
            let network = loaded.paper().ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: DMPC's agents run on a network of the paper's form, not a graph",
                    scenario.display()
                )
            })?;
            let names: Vec<String> = network.buildings.iter().map(|b| b.name.clone()).collect();
            for path in cosim::agents::credentials::write(&names, &out, port)? {
                say!("wrote {}", path.display());
            }
            Ok(())
        }
        Command::Solve { instance } => {
            let report = cosim::solve_instance(&instance)?;
            let json = serde_json::to_string_pretty(&report)?;
            // A closed pipe (`dhn solve … | head`) is not an error.
            match writeln!(std::io::stdout(), "{json}") {
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                other => other.context("cannot write the solution to stdout"),
            }
        }
        Command::Simulate {
            fmu,
            stop_time,
            step,
            input,
            input_interpolation,
            max_steps,
            start,
            out,
        } => {
            let out = out.unwrap_or_else(|| {
                let stem = fmu.file_stem().unwrap_or_default().to_string_lossy();
                PathBuf::from(format!("{stem}_out.csv"))
            });
            cosim::interrupt::install()
                .context("cannot install the handlers of SIGINT, SIGTERM, SIGHUP and SIGXFSZ")?;
            let settings = cosim::simulate::Settings {
                stop_time_s: stop_time,
                step_s: step,
                input,
                input_interpolation,
                max_steps,
                start_values: start,
                out,
            };
            // The FMU's messages, the first MAX_SHOWN_MESSAGES of them (each
            // already cut to a few kB by the importer); the rest counted.
            let mut shown = 0usize;
            let summary = cosim::simulate::simulate(&fmu, &settings, &mut |t, line| {
                shown += 1;
                if shown <= MAX_SHOWN_MESSAGES {
                    stderr_line(&format!("t = {} s: {line}", models::Num(t)));
                }
            });
            if shown > MAX_SHOWN_MESSAGES {
                stderr_line(&format!(
                    "dhn: the FMU logged {} more messages, not shown",
                    shown - MAX_SHOWN_MESSAGES
                ));
            }
            let summary = summary.with_context(|| format!("cannot simulate {}", fmu.display()))?;
            if let Some(t) = summary.terminated_at_s {
                stderr_line(&format!(
                    "dhn: the FMU ended the simulation at t = {} s, before the stop time {} s \
                     (fmi2DoStep returned fmi2Discard with fmi2Terminated)",
                    models::Num(t),
                    models::Num(stop_time)
                ));
            }
            say!(
                "{}: {} steps of {} s from t = {} s; {} outputs written to {}",
                fmu.display(),
                summary.steps,
                models::Num(step),
                models::Num(summary.start_time_s),
                summary.outputs.len(),
                summary.out.display()
            );
            Ok(())
        }
        Command::Network { shape } => {
            let (shape, out, template) = match shape {
                import @ NetworkShape::Import { .. } => return import_network(import),
                NetworkShape::Generate {
                    consumers,
                    seed,
                    out,
                    substation,
                    template,
                    pipe_model,
                    cells,
                } => {
                    let graph = cosim::import::generate(&cosim::import::GenerateOptions {
                        consumers,
                        seed,
                        substation,
                        template,
                        pipe_model: pipe_model_of(pipe_model, cells)?,
                    })?;
                    cosim::import::write(&graph, &out)?;
                    say!(
                        "wrote {}: {} nodes, {} consumers, source {}, producer limit {} kg/s",
                        out.display(),
                        graph.nodes.len(),
                        graph.consumers().len(),
                        graph.source,
                        models::Num(graph.producer.max_flow_kg_s)
                    );
                    return Ok(());
                }
                NetworkShape::Line {
                    buildings,
                    out,
                    template,
                } => (cosim::network::Shape::Line { buildings }, out, template),
                NetworkShape::Tree {
                    depth,
                    branching,
                    out,
                    template,
                } => (
                    cosim::network::Shape::Tree { depth, branching },
                    out,
                    template,
                ),
            };
            let network = cosim::network::write_generated(&template, shape, &out)?;
            let names = &network.buildings;
            let count = |n: usize, one: &str, many: &str| match n {
                1 => format!("1 {one}"),
                n => format!("{n} {many}"),
            };
            let leaves = count(
                network.topology().map_or(0, |t| t.leaves().len()),
                "leaf",
                "leaves",
            );
            let buildings = match names.as_slice() {
                [only] => format!("1 building {}", only.name),
                [first, .., last] => {
                    format!("{} buildings {} … {}", names.len(), first.name, last.name)
                }
                [] => count(0, "building", "buildings"),
            };
            say!(
                "wrote {}: {shape} from {} ({buildings}, {leaves}, producer limit {} kg/s)",
                out.display(),
                template.display(),
                models::Num(network.producer.max_flow_kg_s)
            );
            Ok(())
        }
    }
}

/// The pipe model of `--pipe-model` and `--cells`.
fn pipe_model_of(
    pipe_model: PipeModelArg,
    cells: Option<models::graph::Cells>,
) -> anyhow::Result<models::graph::PipeModel> {
    Ok(match (pipe_model, cells) {
        (PipeModelArg::Volumes, cells) => models::graph::PipeModel::Volumes {
            cells: cells.unwrap_or(models::graph::Cells::Count(1)),
        },
        (PipeModelArg::PlugFlow, None) => models::graph::PipeModel::PlugFlow,
        (PipeModelArg::PlugFlow, Some(_)) => {
            anyhow::bail!("--cells is for --pipe-model volumes; a plug-flow pipe has no cells")
        }
    })
}

/// `dhn network import`: the tables read, the network written, the notes
/// and a summary printed.
fn import_network(shape: NetworkShape) -> anyhow::Result<()> {
    let NetworkShape::Import {
        nodes,
        pipes,
        source,
        out,
        consumers,
        substation,
        template,
        density,
        specific_heat,
        viscosity,
        roughness,
        design_delta_t,
        pipe_model,
        cells,
    } = shape
    else {
        return Ok(());
    };
    let pipe_model = pipe_model_of(pipe_model, cells)?;
    {
        let imported = cosim::import::import(&cosim::import::ImportOptions {
            nodes,
            pipes,
            source,
            consumers,
            substation,
            template,
            density_kg_m3: density,
            specific_heat_j_kg_k: specific_heat,
            viscosity_m2_s: viscosity,
            roughness_m: roughness,
            design_delta_t_k: design_delta_t,
            pipe_model,
        })?;
        cosim::import::write(&imported.graph, &out)?;
        for note in &imported.notes {
            say!("note: {note}");
        }
        let g = &imported.graph;
        say!(
            "wrote {}: {} nodes, {} pipes, {} consumers, source {}, producer limit {} kg/s",
            out.display(),
            g.nodes.len(),
            g.nodes.len() - 1,
            g.consumers().len(),
            g.source,
            models::Num(g.producer.max_flow_kg_s)
        );
        Ok(())
    }
}

/// mimalloc instead of the system's allocator: a round of `line-100`
/// allocates and frees many small matrices on two threads, and glibc's
/// malloc and free took about a tenth of `dhn run`'s time there.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc's `mi_option_purge_delay` (15 in the `mimalloc.h` of its v2
/// and v3; libmimalloc-sys does not name it).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// mimalloc keeps the memory it frees instead of giving it back to the
/// system 10 ms later (its default purge delay): the coupled QP's Newton
/// systems free and allocate their buildings' matrices by the thousand,
/// and every page given back was faulted in again and zeroed by the
/// kernel. On a street of 1000 (two DMPC steps) 70–80 thousand page
/// faults became 6500, and the CPU time 23.7 s instead of 25.5–29.3 s;
/// the peak memory is about the same (388 MB against 374 for four steps).
/// The results do not depend on it.
fn keep_freed_memory() {
    // SAFETY: mi_option_set stores an option's value, which mimalloc reads
    // when it would purge; -1 is purge_delay's documented "never".
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
}

fn main() -> ExitCode {
    keep_freed_memory();
    // Every command: a file-size limit is a failed write, not a silent
    // death (`dhn run` and `dhn simulate` also handle the stopping signals,
    // see `cosim::interrupt`).
    if let Err(e) = cosim::interrupt::ignore_file_size_signal() {
        stderr_line(&format!("dhn: warning: cannot ignore SIGXFSZ: {e}"));
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            stderr_line(&format!("dhn: error: {e:#}"));
            interrupted_status(&e).map_or(ExitCode::FAILURE, ExitCode::from)
        }
    }
}
