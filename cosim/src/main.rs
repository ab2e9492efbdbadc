//! `dhn`: the command line of the DHN co-simulation.
//!
//! `dhn fmu [--network FILE] --out PATH [--library PATH]` packs the plant
//! FMU of a network.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "dhn",
    version,
    about = "District heating network co-simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Pack the plant of a network as an FMI 2.0 FMU (Co-Simulation and
    /// Model Exchange).
    Fmu {
        /// The network file (JSON), relative to the current directory.
        #[arg(long, default_value = cosim::DEFAULT_NETWORK)]
        network: PathBuf,
        /// The FMU to write, e.g. `out/dhn_plant.fmu`.
        #[arg(long)]
        out: PathBuf,
        /// The plant's shared library (`libplant_fmu.so`); by default
        /// `$DHN_PLANT_LIBRARY`, else the one next to this executable.
        #[arg(long)]
        library: Option<PathBuf>,
    },
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Fmu {
            network,
            out,
            library,
        } => {
            let packed = cosim::write_fmu(&network, &out, library.as_deref())
                .with_context(|| format!("cannot pack the FMU {}", out.display()))?;
            println!(
                "wrote {} (network {}, library {}, GUID {})",
                out.display(),
                network.display(),
                packed.library.display(),
                packed.guid
            );
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dhn: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
