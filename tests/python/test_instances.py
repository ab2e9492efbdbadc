"""Several instances in one process (SPEC §2): each keeps its own
parameters and state, and the results are deterministic."""

import pytest

from fmu_helpers import Logger, new_instance

STEP = 900.0
N_STEPS = 24
INPUTS = {"HP.T_supply_set": 348.15, "HP.m_flow_set": 12.0, "A.m_flow_set": 4.0, "B.m_flow_set": 3.0, "C.m_flow_set": 2.0}
WATCH = ["A.T_b", "A.T_S2", "B.T_b", "C.T_R", "HP.T_return", "HP.Q"]


class Run:
    """One instance stepped with constant inputs."""

    def __init__(self, md, unzipdir, vr, name, params, t_amb):
        self.vr = vr
        self.logger = Logger()
        self.fmu = new_instance(md, unzipdir, self.logger, name=name)
        self.fmu.setupExperiment(startTime=0.0)
        for k, v in params.items():
            self.fmu.setReal([vr[k]], [v])
        self.fmu.enterInitializationMode()
        inputs = dict(INPUTS, T_amb=t_amb)
        self.fmu.setReal([vr[k] for k in inputs], list(inputs.values()))
        self.fmu.exitInitializationMode()
        self.t = 0.0
        self.trace = [self.get()]

    def get(self):
        return self.fmu.getReal([self.vr[k] for k in WATCH])

    def step(self):
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=STEP)
        self.t += STEP
        self.trace.append(self.get())

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


CASES = [
    ("one", {}, 268.15),
    ("two", {"A.C": 20e6, "B.C": 80e6}, 278.15),
]


def alone(md, unzipdir, vr, name, params, t_amb):
    run = Run(md, unzipdir, vr, name, params, t_amb)
    for _ in range(N_STEPS):
        run.step()
    run.close()
    return run.trace


def test_interleaved_instances_are_independent(md, unzipdir, vr):
    runs = [Run(md, unzipdir, vr, name, p, t) for name, p, t in CASES]
    for _ in range(N_STEPS):
        for run in runs:
            run.step()
    traces = [run.trace for run in runs]
    for run in runs:
        run.close()
    # the two differ (else the test proves nothing) ...
    assert abs(traces[0][-1][0] - traces[1][-1][0]) > 0.1
    # ... and each equals its run alone, bit for bit
    for (name, p, t), trace in zip(CASES, traces):
        assert alone(md, unzipdir, vr, name + "-alone", p, t) == trace, name


def test_two_live_instances_do_not_share_parameters(md, unzipdir, vr):
    a = Run(md, unzipdir, vr, "a", {"A.C": 30e6}, 268.15)
    b = Run(md, unzipdir, vr, "b", {}, 268.15)
    try:
        assert a.fmu.getReal([vr["A.C"]]) == [pytest.approx(30e6)]
        assert b.fmu.getReal([vr["A.C"]]) == [pytest.approx(50e6)]
    finally:
        a.close()
        b.close()
