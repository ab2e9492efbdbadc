"""The plant FMU of a tree network (SPEC §6.4), `tree-7`: A feeds two
branches B -> C -> D and E -> F -> G. fmpy validates it, its interface has
a bypass per leaf (`D.bypass.*`, `G.bypass.*`), and Co-Simulation agrees
with Model Exchange (CVode) as the line's does, with the users served in
pre-order and a bypass set-point in use.
"""

import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import REPO
from fmu_helpers import piecewise_constant

STOP = 12 * 3600.0
STEP = 900.0
TOL_K = 1e-4
H = 3600.0
BUILDINGS = "ABCDEFG"
INPUTS = ["T_amb", "HP.T_supply_set", "HP.m_flow_set"] + [f"{b}.m_flow_set" for b in BUILDINGS] + [
    "D.bypass.m_flow_set",
    "G.bypass.m_flow_set",
]
#            T_amb   T_set   m_HP  A .. G                       D.bypass G.bypass
SEGMENTS = [
    (0 * H, (268.15, 348.15, 35.0, 3, 3, 3, 3, 3, 3, 3, 0.0, 0.0)),
    (3 * H, (270.15, 343.15, 20.0, 4, 4, 4, 4, 4, 4, 4, 1.0, 0.0)),  # scarcity: F and G starve
    (6 * H, (265.15, 343.15, 0.0, 2, 2, 2, 2, 2, 2, 2, 0.0, 0.0)),  # no supply
    (8 * H, (271.15, 338.15, 30.0, 1, 0, 6, 2, 5, 3, 0, 2.0, 0.5)),
]
MODES = {"setpoint": {}, "reactive": {"HP.mode": 2}}


@pytest.fixture(scope="module")
def tree_fmu(tmp_path_factory):
    dhn = REPO / "target" / "release" / "dhn"
    out = tmp_path_factory.mktemp("tree") / "tree7.fmu"
    network = REPO / "scenarios" / "networks" / "tree-7.json"
    subprocess.run([str(dhn), "fmu", "--network", str(network), "--out", str(out)], cwd=REPO, check=True)
    return str(out)


@pytest.fixture(scope="module")
def tree_md(tree_fmu):
    return read_model_description(tree_fmu)


def signals():
    return piecewise_constant(SEGMENTS, STOP, INPUTS)


@pytest.fixture(scope="module", params=sorted(MODES))
def runs(request, tree_fmu):
    start = dict(MODES[request.param])
    cs = simulate_fmu(
        tree_fmu,
        fmi_type="CoSimulation",
        stop_time=STOP,
        step_size=STEP,
        output_interval=STEP,
        input=signals(),
        start_values=start,
    )
    me = simulate_fmu(
        tree_fmu,
        fmi_type="ModelExchange",
        solver="CVode",
        stop_time=STOP,
        relative_tolerance=1e-10,
        output_interval=STEP,
        record_events=True,
        input=signals(),
        start_values=start,
    )
    _, first = np.unique(me["time"], return_index=True)
    return request.param, cs, me[np.sort(first)]


def test_fmpy_finds_no_problem(tree_fmu):
    assert validate_fmu(tree_fmu) == []
    with zipfile.ZipFile(tree_fmu) as zf:
        assert "resources/network.json" in zf.namelist()


def test_a_bypass_per_leaf(tree_md):
    by_name = {v.name: v for v in tree_md.modelVariables}
    for leaf in "DG":
        for name, causality in [("T", "output"), ("m_flow", "output"), ("m_flow_set", "input"), ("L", "parameter")]:
            assert by_name[f"{leaf}.bypass.{name}"].causality == causality, (leaf, name)
    assert not any(n.startswith("bypass.") for n in by_name), "a tree has no line-style bypass names"
    # 6 states per building, 2 bypasses, the producer lag
    assert tree_md.numberOfContinuousStates == 6 * 7 + 2 + 1


def test_co_simulation_agrees_with_cvode(runs, tree_md):
    mode, cs, me = runs
    np.testing.assert_allclose(cs["time"], me["time"], rtol=0, atol=1e-6)
    bad = {}
    for v in tree_md.modelVariables:
        if v.causality != "output":
            continue
        diff = np.abs(cs[v.name] - me[v.name])
        assert np.all(np.isfinite(cs[v.name])), v.name
        kind = v.declaredType.name if v.declaredType is not None else ""
        tol = TOL_K if kind == "Temperature" else 1e-9 if kind == "MassFlowRate" else None
        if tol is not None and diff.max() > tol:
            bad[v.name] = float(diff.max())
    assert not bad, f"{mode}: |CS - ME| above tolerance: {bad}"


def at(result, t):
    (k,) = np.flatnonzero(np.isclose(result["time"], t))
    return result[k]


def test_users_are_served_in_preorder(runs):
    mode, cs, _ = runs
    if mode != "setpoint":
        pytest.skip("the reactive producer chooses its own flow")
    scarce = at(cs, 5 * H)
    # A, B, C, D take 4 each, D's bypass 1, E the last 3: F and G starve.
    for b, flow in zip(BUILDINGS, [4, 4, 4, 4, 3, 0, 0]):
        assert scarce[f"{b}.m_U"] == pytest.approx(flow, abs=1e-12), b
    assert scarce["D.bypass.m_flow"] == pytest.approx(1.0, abs=1e-12)
    assert scarce["G.bypass.m_flow"] == pytest.approx(0.0, abs=1e-12)
    assert scarce["B.m_F"] == pytest.approx(13.0, abs=1e-12)
    assert scarce["A.m_R"] == pytest.approx(20.0, abs=1e-12)
    late = at(cs, 10 * H)
    # 30 kg/s: users take 17, D's bypass 2, G's its 0.5 and the remaining 10.5.
    assert late["G.bypass.m_flow"] == pytest.approx(11.0, abs=1e-12)
    assert np.ptp(cs["G.T_b"]) > 1.0
