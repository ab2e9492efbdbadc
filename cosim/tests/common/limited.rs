//! Child processes under resource limits: a test of bad input runs the
//! real `dhn` binary with bounded memory, file size, CPU and wall-clock
//! time, so that a regression (a run that never ends, an allocation of
//! gigabytes, a file that grows until the disk is full) fails the test
//! instead of taking the machine down.
//!
//! ```ignore
//! let out = run_limited(&["run", scenario, "--quiet"], &Limits::default());
//! assert!(!out.status.success());
//! ```
//!
//! Memory is the address space (`RLIMIT_AS`), file size `RLIMIT_FSIZE`
//! (beyond it a write fails and the process gets SIGXFSZ), CPU
//! `RLIMIT_CPU` (SIGXCPU, then SIGKILL); all set in the child between
//! fork and exec. The wall-clock limit is the parent's: past it the child
//! is killed and the test panics.

use std::io::Read;
use std::os::unix::process::CommandExt as _;
use std::process::{Child, Command, Output, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Resource limits of a child process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Address space [bytes].
    pub memory_bytes: u64,
    /// Largest file the child may write [bytes].
    pub file_bytes: u64,
    /// CPU time [s].
    pub cpu_s: u64,
    /// Wall-clock time, after which the child is killed.
    pub wall: Duration,
}

impl Default for Limits {
    /// 4 GiB of address space, 256 MiB per file, 10 min of CPU and
    /// 10 min of wall-clock time: far beyond what a refused input needs,
    /// far below what takes a machine down.
    fn default() -> Self {
        Limits {
            memory_bytes: 4 << 30,
            file_bytes: 256 << 20,
            cpu_s: 600,
            wall: Duration::from_secs(600),
        }
    }
}

/// The `dhn` binary with `args` and the plant library next to the tests.
pub fn dhn_command(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_dhn"));
    command
        .args(args)
        .env(fmu_pack::PLANT_LIBRARY_ENV, super::plant_library());
    command
}

/// `dhn` with `args` under `limits`: its status and output.
pub fn run_limited(args: &[&str], limits: &Limits) -> Output {
    output_limited(dhn_command(args), limits)
}

/// Spawns `command` under `limits`, stdin closed, stdout and stderr piped.
pub fn spawn_limited(mut command: Command, limits: &Limits) -> Child {
    let Limits {
        memory_bytes,
        file_bytes,
        cpu_s,
        ..
    } = *limits;
    command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: the closure runs in the forked child before exec and calls
    // only setrlimit, which is async-signal-safe; it allocates nothing.
    unsafe {
        command.pre_exec(move || {
            for (resource, value) in [
                (libc::RLIMIT_AS, memory_bytes),
                (libc::RLIMIT_FSIZE, file_bytes),
                (libc::RLIMIT_CPU, cpu_s),
            ] {
                let limit = libc::rlimit {
                    rlim_cur: value,
                    rlim_max: value,
                };
                if libc::setrlimit(resource, &limit) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
            }
            Ok(())
        });
    }
    command.spawn().expect("the child process starts")
}

/// Runs `command` under `limits` to its end and returns its output; kills
/// it and panics past the wall-clock limit.
pub fn output_limited(command: Command, limits: &Limits) -> Output {
    let shown = format!("{command:?}");
    let mut child = spawn_limited(command, limits);
    let stdout = drain(child.stdout.take());
    let stderr = drain(child.stderr.take());
    let status = wait_until(&mut child, limits.wall).unwrap_or_else(|| {
        child.kill().ok();
        child.wait().ok();
        panic!("{shown} ran past its wall-clock limit of {:?}", limits.wall)
    });
    Output {
        status,
        stdout: stdout.join().expect("stdout reader"),
        stderr: stderr.join().expect("stderr reader"),
    }
}

/// Waits for `child` to end, at most `wall`.
pub fn wait_until(child: &mut Child, wall: Duration) -> Option<std::process::ExitStatus> {
    let deadline = Instant::now() + wall;
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait().expect("the child can be waited for") {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// Reads a pipe to its end on a thread (so that a full pipe never blocks
/// the child).
pub fn drain(pipe: Option<impl Read + Send + 'static>) -> JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(mut pipe) = pipe {
            pipe.read_to_end(&mut bytes).ok();
        }
        bytes
    })
}

/// A child killed when dropped, so that a failing test leaves no process
/// behind.
#[derive(Debug)]
pub struct KillOnDrop(pub Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            self.0.kill().ok();
            self.0.wait().ok();
        }
    }
}

/// Waits until `ready()` holds, at most `wall`; panics naming `what`
/// otherwise.
pub fn wait_for(what: &str, wall: Duration, mut ready: impl FnMut() -> bool) {
    let deadline = Instant::now() + wall;
    while !ready() {
        assert!(Instant::now() < deadline, "{what}: not within {wall:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}
