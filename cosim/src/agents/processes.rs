//! `dhn run --agents processes`: the broker (embedded, or the one of
//! `--broker` with the logins of `--credentials`), one agent process per
//! building, and the scenario's DMPC turned to them.

use std::path::Path;

use controller::Dmpc;

use super::credentials::Credentials;
use super::master::AgentProcesses;
use super::{broker, AgentFile, AgentSettings, AgentsError};
use crate::run::{RunError, RunOptions};
use crate::scenario::{BuiltController, Scenario};

/// The scenario's DMPC with its agents in processes, started here; their
/// files and logs in `out_dir/agents/`.
pub fn with_agent_processes(
    scenario: &Scenario,
    controller: BuiltController,
    out_dir: &Path,
    options: &RunOptions,
) -> Result<BuiltController, RunError> {
    let BuiltController::Dmpc(dmpc) = controller else {
        return Err(AgentsError::Agent(
            "--agents processes runs DMPC's buildings as processes: the scenario's controller is not `dmpc`"
                .to_owned(),
        )
        .into());
    };
    if options.cmpc_gap {
        return Err(AgentsError::Agent(
            "--cmpc-gap needs every building's plan in one process: use --agents threads"
                .to_owned(),
        )
        .into());
    }
    let settings = AgentSettings {
        timeout_s: options
            .agent_timeout_ms
            .map(|ms| ms as f64 / 1000.0)
            .or(scenario.agents.timeout_s),
        ..scenario.agents
    };
    let timeout_s = settings.timeout_for(scenario.sample_time_s);
    let credentials = match &options.credentials {
        Some(path) => Some(Credentials::read(path)?),
        None => None,
    };
    let broker = match &options.broker {
        Some(b) => b.clone(),
        None => broker::start()?,
    };
    let stem = scenario
        .path
        .file_stem()
        .map_or_else(|| "run".to_owned(), |s| s.to_string_lossy().into_owned());
    let run: String = format!("{stem}-{}", std::process::id())
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    // Agents in processes hold buildings of a paper network: a graph's
    // junctions and draws have no process of their own yet.
    let Some(network) = scenario.paper() else {
        return Err(AgentsError::Agent(
            "agents in processes run on a network in the paper's form (every node a building); on this graph network run DMPC's agents on threads (`agents.mode` \"threads\", the default)".to_owned(),
        )
        .into());
    };
    let files = agent_files(
        &dmpc,
        network,
        &run,
        &broker,
        timeout_s,
        credentials.as_ref(),
    );
    let exe = std::env::current_exe()
        .map_err(|e| AgentsError::Agent(format!("cannot find the dhn executable: {e}")))?;
    let dir = out_dir.join("agents");
    let master_login = credentials.as_ref().map(|c| c.master.clone());
    let remote = AgentProcesses::start(files, &dir, &broker, master_login.as_ref(), exe)?;
    eprintln!(
        "dhn: {} agents, one process per building, over {broker}{}; their logs are in {}",
        network.building_count(),
        if options.broker.is_some() {
            ""
        } else {
            " (embedded)"
        },
        remote.logs().display()
    );
    Ok(BuiltController::Dmpc(Box::new(
        dmpc.with_remote_agents(Box::new(remote)),
    )))
}

/// Every building's [`AgentFile`]: its own data and forecasts only.
fn agent_files(
    dmpc: &Dmpc,
    network: &models::Network,
    run: &str,
    broker: &super::BrokerAddress,
    timeout_s: f64,
    credentials: Option<&Credentials>,
) -> Vec<AgentFile> {
    network
        .buildings
        .iter()
        .enumerate()
        .map(|(i, b)| AgentFile {
            run: run.to_owned(),
            name: b.name.clone(),
            broker: broker.clone(),
            login: credentials.and_then(|c| c.agents.get(&b.name).cloned()),
            timeout_s,
            sample_time_s: dmpc.sample_time_s(),
            tuning: *dmpc.tuning(),
            ambient_k: dmpc.ambient_k().clone(),
            setpoint_k: dmpc.setpoint_k(i).clone(),
            data: dmpc.agent_data(i),
        })
        .collect()
}
