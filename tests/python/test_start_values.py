"""Start values set before initialization are the outputs at t = 0, and
the FMU state can be saved, restored and serialized (the capability flags
of the modelDescription)."""

import numpy as np
import pytest
from fmpy import simulate_fmu

from fmu_helpers import Logger, new_instance

STARTS = {
    "A.T_b_start": 295.15,
    "B.T_b_start": 291.65,
    "A.T_F_start": 340.15,
    "C.T_R_start": 310.4,
    "bypass.T_start": 320.0,
    "HP.T_lag_start": 345.0,
}


def initialized(md, unzipdir, vr, logger, params):
    fmu = new_instance(md, unzipdir, logger)
    fmu.setupExperiment(startTime=0.0)
    for name, value in params.items():
        if name == "HP.mode":
            fmu.setInteger([vr[name]], [value])
        else:
            fmu.setReal([vr[name]], [value])
    fmu.enterInitializationMode()
    fmu.setReal([vr["A.m_flow_set"]], [2.0])
    fmu.exitInitializationMode()
    return fmu


def test_start_values_are_the_initial_outputs(md, unzipdir, vr):
    fmu = initialized(md, unzipdir, vr, Logger(), STARTS)
    try:
        for name, value in STARTS.items():
            state = name.removesuffix("_start")
            if state == "HP.T_lag":
                continue  # local; not an output
            assert fmu.getReal([vr[state]]) == [value], state
        # untouched states keep the modelDescription's start values
        default = {v.name: float(v.start) for v in md.modelVariables if v.name.endswith("_start")}
        assert fmu.getReal([vr["B.T_S1"]]) == [default["B.T_S1_start"]]
        assert fmu.getReal([vr["C.T_b"]]) == [default["C.T_b_start"]]
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_reactive_supply_starts_at_the_lag_start(md, unzipdir, vr):
    fmu = initialized(md, unzipdir, vr, Logger(), {"HP.mode": 2, "HP.T_lag_start": 345.0})
    try:
        assert fmu.getReal([vr["HP.T_supply"]]) == [345.0]
    finally:
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_start_values_through_simulate_fmu(fmu_path, fmi_type):
    starts = {k: v for k, v in STARTS.items() if k != "HP.T_lag_start"}
    result = simulate_fmu(
        fmu_path,
        fmi_type=fmi_type,
        stop_time=1800.0,
        output_interval=900.0,
        start_values=starts,
        output=[k.removesuffix("_start") for k in starts],
    )
    for name, value in starts.items():
        assert result[name.removesuffix("_start")][0] == value, name


def test_fmu_state_round_trip(md, unzipdir, vr):
    fmu = initialized(md, unzipdir, vr, Logger(), {})
    watch = [vr[n] for n in ("A.T_b", "A.T_S2", "C.T_R", "HP.T_return")]
    try:
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=900.0)
        saved = fmu.getFMUstate()
        serialized = fmu.serializeFMUstate(saved)
        fmu.doStep(currentCommunicationPoint=900.0, communicationStepSize=900.0)
        reference = fmu.getReal(watch)
        fmu.doStep(currentCommunicationPoint=1800.0, communicationStepSize=900.0)
        assert fmu.getReal(watch) != reference
        fmu.setFMUstate(saved)
        fmu.doStep(currentCommunicationPoint=900.0, communicationStepSize=900.0)
        assert fmu.getReal(watch) == reference
        restored = fmu.deSerializeFMUstate(serialized)
        fmu.setFMUstate(restored)
        fmu.doStep(currentCommunicationPoint=900.0, communicationStepSize=900.0)
        assert fmu.getReal(watch) == reference
        fmu.freeFMUstate(saved)
        fmu.freeFMUstate(restored)
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_default_start_values_are_written(md):
    starts = {v.name: v for v in md.modelVariables if v.name.endswith("_start")}
    assert len(starts) == md.numberOfContinuousStates
    assert float(starts["A.T_b_start"].start) == pytest.approx(289.15)
    assert float(starts["A.T_F_start"].start) == pytest.approx(323.15)
    assert np.isfinite([float(v.start) for v in starts.values()]).all()
