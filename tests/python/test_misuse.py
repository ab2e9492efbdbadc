"""Misuse through the C API (SPEC §2): calls in the wrong state, unknown
value references, NaN or negative set-points, absurd values, null pointers
and a wrong GUID return fmi2Error or fmi2Warning with a message through the
importer's logger, never a crash or a silently wrong state."""

import ctypes
import math
import pathlib
import shutil

import pytest
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

from fmu_helpers import Logger, orphan_messages, fmi2CoSimulation, fmi2Error, fmi2OK, fmi2Warning, new_instance, status_of

UNKNOWN_VR = 10_000_000


def reals(*values):
    return (fmi2Real * len(values))(*values)


def vrs(*refs):
    return (fmi2ValueReference * len(refs))(*refs)


@pytest.fixture
def logger():
    return Logger()


@pytest.fixture
def slave(md, unzipdir, logger):
    fmu = new_instance(md, unzipdir, logger, name="misused")
    yield fmu
    fmu.fmi2FreeInstance(fmu.component)
    fmu.freeLibrary()


@pytest.fixture
def running(slave, vr):
    """An instance in step mode (initialized)."""
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr["A.m_flow_set"], vr["B.m_flow_set"], vr["C.m_flow_set"]], [3.0, 3.0, 3.0])
    slave.exitInitializationMode()
    return slave


def set_real(fmu, ref, value):
    return status_of(lambda: fmu.fmi2SetReal(fmu.component, vrs(ref), 1, reals(value)))


def get_real(fmu, ref):
    out = reals(0.0)
    status = status_of(lambda: fmu.fmi2GetReal(fmu.component, vrs(ref), 1, out))
    return status, out[0]


def do_step(fmu, t=0.0, h=900.0):
    return status_of(lambda: fmu.fmi2DoStep(fmu.component, t, h, 1))


def assert_logged(logger, min_status):
    assert logger.messages(min_status), f"no message of status >= {min_status} in {logger.records}"


def test_messages_carry_the_component_environment(slave, logger):
    logger.clear()
    before = len(orphan_messages())
    assert do_step(slave) == fmi2Error
    assert orphan_messages()[before:] == [], "logged with another componentEnvironment"
    assert logger.records, "the error was logged"


def test_do_step_before_initialization(slave, logger):
    logger.clear()
    assert do_step(slave) == fmi2Error
    assert_logged(logger, fmi2Error)


def test_exit_initialization_without_entering(slave, logger):
    logger.clear()
    assert status_of(lambda: slave.fmi2ExitInitializationMode(slave.component)) == fmi2Error
    assert_logged(logger, fmi2Error)


def test_unknown_value_reference(running, logger):
    logger.clear()
    status, _ = get_real(running, UNKNOWN_VR)
    assert status == fmi2Error
    assert_logged(logger, fmi2Error)
    logger.clear()
    assert set_real(running, UNKNOWN_VR, 1.0) == fmi2Error
    assert_logged(logger, fmi2Error)


def test_nan_set_point_is_rejected(running, vr, logger):
    logger.clear()
    assert set_real(running, vr["HP.T_supply_set"], math.nan) == fmi2Error
    assert_logged(logger, fmi2Error)
    # never a silently wrong state: either the instance refuses to go on,
    # or it goes on with finite values
    if do_step(running) <= fmi2Warning:
        for name in ("HP.T_supply", "A.T_F", "C.T_R"):
            status, value = get_real(running, vr[name])
            assert status == fmi2OK and math.isfinite(value), name


def test_negative_flow_request_warns_and_is_clamped(running, vr, logger):
    logger.clear()
    assert set_real(running, vr["A.m_flow_set"], -2.0) == fmi2Warning
    assert_logged(logger, fmi2Warning)
    assert do_step(running) == fmi2OK
    status, m_u = get_real(running, vr["A.m_U"])
    assert status == fmi2OK
    assert m_u == 0.0


def test_negative_absolute_temperature_is_rejected(running, vr, logger):
    logger.clear()
    assert set_real(running, vr["T_amb"], -5.0) == fmi2Error
    assert_logged(logger, fmi2Error)


def test_setting_an_output_is_rejected(running, vr, logger):
    logger.clear()
    assert set_real(running, vr["A.T_b"], 300.0) == fmi2Error
    assert_logged(logger, fmi2Error)


def test_setting_a_parameter_after_initialization_is_rejected(running, vr, logger):
    logger.clear()
    assert set_real(running, vr["A.C"], 1e6) == fmi2Error
    assert_logged(logger, fmi2Error)
    status, value = get_real(running, vr["A.C"])
    assert status == fmi2OK and value == pytest.approx(50e6)


def test_invalid_producer_mode(slave, vr, logger):
    logger.clear()
    status = status_of(lambda: slave.fmi2SetInteger(slave.component, vrs(vr["HP.mode"]), 1, (ctypes.c_int * 1)(7)))
    assert status == fmi2Error
    assert_logged(logger, fmi2Error)


def test_invalid_parameter_value(slave, vr, logger):
    logger.clear()
    assert set_real(slave, vr["A.F.D"], -0.4) == fmi2Error
    assert_logged(logger, fmi2Error)


def test_negative_step_size(running, logger):
    logger.clear()
    assert do_step(running, h=-900.0) == fmi2Error
    assert_logged(logger, fmi2Error)


def test_null_arrays(running, logger):
    logger.clear()
    assert status_of(lambda: running.fmi2SetReal(running.component, None, 2, None)) == fmi2Error
    assert_logged(logger, fmi2Error)
    logger.clear()
    assert status_of(lambda: running.fmi2GetReal(running.component, vrs(0), 1, None)) == fmi2Error
    assert_logged(logger, fmi2Error)


def test_null_component(slave):
    assert status_of(lambda: slave.fmi2DoStep(None, 0.0, 900.0, 1)) == fmi2Error
    assert status_of(lambda: slave.fmi2SetReal(None, vrs(0), 1, reals(1.0))) == fmi2Error
    assert status_of(lambda: slave.fmi2EnterInitializationMode(None)) == fmi2Error
    slave.fmi2FreeInstance(None)  # a no-op, not a crash


def instantiate_raw(fmu, unzipdir, logger, guid, resources=None, callbacks=True, name=b"raw"):
    location = resources if resources is not None else pathlib.Path(unzipdir, "resources").as_uri()
    return fmu.fmi2Instantiate(
        name,
        fmi2CoSimulation,
        guid.encode(),
        location.encode(),
        ctypes.byref(logger.callbacks) if callbacks else None,
        0,
        1,
    )


def test_wrong_guid(slave, md, unzipdir, logger):
    logger.clear()
    assert instantiate_raw(slave, unzipdir, logger, "{00000000-0000-0000-0000-000000000000}") is None
    assert_logged(logger, fmi2Error)
    # the right GUID works with the same library
    c = instantiate_raw(slave, unzipdir, logger, md.guid)
    assert c is not None
    slave.fmi2FreeInstance(c)


def test_bad_resource_location_falls_back_with_a_warning(slave, md, logger, tmp_path):
    """A resource location without the network: the FMU uses the resources
    next to its library (the unpacked FMU's) and says so."""
    logger.clear()
    c = instantiate_raw(slave, None, logger, md.guid, resources=tmp_path.as_uri())
    assert c is not None
    slave.fmi2FreeInstance(c)
    assert_logged(logger, fmi2Warning)


def test_no_network_anywhere(md, unzipdir, logger, tmp_path):
    """A library without resources beside it and a resource location
    without the network: no instance, and the reason is logged."""
    lib = pathlib.Path(unzipdir, "binaries", "linux64", f"{md.coSimulation.modelIdentifier}.so")
    bare = tmp_path / "bare"
    (bare / "binaries" / "linux64").mkdir(parents=True)
    shutil.copy(lib, bare / "binaries" / "linux64" / lib.name)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(bare), modelIdentifier=md.coSimulation.modelIdentifier)
    try:
        logger.clear()
        assert instantiate_raw(fmu, None, logger, md.guid, resources=(tmp_path / "nowhere").as_uri()) is None
        assert_logged(logger, fmi2Error)
    finally:
        fmu.freeLibrary()


def test_null_arguments_to_instantiate(slave, md, unzipdir, logger):
    # without callbacks the FMU cannot log, but it must not crash, and an
    # instance it returns must work
    c = instantiate_raw(slave, unzipdir, logger, md.guid, callbacks=False)
    if c is not None:
        assert status_of(lambda: slave.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)) == fmi2OK
        assert status_of(lambda: slave.fmi2EnterInitializationMode(c)) == fmi2OK
        assert status_of(lambda: slave.fmi2DoStep(c, 0.0, 900.0, 1)) == fmi2Error  # still initializing
        slave.fmi2FreeInstance(c)
    logger.clear()
    assert instantiate_raw(slave, unzipdir, logger, md.guid, name=None) is None
    assert_logged(logger, fmi2Error)


def test_model_exchange_misuse(md, unzipdir, logger):
    fmu = new_instance(md, unzipdir, logger, name="me", model_exchange=True)
    try:
        nx = md.numberOfContinuousStates
        dx = (fmi2Real * nx)()
        logger.clear()
        assert status_of(lambda: fmu.fmi2GetDerivatives(fmu.component, dx, nx)) == fmi2Error
        assert_logged(logger, fmi2Error)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        x = (fmi2Real * (nx + 1))()
        logger.clear()
        assert status_of(lambda: fmu.fmi2GetContinuousStates(fmu.component, x, nx + 1)) == fmi2Error
        assert_logged(logger, fmi2Error)
        assert status_of(lambda: fmu.fmi2GetContinuousStates(fmu.component, x, nx)) == fmi2OK
        x[0] = math.nan
        logger.clear()
        assert status_of(lambda: fmu.fmi2SetContinuousStates(fmu.component, x, nx)) == fmi2Error
        assert_logged(logger, fmi2Error)
    finally:
        fmu.fmi2FreeInstance(fmu.component)
        fmu.freeLibrary()
