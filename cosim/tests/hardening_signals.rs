//! Issue 31, item 10 (and a run whose `--out` was deleted under it): every
//! hard end writes the summary, or says why it could not, and leaves
//! nothing of the run in the temporary folder.
//!
//! * SIGHUP (a closed terminal) stops a run as SIGINT and SIGTERM do: exit
//!   129, `"status": "interrupted"`;
//! * two SIGINTs 50 ms apart: exit 130, not killed, the summary written;
//! * a file-size limit (SIGXFSZ) is a failed write, while writing the
//!   results and while packing the FMU: exit 1, `"status": "failed"` with
//!   the file named.
//!
//! Each run has a `TMPDIR` of its own, checked empty at the end, and runs
//! the real `dhn` under the limits of [`common::limited`].

mod common;
mod importer_support;

use std::fs;
use std::os::unix::process::ExitStatusExt as _;
use std::path::Path;
use std::process::{ExitStatus, Output};
use std::time::Duration;

use common::limited::{drain, output_limited, wait_until, KillOnDrop, Limits};
use common::{names_in, run_in, scenario_copy, send, start_long_run, summary, text, PATIENCE};

/// Waits for the child; its exit status and stderr.
fn finish(mut child: KillOnDrop) -> (ExitStatus, String) {
    let stderr = drain(child.0.stderr.take());
    let status = wait_until(&mut child.0, PATIENCE).expect("the run stops");
    (status, text(&stderr.join().expect("stderr")))
}

fn no_temporary_folders(tmpdir: &Path) {
    assert_eq!(
        names_in(tmpdir),
        Vec::<String>::new(),
        "temporary folders left"
    );
}

#[test]
fn sighup_stops_a_run_like_sigterm_with_its_summary_and_no_temporary_folders() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (child, out, tmpdir) = start_long_run(tmp.path());
    assert!(
        !names_in(&tmpdir).is_empty(),
        "the run unpacks into its TMPDIR"
    );
    send(&child, libc::SIGHUP);
    let (status, stderr) = finish(child);
    assert_eq!(status.code(), Some(129), "{status:?}: {stderr}");
    assert!(stderr.contains("interrupted by SIGHUP after"), "{stderr}");
    let s = summary(&out);
    assert_eq!(s["status"], "interrupted", "{s}");
    assert!(s["error"]
        .as_str()
        .expect("why")
        .contains("interrupted by SIGHUP at t = "));
    no_temporary_folders(&tmpdir);
}

#[test]
fn two_sigints_50_ms_apart_still_write_the_summary_and_clean_up() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (child, out, tmpdir) = start_long_run(tmp.path());
    send(&child, libc::SIGINT);
    std::thread::sleep(Duration::from_millis(50));
    send(&child, libc::SIGINT);
    let (status, stderr) = finish(child);
    assert_eq!(status.code(), Some(130), "{status:?}: {stderr}");
    assert_eq!(status.signal(), None, "not killed: {stderr}");
    // The summary, or why there is none.
    match fs::read_to_string(out.join("summary.json")) {
        Ok(_) => assert_eq!(summary(&out)["status"], "interrupted"),
        Err(_) => assert!(
            stderr.contains("its summary could not be written"),
            "{stderr}"
        ),
    }
    no_temporary_folders(&tmpdir);
}

/// A run a file-size limit stopped: exit 1 (not killed), a failed summary
/// whose error says the file was too large, an empty TMPDIR; the error.
fn failed_on_file_size(output: &Output, out: &Path, tmpdir: &Path) -> String {
    let stderr = text(&output.stderr);
    assert_eq!(output.status.signal(), None, "killed by a signal: {stderr}");
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    let s = summary(out);
    assert_eq!(s["status"], "failed", "{s}");
    let error = s["error"].as_str().expect("why").to_owned();
    assert!(error.contains("File too large"), "{error}");
    no_temporary_folders(tmpdir);
    error
}

#[test]
fn a_file_size_limit_while_writing_results_is_a_failed_run_with_its_summary() {
    let tmp = tempfile::tempdir().expect("temp dir");
    // A small FMU (its files stay below the limit), 2000 rows of results
    // (some 600 kB: above it).
    let fmu = importer_support::bad_plant_fmu(tmp.path(), importer_support::Fault::None);
    let network = importer_support::line_1_network(tmp.path());
    let utf8 = |p: &Path| p.to_str().expect("UTF-8").to_owned();
    let scenario = scenario_copy(tmp.path(), "scenarios/open-loop/24h.json", |v| {
        v["network"] = utf8(&network).into();
        v["fmu"] = utf8(&fmu).into();
        v["duration_s"] = (2000 * 900).into();
        v["producer"]["initial_flow_kg_s"] = 5.into();
        v["controller"]["producer_flow_kg_s"]["value"] = 5.into();
        v["output"]["plots"] = false.into();
    });
    let (command, out, tmpdir) = run_in(tmp.path(), &scenario);
    let limits = Limits {
        file_bytes: 128 << 10,
        ..Limits::default()
    };
    let error = failed_on_file_size(&output_limited(command, &limits), &out, &tmpdir);
    assert!(error.contains("results.csv"), "{error}");
}

#[test]
fn a_file_size_limit_while_packing_the_fmu_is_a_failed_run_with_its_summary() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let scenario = scenario_copy(tmp.path(), "scenarios/open-loop/24h.json", |_| {});
    let (command, out, tmpdir) = run_in(tmp.path(), &scenario);
    let limits = Limits {
        file_bytes: 1 << 20,
        ..Limits::default()
    };
    let error = failed_on_file_size(&output_limited(command, &limits), &out, &tmpdir);
    assert!(error.starts_with("cannot pack the plant FMU"), "{error}");
}

#[test]
fn a_run_whose_out_was_deleted_under_it_says_so_at_the_end() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (child, out, tmpdir) = start_long_run(tmp.path());
    fs::remove_dir_all(&out).expect("deleted under the run");
    send(&child, libc::SIGINT);
    let (status, stderr) = finish(child);
    assert_eq!(status.code(), Some(1), "{status:?}: {stderr}");
    assert!(
        stderr.contains(&format!(
            "the output directory {} was removed or replaced during the run",
            out.display()
        )),
        "{stderr}"
    );
    assert!(
        stderr.contains("its results and summary are lost"),
        "{stderr}"
    );
    assert!(!out.exists(), "no folder made anew");
    no_temporary_folders(&tmpdir);
}

/// Item 11: an interrupt takes effect inside a controller's step. A star
/// of 100 leaves under DMPC takes 9–12 s for its first decision; a SIGTERM
/// sent a second into it stops the solves there:
/// the run ends interrupted with no step taken (before, the step ran to
/// its end first).
#[test]
fn a_signal_inside_a_long_controller_step_stops_it_there() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let star = tmp.path().join("star-100.json");
    let template = common::repo().join("scenarios/networks/paper-3.json");
    let utf8 = |p: &Path| p.to_str().expect("UTF-8").to_owned();
    let written = common::limited::run_limited(
        &[
            "network",
            "tree",
            "--depth",
            "2",
            "--branching",
            "100",
            "--template",
            &utf8(&template),
            "--out",
            &utf8(&star),
        ],
        &Limits::default(),
    );
    assert!(written.status.success(), "{}", text(&written.stderr));
    let scenario = scenario_copy(tmp.path(), "scenarios/tree/dmpc-40-10h.json", |v| {
        v["network"] = utf8(&star).into();
        v["initial"]["buildings_c"] = 16.into();
        v["producer"]["initial_flow_kg_s"] = 505.into();
        v["controller"]["tuning"]["rate_limits"]["flow_kg_s"] = 67.into();
        v["duration_s"] = 3600.into();
        v["output"]["plots"] = false.into();
    });
    let (command, out, tmpdir) = run_in(tmp.path(), &scenario);
    let child = KillOnDrop(common::limited::spawn_limited(command, &Limits::default()));
    common::limited::wait_for("the header of results.csv", PATIENCE, || {
        out.join("results.csv").exists()
    });
    // Into the first decision, which takes several seconds (the header is
    // written just before it starts).
    std::thread::sleep(Duration::from_secs(1));
    send(&child, libc::SIGTERM);
    let (status, stderr) = finish(child);
    assert_eq!(status.code(), Some(143), "{status:?}: {stderr}");
    let s = summary(&out);
    assert_eq!(s["status"], "interrupted", "{s}");
    assert_eq!(s["steps_done"], 0, "the first decision was cut short: {s}");
    no_temporary_folders(&tmpdir);
}
