"""`dhn simulate` against fmpy's `simulate_fmu`: the same FMU, input CSV
and step give the same outputs (the same binary runs in both, and dhn
reads the CSV as fmpy does, so equal to 1e-12 relative), for the plant FMU
and for an FMU this project did not build (a pythonfmu slave made here);
`--input-interpolation hold` on one row per segment gives the same as the
default on the segments written as step changes.

pythonfmu's FMU binary embeds Python but does not link libpython: it
expects the process that loads it to provide the interpreter's symbols
(fmpy's process is Python itself). For `dhn simulate`, a plain Rust
process, the test therefore
* preloads the interpreter's shared library (`LD_PRELOAD` of
  sysconfig's LIBDIR/INSTSONAME; `LD_LIBRARY_PATH` would not help, since
  the binary has no DT_NEEDED entry for libpython), which needs a Python
  built with `--enable-shared` (pyenv's here);
* sets `PYTHONHOME` to this interpreter's base prefix, so the embedded
  interpreter finds its standard library whatever the executable's path.
`PYTHONPATH` is not needed: pythonfmu copies itself and the slave's
script into the FMU's `resources/`, which its runtime puts on `sys.path`.
"""

import csv
import os
import pathlib
import subprocess
import sys
import sysconfig
import textwrap

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

from fmu_helpers import INPUTS

REPO = pathlib.Path(__file__).resolve().parents[2]
DHN = REPO / "target" / "release" / "dhn"
RTOL = 1e-12

H = 3600.0
#            T_amb    T_set    m_HP  A     B     C
PLANT_SEGMENTS = [
    (0 * H, (268.15, 348.15, 15.0, 3.0, 3.0, 3.0)),
    (3 * H, (270.15, 343.15, 12.0, 5.0, 2.0, 4.0)),
    (6 * H, (268.15, 352.15, 15.0, 8.1, 8.1, 8.1)),  # scarcity
    (9 * H, (265.15, 343.15, 0.0, 0.0, 0.0, 0.0)),  # zero flow
    (12 * H, (265.15, 343.15, 0.0, 2.0, 2.0, 2.0)),  # requests, no supply
    (14 * H, (271.15, 358.15, 20.0, 4.0, 4.0, 4.0)),  # set-points above the limits
    (17 * H, (273.15, 333.15, 10.0, 1.0, 0.0, 6.0)),
    (20.75 * H, (275.15, 338.15, 9.0, 3.0, 3.0, 3.0)),
]


@pytest.fixture(scope="module")
def dhn() -> pathlib.Path:
    if not DHN.is_file():
        pytest.fail(f"{DHN} not found: run `cargo build --release`")
    return DHN


def write_input_csv(path: pathlib.Path, names, segments) -> None:
    """One row per segment start: `dhn simulate --input-interpolation hold`
    holds each row's values until the next row's time."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *names])
        for t, values in segments:
            w.writerow([repr(float(t)), *(repr(float(v)) for v in values)])


def write_signals_csv(path: pathlib.Path, signals: np.ndarray) -> None:
    """A structured array as the CSV both dhn and fmpy (`read_csv`) read."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(signals.dtype.names)
        for row in signals:
            w.writerow([repr(float(v)) for v in row])


def run_dhn(dhn, fmu, out, stop, step, input_csv=None, starts=(), env=None, extra=()):
    cmd = [str(dhn), "simulate", str(fmu), "--stop-time", str(stop), "--step", str(step), "--out", str(out)]
    if input_csv is not None:
        cmd += ["--input", str(input_csv)]
    cmd += list(extra)
    for name, value in starts:
        cmd += ["--start", f"{name}={value}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, f"dhn simulate failed:\n{proc.stdout}\n{proc.stderr}"
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) for v in row] for row in rows[1:]]


def run_both(dhn, fmu, tmp_path, names, segments, stop, step, starts=(), env=None):
    """The segments written as step changes (each change twice at its
    time) into one CSV, run by `dhn simulate` and by fmpy; and the hold
    mode of dhn on one row per segment, which must give the same (to
    rounding)."""
    signals_csv = tmp_path / "signals.csv"
    write_signals_csv(signals_csv, piecewise_constant_named(names, segments, stop))
    header, rows = run_dhn(dhn, fmu, tmp_path / "out.csv", stop, step, signals_csv, starts, env=env)
    result = simulate_fmu(
        str(fmu),
        fmi_type="CoSimulation",
        start_time=0.0,
        stop_time=stop,
        step_size=step,
        output_interval=step,
        input=read_csv(str(signals_csv)),
        start_values=dict(starts),
    )
    held_csv = tmp_path / "held.csv"
    write_input_csv(held_csv, names, segments)
    held = run_dhn(dhn, fmu, tmp_path / "held-out.csv", stop, step, held_csv, starts, env=env,
                   extra=("--input-interpolation", "hold"))
    # Equal to rounding: linear interpolation between two equal values,
    # w0·v + (1 − w0)·v, may differ from v in its last bit, which a heat
    # flow (a difference of large terms) amplifies to about 1e-11.
    assert held[0] == header
    np.testing.assert_allclose(np.array(held[1]), np.array(rows), rtol=1e-9, atol=0,
                               err_msg="hold on one row per segment = the default on step changes")
    return header, rows, result


def assert_same(header, rows, result, stop, step):
    """Every output column of `dhn simulate` equals fmpy's at every time."""
    assert header[0] == "time"
    fmpy_names = [n for n in result.dtype.names if n != "time"]
    assert header[1:] == fmpy_names, "the same output variables, in the same order"
    ours = np.array(rows)
    n = round(stop / step) + 1
    assert ours.shape == (n, len(header))
    assert len(result) == n
    np.testing.assert_array_equal(ours[:, 0], np.arange(n) * step)
    np.testing.assert_array_equal(result["time"], ours[:, 0])
    for k, name in enumerate(header[1:], start=1):
        np.testing.assert_allclose(ours[:, k], result[name].astype(float), rtol=RTOL, atol=0, err_msg=name)


# --- the plant FMU ------------------------------------------------------


@pytest.mark.parametrize("starts", [(), (("HP.mode", 2),)], ids=["setpoint", "reactive"])
def test_plant_matches_fmpy(dhn, fmu_path, tmp_path, starts):
    stop, step = 86400.0, 900.0
    header, rows, result = run_both(dhn, fmu_path, tmp_path, INPUTS, PLANT_SEGMENTS, stop, step, starts)
    assert_same(header, rows, result, stop, step)
    # The comparison is not vacuous: the inputs move the plant.
    tb = np.array(rows)[:, header.index("A.T_b")]
    assert tb.max() - tb.min() > 0.1


# --- an FMU this project did not build ----------------------------------

LAG_PY = textwrap.dedent(
    '''
    """A first-order lag y' = (u - y) / tau, explicit Euler in each step,
    with a step counter."""
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


    class Lag(Fmi2Slave):
        author = "dhn tests"
        description = "first-order lag"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.tau = 2.0
            self.u = 0.0
            self.y = 0.0
            self.count = 0
            self.register_variable(Real("tau", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
            self.register_variable(Real("u", causality=Fmi2Causality.input))
            self.register_variable(Real("y", causality=Fmi2Causality.output))
            self.register_variable(Integer("count", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

        def do_step(self, current_time, step_size):
            self.y += step_size * (self.u - self.y) / self.tau
            self.count += 1
            return True
    '''
)

LAG_SEGMENTS = [(0.0, (1.0,)), (1.5, (-2.0,)), (3.0, (0.5,)), (7.5, (0.0,)), (8.0, (3.0,))]


def piecewise_constant_named(names, segments, stop_time):
    """fmu_helpers.piecewise_constant for any input names: each change is
    written twice at its time, which fmpy treats as an input event (held
    constant in between)."""
    dtype = [("time", np.float64)] + [(n, np.float64) for n in names]
    rows = []
    for k, (t, values) in enumerate(segments):
        if k > 0:
            rows.append((t,) + tuple(segments[k - 1][1]))
        rows.append((t,) + tuple(values))
    rows.append((stop_time,) + tuple(segments[-1][1]))
    return np.array(rows, dtype=dtype)


def embedded_python_env():
    """The environment a non-Python process needs to load a pythonfmu FMU
    (see the module docstring)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        pytest.fail(
            f"{sys.executable} is not built with --enable-shared: a pythonfmu FMU can only run in a "
            "process that provides libpython"
        )
    libpython = pathlib.Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    assert libpython.is_file(), libpython
    env = dict(os.environ)
    env["LD_PRELOAD"] = ":".join(p for p in (str(libpython), env.get("LD_PRELOAD")) if p)
    env["PYTHONHOME"] = sys.base_prefix
    return env


@pytest.fixture(scope="module")
def lag_fmu(tmp_path_factory) -> pathlib.Path:
    build = tmp_path_factory.mktemp("pythonfmu")
    script = build / "lag.py"
    script.write_text(LAG_PY)
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(build)],
        check=True,
        capture_output=True,
    )
    fmu = build / "Lag.fmu"
    assert fmu.is_file()
    return fmu


@pytest.mark.parametrize("tau", [None, 0.75], ids=["default-tau", "start-tau"])
def test_pythonfmu_slave_matches_fmpy(dhn, lag_fmu, tmp_path, tau):
    stop, step = 10.0, 0.25
    starts = () if tau is None else (("tau", tau),)
    header, rows, result = run_both(
        dhn, lag_fmu, tmp_path, ["u"], LAG_SEGMENTS, stop, step, starts, env=embedded_python_env()
    )
    assert header == ["time", "y", "count"]
    assert_same(header, rows, result, stop, step)
    ours = np.array(rows)
    np.testing.assert_array_equal(ours[:, 2], np.arange(len(ours)), "one count per step")
    # An independent check of the first step: y(h) = h·u/tau with y(0) = 0.
    assert ours[1, 1] == step * 1.0 / (tau or 2.0)


def test_pythonfmu_slave_without_libpython_is_a_clear_error(dhn, lag_fmu, tmp_path):
    """Without the preload the loader's message names the missing symbol."""
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD",)}
    proc = subprocess.run(
        [str(dhn), "simulate", str(lag_fmu), "--stop-time", "1", "--step", "0.5", "--out", str(tmp_path / "o.csv")],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode != 0
    assert "cannot load the FMU's library" in proc.stderr and "undefined symbol: _Py" in proc.stderr, proc.stderr
