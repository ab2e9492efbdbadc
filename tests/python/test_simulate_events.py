"""`dhn simulate` against fmpy's `simulate_fmu` on the same input CSV,
through a small C FMU of this project (`cosim/tests/importer_support/
signals.c`, `signals.xml`): an input of every type fmpy can set (a
continuous Real, a discrete Real, an Integer, a Boolean), their echoes,
the integral of the continuous input, the step count and the last step
size, and an early end of the simulation like the Reference FMU Stair's.

fmpy 0.3 (`fmpy/simulation.py`), which the default `--input-interpolation
linear` follows: a continuous Real input is interpolated linearly between
rows and a repeated time is a step change (`Input.interpolate`); every
other input is held from its row; repeated times and changes of discrete
inputs are input events (`Input.findEvents`), each a communication point
of its own when the FMU has canHandleVariableCommunicationStepSize
(`simulateCS`); `fmi2Discard` with `fmi2Terminated` records the outputs
at `fmi2LastSuccessfulTime` and ends the run (`simulateCS`). fmpy reads the
CSV with `fmpy.util.read_csv` (every column as a float) and cannot set
String inputs (its `Input` has no String setter for FMI 2.0), so the
String input is not compared here.
"""

import csv
import pathlib
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

REPO = pathlib.Path(__file__).resolve().parents[2]
DHN = REPO / "target" / "release" / "dhn"
SUPPORT = REPO / "cosim" / "tests" / "importer_support"

# Off-grid changes (0.3, 1.7, 3.1), step changes at repeated times (1.0,
# 2.5) and a change of every discrete input between communication points.
INPUT_CSV = """\
time,u_c,u_d,k,b
0,1,0.5,0,0
0.3,2,0.5,1,0
1,2,1.5,1,1
1,-1,2.5,2,1
1.7,0.5,2.5,2,0
2.5,3,2.5,3,0
2.5,4,-1,3,1
3.1,0,-1,-2,1
5,1,0,0,0
"""


@pytest.fixture(scope="module")
def dhn() -> pathlib.Path:
    if not DHN.is_file():
        pytest.fail(f"{DHN} not found: run `cargo build --release`")
    return DHN


def build_fmu(directory: pathlib.Path, variable_step: bool) -> pathlib.Path:
    """The signals FMU, its library compiled with the system's `cc`."""
    build = directory / ("variable" if variable_step else "fixed")
    build.mkdir(parents=True, exist_ok=True)
    shutil.copy(SUPPORT / "fmi2_types.h", build)
    library = build / "signals.so"
    subprocess.run(
        ["cc", "-shared", "-fPIC", "-O1", "-std=c99", "-Wall", "-Werror", "-I", str(build),
         "-o", str(library), str(SUPPORT / "signals.c")],
        check=True,
    )
    xml = (SUPPORT / "signals.xml").read_text().replace("@VARIABLE_STEP@", str(variable_step).lower())
    fmu = build / "signals.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", xml)
        z.write(library, "binaries/linux64/signals.so")
    assert validate_fmu(str(fmu)) == []
    return fmu


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    directory = tmp_path_factory.mktemp("signals")
    return {v: build_fmu(directory, v) for v in (True, False)}


def run_dhn(dhn, fmu, out, stop, step, input_csv=None, extra=()):
    cmd = [str(dhn), "simulate", str(fmu), "--stop-time", repr(stop), "--step", repr(step), "--out", str(out)]
    if input_csv is not None:
        cmd += ["--input", str(input_csv)]
    proc = subprocess.run(cmd + list(extra), capture_output=True, text=True)
    assert proc.returncode == 0, f"dhn simulate failed:\n{proc.stdout}\n{proc.stderr}"
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    columns = {name: [row[i] for row in body] for i, name in enumerate(header)}
    return columns, proc


def assert_same(ours, result):
    """Every output fmpy records equals dhn's, bit for bit, at every row."""
    names = [n for n in result.dtype.names]
    assert set(names) <= set(ours), (names, list(ours))
    n = len(result)
    for name in names:
        column = ours[name]
        assert len(column) == n, f"{name}: {len(column)} rows, fmpy {n}"
        expected = result[name]
        if expected.dtype == np.bool_:
            got = np.array([v == "1" for v in column])
        elif np.issubdtype(expected.dtype, np.integer):
            got = np.array([int(v) for v in column])
        else:
            got = np.array([float(v) for v in column])
        np.testing.assert_array_equal(got, expected, err_msg=name)


@pytest.mark.parametrize("variable_step", [True, False], ids=["variable-step", "fixed-step"])
def test_the_default_reads_inputs_as_fmpy_does(dhn, fmus, tmp_path, variable_step):
    fmu = fmus[variable_step]
    input_csv = tmp_path / "input.csv"
    input_csv.write_text(INPUT_CSV)
    stop, step = 5.0, 1.0
    ours, _ = run_dhn(dhn, fmu, tmp_path / "out.csv", stop, step, input_csv)
    result = simulate_fmu(
        str(fmu),
        fmi_type="CoSimulation",
        start_time=0.0,
        stop_time=stop,
        output_interval=step,
        input=read_csv(str(input_csv)),
    )
    assert_same(ours, result)
    times = [float(t) for t in ours["time"]]
    if variable_step:
        # A communication point at every input event between the regular
        # ones: the repeated times 1 and 2.5 and the changes of discrete
        # inputs at 0.3, 1.7 and 3.1.
        assert times == [0, 0.3, 1, 1.7, 2, 2.5, 3, 3.1, 4, 5]
    else:
        assert times == [0, 1, 2, 3, 4, 5]
    # Not vacuous: the continuous input is interpolated (some y_c, the u_c
    # of the step before, is no row's value) and the steps show the events.
    row_values = {float(line.split(",")[1]) for line in INPUT_CSV.splitlines()[1:]}
    assert any(float(v) not in row_values for v in ours["y_c"]), ours["y_c"]
    assert int(ours["steps"][-1]) == len(times) - 1


def test_holding_every_row_differs_from_fmpy_where_it_should(dhn, fmus, tmp_path):
    """`--input-interpolation hold` takes each row from its time to the
    next, changes between communication points at the next one: fmpy on the
    CSV sampled so (each regular point's held row, written twice where it
    changes) gives the same outputs."""
    fmu = fmus[True]
    stop, step = 5.0, 1.0
    hold_csv = tmp_path / "hold.csv"
    # Hold mode refuses repeated times: the same signals without them.
    lines = INPUT_CSV.splitlines()
    held = [lines[0]] + [l for i, l in enumerate(lines[1:], 1)
                         if i == len(lines) - 1 or l.split(",")[0] != lines[i + 1].split(",")[0]]
    hold_csv.write_text("\n".join(held) + "\n")
    ours, _ = run_dhn(dhn, fmu, tmp_path / "hold-out.csv", stop, step, hold_csv,
                      ["--input-interpolation", "hold"])
    assert [float(t) for t in ours["time"]] == [0, 1, 2, 3, 4, 5], "no event points"

    table = read_csv(str(hold_csv))
    samples = []
    for k in range(int(stop / step) + 1):
        t = k * step
        row = table[np.searchsorted(table["time"], t, side="right") - 1]
        samples.append(row)
    # Each value held over [t_k, t_k+1): written at t_k and again just
    # before t_k+1 as a repeated time, fmpy's step change.
    rows = []
    for k, row in enumerate(samples):
        r = row.copy()
        r["time"] = k * step
        if k > 0:
            before = samples[k - 1].copy()
            before["time"] = k * step
            rows.append(before)
        rows.append(r)
    signals = np.array(rows, dtype=table.dtype)
    result = simulate_fmu(
        str(fmu), fmi_type="CoSimulation", start_time=0.0, stop_time=stop, output_interval=step,
        input=signals,
    )
    # fmpy puts communication points at the repeated times too, which are
    # the regular points here: the same rows.
    assert_same(ours, result)

    default, _ = run_dhn(dhn, fmu, tmp_path / "linear-out.csv", stop, step, hold_csv)
    assert default["x"] != ours["x"], "the two interpolations differ on this CSV"


@pytest.mark.parametrize("terminate_at", [3.0, 2.25], ids=["on-grid", "off-grid"])
def test_an_fmu_that_ends_the_simulation_early_ends_the_run_as_in_fmpy(dhn, fmus, tmp_path, terminate_at):
    """Discard + fmi2Terminated (the Reference FMU Stair's end): fmpy
    records the outputs at fmi2LastSuccessfulTime and stops normally; so
    does dhn simulate, with exit status 0."""
    fmu = fmus[True]
    stop, step = 5.0, 0.5
    ours, proc = run_dhn(dhn, fmu, tmp_path / "out.csv", stop, step, None,
                         ["--start", f"terminate_at={terminate_at!r}", "--start", "u_c=1"])
    result = simulate_fmu(
        str(fmu), fmi_type="CoSimulation", start_time=0.0, stop_time=stop, output_interval=step,
        start_values={"terminate_at": terminate_at, "u_c": 1.0},
    )
    assert_same(ours, result)
    assert float(ours["time"][-1]) == terminate_at
    assert float(ours["x"][-1]) == terminate_at, "x = ∫ 1 dt up to the end"
    assert f"the FMU ended the simulation at t = {terminate_at:g} s" in proc.stderr, proc.stderr
