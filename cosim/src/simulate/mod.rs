//! `dhn simulate`: a generic fixed-step run of any FMI 2.0 Co-Simulation
//! FMU, like `fmpy simulate`.
//!
//! The sequence is the one fmpy's `simulate_fmu` follows, so that the two
//! give the same outputs for the same FMU, inputs and step:
//!
//! 1. `fmi2SetupExperiment(t_0, stop)` with t_0 the DefaultExperiment's
//!    startTime (else 0) and no tolerance;
//! 2. the start values (`--start NAME=VALUE`), each parsed by its variable's
//!    type;
//! 3. `fmi2EnterInitializationMode`, the inputs at t_0,
//!    `fmi2ExitInitializationMode`, then the outputs at t_0 are recorded;
//! 4. for k = 0, 1, …: the inputs at t_k, `fmi2DoStep(t_k, t_{k+1} − t_k)`,
//!    the outputs at t_{k+1}. Communication points are t_k = t_0 + k·H,
//!    computed from the integer k, never by repeated addition.
//!
//! Inputs come from a CSV file: a `time` column (s, strictly increasing),
//! then input variables by name. Each row's values hold from its time to
//! the next row's (zero-order hold): over [t_k, t_{k+1}) the FMU gets the
//! row with the largest time ≤ t_k (within 1e-9 relative). The output CSV
//! has `time`, then every output variable by name (Booleans as 0 and 1),
//! one row per communication point including t_0; numbers are written in
//! Rust's shortest round-trip form, so they read back bit for bit.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use crate::fmi::{FmiError, Fmu, Instance, ModelDescription};

mod inputs;
mod outputs;

use inputs::parse_start;
pub use inputs::InputTable;
use outputs::Outputs;

/// Relative slack in comparing times (stop time, input row times).
const TIME_SLACK: f64 = 1e-9;

/// What to simulate: plain settings, checked by [`Settings::validate`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Settings {
    /// Stop time [s]; `stop_time_s − t_0` must be a whole number of steps.
    pub stop_time_s: f64,
    /// Communication step H [s], positive.
    pub step_s: f64,
    /// The input CSV file, if any.
    pub input: Option<PathBuf>,
    /// Start values by variable name, applied before initialization.
    pub start_values: Vec<StartValue>,
    /// The output CSV file.
    pub out: PathBuf,
}

/// A `NAME=VALUE` start value; the value is parsed by the variable's type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StartValue {
    /// The variable's name.
    pub name: String,
    /// The value as written.
    pub value: String,
}

impl std::str::FromStr for StartValue {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.split_once('=') {
            Some((name, value)) if !name.trim().is_empty() => Ok(Self {
                name: name.trim().to_owned(),
                value: value.trim().to_owned(),
            }),
            _ => Err(format!("{s:?} is not NAME=VALUE")),
        }
    }
}

/// Why a simulation could not run or stopped.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// The settings are unusable.
    #[error("{0}")]
    Settings(String),
    /// The FMU could not be opened, instantiated or initialized.
    #[error(transparent)]
    Fmi(#[from] FmiError),
    /// A start value names no variable or does not parse.
    #[error("--start {name}={value}: {message}")]
    Start {
        /// The variable's name.
        name: String,
        /// The value given.
        value: String,
        /// What is wrong.
        message: String,
    },
    /// The input CSV is unusable.
    #[error("input file {}: {message}", path.display())]
    Input {
        /// The CSV file.
        path: PathBuf,
        /// What is wrong, with the line.
        message: String,
    },
    /// The output CSV could not be written.
    #[error("cannot write {}", path.display())]
    Output {
        /// The CSV file.
        path: PathBuf,
        /// The error.
        #[source]
        source: io::Error,
    },
    /// A call failed during the run; the output up to the failure is kept.
    #[error("the run failed at t = {time_s} s after {rows} output rows (kept in {}): {source}", out.display())]
    Run {
        /// The communication point of the failed call [s].
        time_s: f64,
        /// Rows written (including t_0's).
        rows: usize,
        /// The output CSV.
        out: PathBuf,
        /// The FMU's error.
        #[source]
        source: FmiError,
    },
}

/// What a finished run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The start time t_0 [s].
    pub start_time_s: f64,
    /// Number of steps taken.
    pub steps: u64,
    /// Output rows written (steps + 1).
    pub rows: usize,
    /// The output variables, in column order.
    pub outputs: Vec<String>,
    /// The output CSV.
    pub out: PathBuf,
}

impl Settings {
    /// Checks the step and the stop time (against the start time t_0):
    /// H > 0 and stop − t_0 a whole, positive-or-zero number of steps
    /// (within 1e-9 relative); returns that number.
    pub fn validate(&self, start_time_s: f64) -> Result<u64, SimulateError> {
        let h = self.step_s;
        if !(h.is_finite() && h > 0.0) {
            return Err(SimulateError::Settings(format!(
                "--step {h}: expected a positive number of seconds"
            )));
        }
        let span = self.stop_time_s - start_time_s;
        if !span.is_finite() || span < -TIME_SLACK * start_time_s.abs().max(1.0) {
            return Err(SimulateError::Settings(format!(
                "--stop-time {}: expected a time at or after the start time {start_time_s} s",
                self.stop_time_s
            )));
        }
        let n = (span / h).round().max(0.0);
        let last = start_time_s + n * h;
        if (last - self.stop_time_s).abs() > TIME_SLACK * self.stop_time_s.abs().max(h) {
            return Err(SimulateError::Settings(format!(
                "--stop-time {}: not a whole number of --step {h} s after the start time {start_time_s} s \
                 (partial last steps are not taken); the nearest are {} and {}",
                self.stop_time_s,
                start_time_s + (span / h).floor() * h,
                start_time_s + (span / h).ceil() * h
            )));
        }
        // `n` is a non-negative whole number well below 2^53.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        Ok(n as u64)
    }
}

/// The t_0 of an FMU: its DefaultExperiment startTime, else 0.
pub fn start_time(md: &ModelDescription) -> f64 {
    md.default_experiment
        .and_then(|d| d.start_time)
        .unwrap_or(0.0)
}

/// Runs the FMU at `fmu_path` with `settings`, writing the output CSV;
/// `warn(t, line)` receives each message the FMU logged (warnings) with
/// the communication point it was logged at. If a call fails mid-run, the
/// rows written so far are kept and [`SimulateError::Run`] says where.
pub fn simulate(
    fmu_path: &Path,
    settings: &Settings,
    warn: &mut dyn FnMut(f64, &str),
) -> Result<Summary, SimulateError> {
    let fmu = Fmu::open(fmu_path)?;
    let md = fmu.model_description();
    let t0 = start_time(md);
    let steps = settings.validate(t0)?;
    let inputs = match &settings.input {
        Some(path) => Some(InputTable::from_csv(path, md)?),
        None => None,
    };
    if let Some(first) = inputs.as_ref().and_then(|i| i.times.first()) {
        if *first > t0 + TIME_SLACK * t0.abs().max(1.0) {
            return Err(SimulateError::Input {
                path: settings.input.clone().unwrap_or_default(),
                message: format!(
                    "the first row is at {first} s, after the start time {t0} s: no input is defined at the start"
                ),
            });
        }
    }
    let starts = settings
        .start_values
        .iter()
        .map(|s| parse_start(md, s))
        .collect::<Result<Vec<_>, _>>()?;
    let outputs = Outputs::new(md);

    let mut instance = fmu.instantiate(&md.model_name)?;
    let mut flush = |instance: &mut Instance, t: f64| {
        for line in instance.take_warnings() {
            warn(t, &line);
        }
    };
    let setup = (|| -> Result<(), FmiError> {
        instance.setup_experiment(t0, Some(settings.stop_time_s))?;
        for (vr, value) in &starts {
            value.set(&mut instance, *vr)?;
        }
        instance.enter_initialization_mode()?;
        if let Some(inputs) = &inputs {
            inputs.apply(&mut instance, t0)?;
        }
        instance.exit_initialization_mode()
    })();
    flush(&mut instance, t0);
    setup?;

    let out = &settings.out;
    let output_error = |source| SimulateError::Output {
        path: out.clone(),
        source,
    };
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(output_error)?;
    }
    let file = File::create(out).map_err(output_error)?;
    let mut writer = csv::Writer::from_writer(io::BufWriter::new(file));
    writer
        .write_record(outputs.header())
        .map_err(|e| output_error(io::Error::other(e)))?;

    // Communication points from the integer counter: t_k = t_0 + k·H.
    let point = |k: u64| t0 + k as f64 * settings.step_s;
    let mut rows = 0;
    let mut failure = None;
    let mut write_error = None;
    let mut record = |instance: &mut Instance, t: f64, rows: &mut usize| -> Result<(), FmiError> {
        let values = outputs.read(instance, t)?;
        if write_error.is_none() {
            match writer.write_record(values) {
                Ok(()) => *rows += 1,
                Err(e) => write_error = Some(e),
            }
        }
        Ok(())
    };
    if let Err(e) = record(&mut instance, t0, &mut rows) {
        failure = Some((t0, e));
    }
    for k in 0..steps {
        if failure.is_some() {
            break;
        }
        let (t, t_next) = (point(k), point(k + 1));
        let step = (|| -> Result<(), FmiError> {
            if let Some(inputs) = &inputs {
                inputs.apply(&mut instance, t)?;
            }
            instance.do_step(t, t_next - t)
        })();
        flush(&mut instance, t);
        match step.and_then(|()| record(&mut instance, t_next, &mut rows)) {
            Ok(()) => flush(&mut instance, t_next),
            Err(e) => failure = Some((t, e)),
        }
    }
    if let Some(e) = write_error {
        return Err(SimulateError::Output {
            path: out.clone(),
            source: io::Error::other(e),
        });
    }
    writer
        .into_inner()
        .map_err(|e| output_error(e.into_error()))?
        .flush()
        .map_err(output_error)?;
    if let Some((time_s, source)) = failure {
        return Err(SimulateError::Run {
            time_s,
            rows,
            out: out.clone(),
            source,
        });
    }
    instance.terminate()?;
    flush(&mut instance, point(steps));
    Ok(Summary {
        start_time_s: t0,
        steps,
        rows,
        outputs: outputs.names,
        out: out.clone(),
    })
}
