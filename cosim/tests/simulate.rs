//! `cosim::simulate`: the generic fixed-step run of an FMU (`dhn
//! simulate`), on the toy C FMU (exact expected values) and on the plant.

mod importer_support;

use std::fs;
use std::path::Path;

use cosim::fmi::Fmu;
use cosim::simulate::{simulate, Interpolation, Settings, SimulateError, StartValue};
use importer_support::{plant_fmu, signals_fmu, toy_fmu};

fn settings(dir: &Path, stop: f64, step: f64, input: Option<&str>, starts: &[&str]) -> Settings {
    let input = input.map(|text| {
        let path = dir.join("input.csv");
        fs::write(&path, text).expect("write the input CSV");
        path
    });
    Settings {
        stop_time_s: stop,
        step_s: step,
        input,
        start_values: starts
            .iter()
            .map(|s| s.parse::<StartValue>().expect("NAME=VALUE"))
            .collect(),
        out: dir.join("out/result.csv"),
        ..Settings::default()
    }
}

fn run(
    fmu: &Path,
    settings: &Settings,
) -> (
    Result<cosim::simulate::Summary, SimulateError>,
    Vec<(f64, String)>,
) {
    let mut warnings = Vec::new();
    let result = simulate(fmu, settings, &mut |t, line| {
        warnings.push((t, line.to_owned()))
    });
    (result, warnings)
}

fn read(path: &Path) -> String {
    fs::read_to_string(path).expect("the output CSV")
}

#[test]
fn toy_outputs_follow_the_zero_order_hold_inputs_exactly() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = toy_fmu(dir.path(), "");
    let s = Settings {
        input_interpolation: Interpolation::Hold,
        ..settings(
            dir.path(),
            3.0,
            0.5,
            Some("time,u\n0,1\n1.5,-2\n2.25,4\n"),
            &[],
        )
    };
    let (summary, warnings) = run(&fmu, &s);
    let summary = summary.expect("runs");
    assert_eq!((summary.steps, summary.rows), (6, 7));
    assert_eq!(summary.outputs, ["x", "steps", "positive"]);
    // x += u·h with u = 1 on [0, 1.5), −2 from the step at 1.5 (2.25 falls
    // inside [2, 2.5), so u = −2 holds until the step at 2.5 picks up 4).
    assert_eq!(
        read(&s.out),
        "time,x,steps,positive\n0,0,0,0\n0.5,0.5,1,1\n1,1,2,1\n1.5,1.5,3,1\n2,0.5,4,1\n2.5,-0.5,5,0\n3,1.5,6,1\n"
    );
    assert_eq!(
        warnings,
        [
            (
                1.5,
                "[Warning] logStatusWarning: u = -2 is negative; the integral decreases".to_owned()
            ),
            (
                2.0,
                "[Warning] logStatusWarning: u = -2 is negative; the integral decreases".to_owned()
            ),
            (3.0, "[OK] logEvents: terminated after 6 steps".to_owned()),
        ],
        "warnings with the communication point they were logged at"
    );
}

#[test]
fn communication_points_come_from_an_integer_counter_and_the_default_start_time() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = toy_fmu(dir.path(), "<DefaultExperiment startTime=\"10\"/>");
    let s = settings(dir.path(), 11.0, 0.1, None, &["steps=0"]);
    let e = run(&fmu, &s)
        .0
        .expect_err("steps is an output without start");
    assert!(matches!(e, SimulateError::Fmi(_)), "{e}");

    let s = settings(dir.path(), 11.0, 0.1, None, &[]);
    let summary = run(&fmu, &s).0.expect("runs");
    assert_eq!(summary.start_time_s, 10.0);
    let csv = read(&s.out);
    let times: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap_or_default())
        .collect();
    let expected: Vec<String> = (0..=10)
        .map(|k| format!("{}", 10.0 + f64::from(k) * 0.1))
        .collect();
    assert_eq!(times, expected);
    assert_eq!(
        times.last().copied(),
        Some("11"),
        "10 + 10·0.1, not ten additions of 0.1"
    );

    let s = settings(dir.path(), 1.0, 0.1, None, &[]);
    let e = run(&fmu, &s)
        .0
        .expect_err("the stop time is before t_0 = 10");
    assert!(
        e.to_string().contains("at or after the start time 10 s"),
        "{e}"
    );
}

#[test]
fn a_failing_step_keeps_the_rows_before_it() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = toy_fmu(dir.path(), "");
    let s = settings(dir.path(), 3.0, 0.5, None, &["fail_at=4"]);
    let e = run(&fmu, &s).0.expect_err("step 4 fails");
    let SimulateError::Run { time_s, rows, .. } = &e else {
        panic!("a Run error, got {e}");
    };
    assert_eq!((*time_s, *rows), (1.5, 4));
    // As `dhn` prints it: the error and its sources, each said once.
    let mut shown = e.to_string();
    let mut source = std::error::Error::source(&e);
    while let Some(s) = source {
        shown.push_str(&format!(": {s}"));
        source = s.source();
    }
    assert!(
        shown.starts_with("the run failed at t = 1.5 s after 4 output rows"),
        "{shown}"
    );
    for once in [
        "fmi2DoStep returned Error",
        "step 4 from t = 1.5 s (h = 0.5 s) fails on purpose",
    ] {
        assert_eq!(shown.matches(once).count(), 1, "{once:?} once in {shown}");
    }
    assert_eq!(
        read(&s.out).lines().count(),
        5,
        "header and the rows up to t = 1.5 s"
    );
}

#[test]
fn bad_settings_inputs_and_start_values_are_errors_naming_them() {
    /// Stop time, step, input CSV, start values, expected message.
    type Case<'a> = (f64, f64, Option<&'a str>, &'a [&'a str], &'a str);
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = toy_fmu(dir.path(), "");
    let cases: [Case; 10] = [
        (3.0, 0.0, None, &[], "--step 0: expected a positive"),
        (
            3.2,
            0.5,
            None,
            &[],
            "--stop-time 3.2: not a whole number of --step 0.5 s",
        ),
        (
            3.0,
            0.5,
            None,
            &["nope=1"],
            "--start nope=1: the FMU has no variable",
        ),
        (
            3.0,
            0.5,
            None,
            &["fail_at=two"],
            "--start fail_at=two: expected an integer",
        ),
        (
            3.0,
            0.5,
            Some("t,u\n0,1\n"),
            &[],
            "line 1: the first column is \"t\"",
        ),
        (
            3.0,
            0.5,
            Some("time,v\n0,1\n"),
            &[],
            "column \"v\": the FMU has no variable",
        ),
        (
            3.0,
            0.5,
            Some("time,x\n0,1\n"),
            &[],
            "column \"x\": the variable is not an input",
        ),
        (
            3.0,
            0.5,
            Some("time,u\n0,1\n1,2\n0.5,3\n"),
            &[],
            "line 4: time 0.5 s is before the previous row's 1 s: times must not decrease",
        ),
        (
            3.0,
            0.5,
            Some("time,u\n0,warm\n"),
            &[],
            "line 2: column u: \"warm\": expected a real",
        ),
        (
            3.0,
            0.5,
            Some(""),
            &[],
            "the file is empty: expected a header line `time,<input name>,…`",
        ),
    ];
    for (stop, step, input, starts, needle) in cases {
        let s = settings(dir.path(), stop, step, input, starts);
        let e = run(&fmu, &s).0.expect_err(needle);
        assert!(e.to_string().contains(needle), "{needle:?} not in {e}");
    }
    // Holding every row, times must increase and start at t_0.
    for (input, needle) in [
        (
            "time,u\n0,1\n1,2\n1,3\n",
            "line 4: time 1 s repeats the previous row's: with --input-interpolation hold times must increase",
        ),
        (
            "time,u\n1,1\n",
            "the first row is at 1 s, after the start time 0 s",
        ),
    ] {
        let s = Settings {
            input_interpolation: Interpolation::Hold,
            ..settings(dir.path(), 3.0, 0.5, Some(input), &[])
        };
        let e = run(&fmu, &s).0.expect_err(needle);
        assert!(e.to_string().contains(needle), "{needle:?} not in {e}");
    }
}

/// Piecewise-constant plant inputs over a day, changing at multiples of
/// 900 s, with scarcity and zero flow.
const PLANT_INPUT: &str = "\
time,T_amb,HP.T_supply_set,HP.m_flow_set,A.m_flow_set,B.m_flow_set,C.m_flow_set
0,268.15,348.15,15,3,3,3
21600,268.15,352.15,15,8.1,8.1,8.1
32400,265.15,343.15,0,0,0,0
50400,271.15,358.15,20,4,4,4
";

fn plant_run(dir: &Path, fmu: &Path, name: &str) -> (Settings, String) {
    let mut s = Settings {
        input_interpolation: Interpolation::Hold,
        ..settings(
            dir,
            86400.0,
            900.0,
            Some(PLANT_INPUT),
            &["HP.mode=reactive"],
        )
    };
    s.out = dir.join(name);
    let (summary, warnings) = run(fmu, &s);
    let summary = summary.expect("the plant runs a day");
    assert_eq!((summary.steps, summary.rows), (96, 97));
    // The set-point above the supply range from 14 h on is clamped, with a
    // warning at every step that sets it.
    assert_eq!(warnings.len(), 40, "{warnings:?}");
    assert_eq!(warnings[0].0, 50400.0);
    assert!(
        warnings
            .iter()
            .all(|(_, w)| w.starts_with("[Warning]") && w.contains("HP.T_supply_set = 358.15 K")),
        "{warnings:?}"
    );
    let csv = read(&s.out);
    (s, csv)
}

#[test]
fn the_plant_runs_a_day_deterministically_with_every_output() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = plant_fmu(dir.path());
    let (_, first) = plant_run(dir.path(), &fmu, "a.csv");
    let (_, second) = plant_run(dir.path(), &fmu, "b.csv");
    assert_eq!(first, second, "byte-identical outputs");

    let md = Fmu::open(&fmu).expect("opens").model_description().clone();
    let header: Vec<&str> = first.lines().next().expect("a header").split(',').collect();
    let mut expected = vec!["time".to_owned()];
    expected.extend(md.outputs().iter().map(|v| v.name.clone()));
    assert_eq!(header, expected);
    let last: Vec<f64> = first
        .lines()
        .last()
        .expect("rows")
        .split(',')
        .map(|v| v.parse().expect("numbers"))
        .collect();
    assert_eq!(last[0], 86400.0);
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    assert!(
        (280.0..360.0).contains(&last[col("A.T_b")]),
        "A.T_b = {}",
        last[col("A.T_b")]
    );
}

#[test]
fn start_values_by_name_parse_by_type_including_enumeration_items() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = plant_fmu(dir.path());
    let mut s = settings(
        dir.path(),
        900.0,
        900.0,
        None,
        &["HP.mode=2", "A.T_b_start=290.5"],
    );
    s.out = dir.path().join("numeric.csv");
    let by_number = run(&fmu, &s).0.map(|_| read(&s.out)).expect("runs");
    s.start_values = ["HP.mode=reactive", "A.T_b_start=290.5"]
        .iter()
        .map(|v| v.parse().expect("NAME=VALUE"))
        .collect();
    s.out = dir.path().join("named.csv");
    let by_name = run(&fmu, &s).0.map(|_| read(&s.out)).expect("runs");
    assert_eq!(by_number, by_name);
    let header: Vec<&str> = by_name.lines().next().expect("header").split(',').collect();
    let row0: Vec<&str> = by_name.lines().nth(1).expect("t0").split(',').collect();
    let tb = header.iter().position(|h| *h == "A.T_b").expect("A.T_b");
    assert_eq!(row0[tb], "290.5");

    s.start_values = vec!["HP.mode=sideways".parse().expect("NAME=VALUE")];
    let e = run(&fmu, &s).0.expect_err("no such item");
    assert!(e.to_string().contains("setpoint (1), reactive (2)"), "{e}");
}

#[test]
fn string_inputs_are_held_from_their_row_and_step_changes_get_their_own_point() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = signals_fmu(dir.path(), true);
    // fmpy cannot set a String input; dhn takes it as a discrete input:
    // held from its row, a change an event.
    let s = settings(
        dir.path(),
        2.0,
        1.0,
        Some("time,s,u_c\n0,warm,0\n0.5,warm,1\n0.5,hot,3\n2,cold,3\n"),
        &[],
    );
    let summary = run(&fmu, &s).0.expect("runs");
    assert_eq!(summary.terminated_at_s, None);
    let csv = read(&s.out);
    let column = |name: &str| -> Vec<String> {
        let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
        let i = header.iter().position(|h| *h == name).expect(name);
        csv.lines()
            .skip(1)
            .map(|l| l.split(',').nth(i).unwrap_or_default().to_owned())
            .collect()
    };
    assert_eq!(
        column("time"),
        ["0", "0.5", "1", "2"],
        "a point at the step change"
    );
    assert_eq!(column("y_s"), ["warm", "warm", "hot", "hot"]);
    // u_c: 0 → 1 linearly up to 0.5, then 3 (the last row of t = 0.5).
    assert_eq!(column("y_c"), ["0", "0", "3", "3"]);
    assert_eq!(column("x"), ["0", "0", "1.5", "4.5"]);
}

#[test]
fn an_fmu_that_ends_the_simulation_ends_the_run_with_its_last_row() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let fmu = signals_fmu(dir.path(), false);
    let s = settings(dir.path(), 3.0, 1.0, None, &["terminate_at=1.5", "u_c=2"]);
    let (summary, warnings) = run(&fmu, &s);
    let summary = summary.expect("an early end is not an error");
    assert_eq!(summary.terminated_at_s, Some(1.5));
    assert_eq!((summary.steps, summary.rows), (2, 3));
    assert_eq!(
        read(&s.out).lines().last(),
        Some("1.5,2,0,0,0,,3,2,0.5"),
        "the outputs at fmi2LastSuccessfulTime"
    );
    assert!(
        warnings.contains(&(
            1.0,
            "[OK] logEvents: the simulation ends at t = 1.5 s".to_owned()
        )),
        "{warnings:?}"
    );
    assert!(
        warnings.contains(&(
            1.5,
            "[OK] logEvents: terminated at t = 1.5 s after 2 steps".to_owned()
        )),
        "fmi2Terminate is called: {warnings:?}"
    );
}
