//! The co-simulation master of `dhn run` (SPEC §4): a deterministic
//! fixed-step loop over the plant FMU.
//!
//! At t_k = k T_s (k from an integer counter, never accumulated): read every
//! output of the plant, hand the controller the [`Measurement`], check its
//! [`Decision`] (a NaN never reaches the plant), set the inputs, and
//! `fmi2DoStep(t_k, T_s)`. No computation delay is modelled: the move
//! computed from y(t_k) acts over [t_k, t_k+1). The master reaches the plant
//! only through the FMU it loads ([`crate::fmi`]), as any importer would.
//!
//! Outputs in the run's directory: `results.csv`, `timings.csv`,
//! `summary.json` and the plots (see [`crate::output`]); for DMPC also
//! `coordination.csv` and the `coordination` convergence plot (for ADMM
//! also as `admm.csv` and `admm`), read from the concrete
//! [`controller::Dmpc`] ([`BuiltController::Dmpc`]) after each decision.
//! With [`RunOptions::cmpc_gap`], the CMPC oracle (SPEC §3.4) is solved
//! from every DMPC decision's state and plan (and from CMPC's second
//! starts if that stops short), its relative gap written as
//! `ctrl.cmpc_gap`. A run that stops midway keeps everything up to the
//! failure and says so; a panic in the controller or the master is such a
//! failure ([`guard`]), and a signal ([`crate::interrupt`]) stops the run at
//! the next communication point with `"status": "interrupted"`. The output
//! folder is held by one run at a time and rid of an earlier run's outputs
//! first ([`OutputFolder`]); the controller's solves and fallbacks are
//! counted into the summary ([`ControllerHealth`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use controller::dmpc::Coordination;
use controller::{termination_code, CentralizedProblem, ControllerError, Decision, Measurement};
use models::{Num, Segment, StateLayout};

use crate::fmi::{Causality, FmiError, Fmu, Instance, StepOutcome, VariableType};
use crate::interrupt;
use crate::output::metrics::{self, BuildingSeries};
use crate::output::plots::CoordinationPlotData;
use crate::output::plots::{self, BuildingTrace, PlotData};
use crate::output::{
    ControllerHealth, CoordinationLog, CoordinationStep, CoordinationSummary, CsvLog, OutputError,
    OutputFolder, Progress, RunStatus, RunSummary, TimingSummary,
};
use crate::scenario::{BuiltController, Limits, Scenario, DEFAULT_MAX_STEPS};

mod error;
mod guard;
mod plausible;
mod record;
mod wiring;

pub use error::{Failure, RunError};

use record::{draw_plots, Record};
use wiring::{check_decision, Wiring};

/// Name of the plant instance.
const INSTANCE_NAME: &str = "plant";
/// At most this many warnings are kept in the summary.
const MAX_WARNINGS: usize = 100;

/// How to run a scenario.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunOptions {
    /// A prebuilt plant FMU, overriding the scenario's `fmu`.
    pub fmu: Option<PathBuf>,
    /// No progress bar and no warnings on stderr.
    pub quiet: bool,
    /// Write every optimization problem the controller solves to
    /// `DIR/instances/` (replayable with `dhn solve`).
    pub dump_instances: bool,
    /// DMPC only: after every decision, solve CMPC from the same state
    /// started from the DMPC plan and write the relative gap of the DMPC
    /// plan's centralized cost (`ctrl.cmpc_gap`, `ctrl.cmpc_status`).
    /// Slow: one centralized NLP per step.
    pub cmpc_gap: bool,
    /// The most steps the run may take (`None`: [`DEFAULT_MAX_STEPS`]);
    /// a longer scenario is refused before anything is written.
    pub max_steps: Option<usize>,
    /// DMPC only: the threads of a round's local work (`None`: the
    /// machine's cores). The results do not depend on it.
    pub threads: Option<usize>,
    /// DMPC only: where the agents run, overriding the scenario's
    /// `agents.mode` (SPEC §8).
    pub agents: Option<crate::agents::AgentsMode>,
    /// With agents in processes: an external broker instead of the
    /// embedded one.
    pub broker: Option<crate::agents::BrokerAddress>,
    /// With an external broker: the logins (`dhn agents credentials`'s
    /// `agents.json`).
    pub credentials: Option<PathBuf>,
    /// With agents in processes: the bound of every wait \[ms\],
    /// overriding the scenario's `agents.timeout_s`.
    pub agent_timeout_ms: Option<u64>,
}

/// The diagnostics [`RunOptions::cmpc_gap`] adds to `results.csv`.
const CMPC_GAP_COLUMNS: [&str; 2] = ["cmpc_gap", "cmpc_status"];

/// Writes the problems of step `k` as `DIR/instances/step-<k>-<label>.json`.
fn dump_problems(out_dir: &Path, k: usize, problems: Vec<(String, String)>) -> Result<(), Failure> {
    let dir = out_dir.join(crate::INSTANCES_DIR);
    for (label, json) in problems {
        let path = dir.join(format!("step-{k:05}-{label}.json"));
        std::fs::create_dir_all(&dir)
            .and_then(|()| std::fs::write(&path, json))
            .map_err(|source| OutputError::Io { path, source })?;
    }
    Ok(())
}

/// The scenario `dhn run` runs when given none (relative to the current
/// directory): the paper's 24 h DMPC day (SPEC §5.1).
pub const DEFAULT_SCENARIO: &str = "scenarios/paper/dmpc-24h.json";

/// The default output directory of a scenario: `out/<scenario stem>/`. A
/// stem that is not a folder name of its own (`...json` has the stem `..`,
/// which would make the folder `out/..`, the current directory) is an
/// error asking for `--out`: a default folder stays inside `out/`.
pub fn default_out_dir(scenario: &Path) -> Result<PathBuf, RunError> {
    let stem = scenario.file_stem().unwrap_or_default();
    let mut components = Path::new(stem).components();
    match (components.next(), components.next()) {
        (Some(std::path::Component::Normal(name)), None) => Ok(Path::new("out").join(name)),
        _ => Err(RunError::NoDefaultOut {
            scenario: scenario.to_owned(),
            stem: stem.to_string_lossy().into_owned(),
        }),
    }
}

/// Runs the scenario file at `path`, writing its outputs into `out_dir`
/// (created). A run that fails after it has started returns
/// [`RunError::Failed`], the outputs up to the failure written.
pub fn run_scenario(
    path: &Path,
    out_dir: &Path,
    options: &RunOptions,
) -> Result<RunSummary, RunError> {
    let limits = Limits {
        max_steps: options.max_steps.unwrap_or(DEFAULT_MAX_STEPS),
    };
    let scenario = Scenario::load_with(path, &limits)?;
    let mut controller = scenario.build_controller()?;
    if let BuiltController::Dmpc(dmpc) = &mut controller {
        dmpc.set_threads(options.threads.unwrap_or_else(|| {
            std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
        }));
    }
    let mode = options.agents.unwrap_or(scenario.agents.mode);
    if mode == crate::agents::AgentsMode::Processes {
        controller = crate::agents::processes::with_agent_processes(
            &scenario, controller, out_dir, options,
        )?;
    }
    run_with_controller(&scenario, controller, out_dir, options)
}

/// Runs a loaded scenario with the given controller (the scenario's own,
/// [`Scenario::build_controller`], or one of the caller's), writing its
/// outputs into `out_dir` (created, then held for the run: see
/// [`OutputFolder`]). A run that fails after it has started returns
/// [`RunError::Failed`] (a panic in the controller or the master is such a
/// failure), one stopped by a signal [`RunError::Interrupted`]; either
/// way the outputs up to then and the summary are written. What degraded
/// the controller's decisions is printed on stderr at the end, even when
/// quiet.
pub fn run_with_controller(
    scenario: &Scenario,
    mut controller: BuiltController,
    out_dir: &Path,
    options: &RunOptions,
) -> Result<RunSummary, RunError> {
    if options.cmpc_gap && controller.dmpc().is_none() {
        return Err(RunError::CmpcGap {
            controller: controller.as_controller().name().to_owned(),
        });
    }
    let out_dir_error = |source| RunError::OutDir {
        path: out_dir.to_owned(),
        source,
    };
    match std::fs::metadata(out_dir) {
        Ok(m) if !m.is_dir() => {
            return Err(out_dir_error(std::io::Error::other(format!(
                "it is {}: expected a folder (or a new name)",
                models::file::type_name(m.file_type())
            ))))
        }
        _ => std::fs::create_dir_all(out_dir).map_err(out_dir_error)?,
    }
    let folder = OutputFolder::claim(out_dir)?;
    let started = Instant::now();
    // Inexact ADMM stops every subproblem after a few SQP iterations by
    // design; ALADIN's local solves run to convergence, so theirs are
    // warned about.
    let inexact_solves = controller
        .dmpc()
        .is_some_and(|d| matches!(d.tuning().coordination, Coordination::Admm(_)));
    let mut record = Record::new(controller.as_controller().name(), inexact_solves);
    record.coordination_method = controller.dmpc().map(|d| {
        let c = &d.tuning().coordination;
        (c.method(), c.round_limit())
    });
    let mut progress = Progress::new(scenario.steps, options.quiet);
    let outcome = guard::catching_panics(|| {
        simulate(
            scenario,
            out_dir,
            options,
            &mut controller,
            &mut record,
            &mut progress,
        )
    })
    .unwrap_or_else(|message| {
        Err(Failure::Panic {
            steps_done: record.steps_done,
            message,
        })
    });
    progress.finish();
    let mut failure = outcome.err();
    if scenario.plots && !record.points.is_empty() && !interrupt::hurried() {
        if let Err(e) = draw_plots(scenario, &record, out_dir) {
            match failure {
                None => failure = Some(e.into()),
                Some(_) => {
                    record.warn(format!("plots: {e}"));
                }
            }
        }
    }
    let mut summary = record.summary(
        scenario,
        failure.as_ref().map(|f| error_chain(f)),
        started.elapsed().as_secs_f64(),
    );
    let signal = match failure {
        Some(Failure::Interrupted { signal, .. }) => Some(signal),
        _ => None,
    };
    if signal.is_some() {
        summary.status = RunStatus::Interrupted;
    }
    if let Some(ended @ Failure::PlantTerminated { .. }) = &failure {
        // The plant's own end: the run's, not a failure.
        let message = ended.to_string();
        crate::output::stderr_line(&format!("dhn: {message}"));
        summary.status = RunStatus::TerminatedEarly;
        summary.error = None;
        summary.warnings.insert(0, message);
        failure = None;
    }
    if !folder.is_in_place() {
        // Its files are gone with it (or are in a folder no one can reach):
        // say so rather than that the results are in it.
        return Err(RunError::OutDirGone {
            out_dir: out_dir.to_owned(),
            steps_done: record.steps_done,
            steps: scenario.steps,
        });
    }
    if let Err(e) = summary.write(&out_dir.join("summary.json")) {
        failure.get_or_insert(e.into());
    }
    interrupt::finished();
    for warning in summary.controller_health.warnings() {
        crate::output::stderr_line(&format!("dhn: warning: {warning}"));
    }
    let (steps_done, steps) = (record.steps_done, scenario.steps);
    match (failure, signal) {
        (None, _) => Ok(summary),
        (Some(Failure::Interrupted { .. }), Some(signal)) => Err(RunError::Interrupted {
            out_dir: out_dir.to_owned(),
            steps_done,
            steps,
            signal,
        }),
        (Some(cause), _) => Err(RunError::Failed {
            out_dir: out_dir.to_owned(),
            steps_done,
            steps,
            cause: Box::new(cause),
        }),
    }
}

/// An error and its sources, joined by `: `.
fn error_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// A temporary folder of the packed FMU: removed on drop, and by a forced
/// end while it lives (fields drop in order: the folder, then its
/// registration).
type PackedDir = (tempfile::TempDir, interrupt::Temporary);

/// The FMU to load: the given one, or one packed for the network into a
/// temporary directory (kept alive by the returned guard).
fn plant_fmu(
    scenario: &Scenario,
    options: &RunOptions,
) -> Result<(PathBuf, Option<PackedDir>), Failure> {
    if let Some(fmu) = options.fmu.as_ref().or(scenario.fmu.as_ref()) {
        return Ok((fmu.clone(), None));
    }
    let dir = tempfile::tempdir().map_err(Failure::TempDir)?;
    let registered = interrupt::Temporary::register(dir.path());
    let path = dir.path().join(fmu_pack::fmu_file_name());
    fmu_pack::write_fmu(&scenario.network_path, &path, None)?;
    Ok((path, Some((dir, registered))))
}

fn fmi<T>(context: impl FnOnce() -> String, result: Result<T, FmiError>) -> Result<T, Failure> {
    result.map_err(|source| Failure::Fmi {
        context: context(),
        source,
    })
}

/// Opens, initializes and steps the plant; fills `record` as it goes.
fn simulate(
    scenario: &Scenario,
    out_dir: &Path,
    options: &RunOptions,
    built: &mut BuiltController,
    record: &mut Record,
    progress: &mut Progress,
) -> Result<(), Failure> {
    let (fmu_path, _packed) = plant_fmu(scenario, options)?;
    let fmu = fmi(
        || format!("cannot open the FMU {}", fmu_path.display()),
        Fmu::open(&fmu_path),
    )?;
    if let Some(warning) = wiring::check_network(&fmu, &fmu_path, scenario)? {
        record.report(progress, warning);
    }
    let wiring = Wiring::new(&fmu, &fmu_path, scenario)?;
    record.picks = Some(wiring.picks.clone());
    record.energy_buildings = wiring.energy.as_ref().map_or(0, |e| e.buildings);
    let mut instance = fmi(
        || format!("cannot instantiate the FMU {}", fmu_path.display()),
        fmu.instantiate(INSTANCE_NAME),
    )?;
    let oracle = match built.dmpc().filter(|_| options.cmpc_gap) {
        Some(dmpc) => Some(
            CentralizedProblem::new(dmpc.network(), scenario.sample_time_s, *dmpc.tuning())
                .map_err(Failure::Oracle)?,
        ),
        None => None,
    };
    // The coordination's log, and ADMM's under the paper's name.
    let mut logs: Vec<CoordinationLog> = Vec::new();
    if let Some(dmpc) = built.dmpc() {
        let c = &dmpc.tuning().coordination;
        let mut columns = c.columns();
        if dmpc.has_remote_agents() {
            columns.extend(controller::dmpc::TRAFFIC_COLUMNS);
        }
        logs.push(CoordinationLog::create(
            &out_dir.join("coordination.csv"),
            "round",
            &columns,
        )?);
        if matches!(c, Coordination::Admm(_)) {
            logs.push(CoordinationLog::create(
                &out_dir.join("admm.csv"),
                "iteration",
                &columns,
            )?);
        }
    }
    let controller_name = built.as_controller().name().to_owned();
    let mut diagnostic_names = built.as_controller().diagnostic_names();
    let controller_diagnostics = diagnostic_names.len();
    if oracle.is_some() {
        diagnostic_names.extend(CMPC_GAP_COLUMNS.map(str::to_owned));
    }
    let decided_end = wiring.inputs.len() - wiring.driven.len();
    let decided_inputs: Vec<String> = wiring.inputs[1..decided_end]
        .iter()
        .map(|(n, _)| n.clone())
        .collect();

    let mut header = vec!["time".to_owned()];
    header.extend(wiring.outputs.iter().map(|(n, _)| n.clone()));
    header.extend(wiring.inputs.iter().map(|(n, _)| n.clone()));
    header.extend(diagnostic_names.iter().map(|n| format!("ctrl.{n}")));
    let mut results = CsvLog::create(&out_dir.join("results.csv"), &header)?;
    let mut timings = CsvLog::create(
        &out_dir.join("timings.csv"),
        &[
            "step".to_owned(),
            "time".to_owned(),
            "controller_s".to_owned(),
            "plant_s".to_owned(),
            "broker_wait_s".to_owned(),
        ],
    )?;

    initialize(scenario, &wiring, &mut instance, record, progress)?;

    let input_vrs: Vec<u32> = wiring.inputs.iter().map(|(_, vr)| *vr).collect();
    let output_vrs: Vec<u32> = wiring.outputs.iter().map(|(_, vr)| *vr).collect();
    let mut y = vec![0.0; output_vrs.len()];
    let read = |instance: &mut Instance, y: &mut [f64], t: f64| {
        fmi(
            || format!("cannot read the plant's outputs at t = {} s", Num(t)),
            instance.get_real(&output_vrs, y),
        )?;
        wiring.check_outputs(t, y)
    };
    read(&mut instance, &mut y, 0.0)?;
    let steps = scenario.steps;
    let row = |t: f64, y: &[f64], u: Option<(&[f64], &[f64])>| {
        let mut cells = vec![Some(t)];
        cells.extend(y.iter().map(|v| Some(*v)));
        if let Some((u, d)) = u {
            cells.extend(u.iter().chain(d).map(|v| Some(*v)));
        }
        cells
    };
    let mut energy = wiring.energy.as_ref().map(|e| vec![0.0; e.vrs.len()]);
    for k in 0..=steps {
        let t = scenario.time_s(k);
        record.points.push(y.clone());
        if let (Some(picks), Some(e)) = (&wiring.energy, energy.as_mut()) {
            fmi(
                || {
                    format!(
                        "cannot read the plant's heats since the start at t = {} s",
                        Num(t)
                    )
                },
                instance.get_real(&picks.vrs, e),
            )?;
            record.add_energy(e);
        }
        progress.set(k);
        if k == steps {
            results.write_row(&row(t, &y, None))?;
            break;
        }
        if let Some(signal) = interrupt::requested() {
            results.write_row(&row(t, &y, None))?;
            return Err(Failure::Interrupted { signal, time_s: t });
        }
        let measurement = wiring.measurement(t, &y);
        let clock = Instant::now();
        let decided = guard::catching_panics(|| built.as_controller().decide(&measurement));
        let controller_s = clock.elapsed().as_secs_f64();
        let broker_wait_s = built
            .dmpc()
            .map_or(0.0, controller::Dmpc::last_broker_wait_s);
        if let Some(signal) = interrupt::requested() {
            // A decision the signal cut short is not applied.
            results.write_row(&row(t, &y, None))?;
            return Err(Failure::Interrupted { signal, time_s: t });
        }
        if options.dump_instances && decided.is_ok() {
            let problems = built.as_controller().last_problems();
            if k == 0 && problems.is_empty() {
                let line = format!(
                    "--dump-instances: the `{controller_name}` controller has no problems to write \
                     (DecMPC and CMPC write theirs for `dhn solve`): nothing goes to {}",
                    out_dir.join(crate::INSTANCES_DIR).display()
                );
                record.report(progress, line);
            }
            dump_problems(out_dir, k, problems)?;
        }
        let checked = match decided {
            Ok(Ok(d)) => check_decision(&d, &decided_inputs, controller_diagnostics)
                .map(|()| d)
                .map_err(|what| Failure::Decision {
                    controller: controller_name.clone(),
                    time_s: t,
                    what,
                }),
            Ok(Err(source)) => Err(Failure::Controller {
                controller: controller_name.clone(),
                time_s: t,
                source,
            }),
            Err(message) => Err(Failure::ControllerPanic {
                controller: controller_name.clone(),
                time_s: t,
                message,
            }),
        };
        let mut decision = match checked {
            Ok(d) => {
                record.health.add(&d.health);
                d
            }
            Err(failure) => {
                results.write_row(&row(t, &y, None))?;
                return Err(failure);
            }
        };
        if let Some(dmpc) = built.dmpc() {
            record.health.agent_restarts = dmpc.agent_restarts();
            record.health.messages_dropped = dmpc.dropped_messages();
            if let Some(report) = dmpc.last_report() {
                for log in &mut logs {
                    log.write(t, report)?;
                }
                record.coordination.push(CoordinationStep::of(t, report));
                if let controller::dmpc::CoordinationTermination::Failed(why) = &report.termination
                {
                    let line = format!("t = {} s: the coordination failed: {why}", Num(t));
                    record.report(progress, line);
                }
            }
            if let Some(oracle) = &oracle {
                let gap = dmpc
                    .last_snapshot()
                    .ok_or(ControllerError::NoDecision)
                    .and_then(|snapshot| oracle.oracle(snapshot, &dmpc.tuning().sqp));
                match gap {
                    Ok(gap) => decision
                        .diagnostics
                        .extend([gap.relative_gap, termination_code(&gap.termination)]),
                    Err(why) => {
                        let line = format!("t = {} s: CMPC oracle: {why}", Num(t));
                        record.report(progress, line);
                        decision.diagnostics.extend([f64::NAN, f64::NAN]);
                    }
                }
            }
        }
        let mut u = vec![
            scenario.ambient_k.value_at(t),
            decision.supply_temp_set_k,
            decision.producer_flow_set_kg_s,
        ];
        u.extend(&decision.flow_requests_kg_s);
        u.extend(wiring.driven.iter().map(|d| d.value_at(scenario, t)));

        let clock = Instant::now();
        let set = instance.set_real(&input_vrs, &u);
        collect_warnings(&mut instance, t, record, progress);
        if let Err(source) = set {
            results.write_row(&row(t, &y, None))?;
            return Err(Failure::Fmi {
                context: format!("the plant rejected the inputs at t = {} s", Num(t)),
                source,
            });
        }
        results.write_row(&row(t, &y, Some((&u, &decision.diagnostics))))?;
        let stepped = instance.do_step(t, scenario.sample_time_s);
        collect_warnings(&mut instance, t, record, progress);
        let outcome = fmi(
            || {
                format!(
                    "fmi2DoStep({}, {}) failed",
                    Num(t),
                    Num(scenario.sample_time_s)
                )
            },
            stepped,
        )?;
        let t_next = scenario.time_s(k + 1);
        if let StepOutcome::Terminated { time_s } = outcome {
            // The last row, at the time the plant reached, without inputs
            // (like t_N's); a whole step counts as taken.
            read(&mut instance, &mut y, time_s)?;
            results.write_row(&row(time_s, &y, None))?;
            if time_s == t_next {
                let plant_s = clock.elapsed().as_secs_f64();
                record.points.push(y.clone());
                record.controller_s.push(controller_s);
                record.plant_s.push(plant_s);
                record.steps_done = k + 1;
                timings.write_row(&timing_row(k, t, controller_s, plant_s, broker_wait_s))?;
            }
            let terminated = instance.terminate();
            collect_warnings(&mut instance, time_s, record, progress);
            fmi(|| "fmi2Terminate failed".to_owned(), terminated)?;
            return Err(Failure::PlantTerminated {
                time_s,
                step_from_s: t,
                step_s: scenario.sample_time_s,
                steps_done: record.steps_done,
                steps,
            });
        }
        read(&mut instance, &mut y, t_next)?;
        let plant_s = clock.elapsed().as_secs_f64();
        record.controller_s.push(controller_s);
        record.plant_s.push(plant_s);
        record.steps_done = k + 1;
        timings.write_row(&timing_row(k, t, controller_s, plant_s, broker_wait_s))?;
    }
    let terminated = instance.terminate();
    collect_warnings(&mut instance, scenario.duration_s, record, progress);
    fmi(|| "fmi2Terminate failed".to_owned(), terminated)
}

/// Sets the producer mode, the initial temperatures and the inputs before
/// the first decision (the producer's initial set-points, T_amb(0), no
/// flow requested), then initializes the plant.
fn initialize(
    scenario: &Scenario,
    wiring: &Wiring,
    instance: &mut Instance,
    record: &mut Record,
    progress: &Progress,
) -> Result<(), Failure> {
    let (mode_vr, mode) = wiring.mode;
    let result = instance.set_integer(&[mode_vr], &[mode]);
    collect_warnings(instance, 0.0, record, progress);
    fmi(|| format!("cannot set HP.mode = {mode}"), result)?;

    let (vrs, values): (Vec<u32>, Vec<f64>) = wiring.starts.iter().copied().unzip();
    let result = instance.set_real(&vrs, &values);
    collect_warnings(instance, 0.0, record, progress);
    fmi(|| "cannot set the initial temperatures".to_owned(), result)?;

    let mut u = vec![
        scenario.ambient_k.value_at(0.0),
        scenario.producer.initial_supply_temp_k,
        scenario.producer.initial_flow_kg_s,
    ];
    u.resize(wiring.inputs.len() - wiring.driven.len(), 0.0);
    u.extend(wiring.driven.iter().map(|d| d.value_at(scenario, 0.0)));
    let vrs: Vec<u32> = wiring.inputs.iter().map(|(_, vr)| *vr).collect();
    let result = instance.set_real(&vrs, &u);
    collect_warnings(instance, 0.0, record, progress);
    fmi(|| "cannot set the initial inputs".to_owned(), result)?;

    let result = instance.setup_experiment(0.0, Some(scenario.duration_s));
    collect_warnings(instance, 0.0, record, progress);
    fmi(|| "fmi2SetupExperiment failed".to_owned(), result)?;
    let result = instance.enter_initialization_mode();
    collect_warnings(instance, 0.0, record, progress);
    fmi(|| "fmi2EnterInitializationMode failed".to_owned(), result)?;
    let result = instance.exit_initialization_mode();
    collect_warnings(instance, 0.0, record, progress);
    fmi(|| "fmi2ExitInitializationMode failed".to_owned(), result)
}

/// Moves the FMU's warnings into the record and onto stderr.
fn collect_warnings(instance: &mut Instance, t: f64, record: &mut Record, progress: &Progress) {
    for warning in instance.take_warnings() {
        let line = format!("t = {} s: {warning}", Num(t));
        record.report(progress, line);
    }
}

#[cfg(test)]
mod tests;

/// A row of `timings.csv`: the step k, t_k and its times \[s\].
fn timing_row(
    k: usize,
    t: f64,
    controller_s: f64,
    plant_s: f64,
    broker_wait_s: f64,
) -> [Option<f64>; 5] {
    [
        Some(k as f64),
        Some(t),
        Some(controller_s),
        Some(plant_s),
        Some(broker_wait_s),
    ]
}
