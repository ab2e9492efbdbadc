"""Helpers for driving the plant FMU through fmpy's low-level API."""

import ctypes
import itertools
from typing import Callable, Dict, List, Tuple

import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2Error,
    fmi2OK,
    fmi2Warning,
)
from fmpy.logging import addLoggerProxy

__all__ = [
    "Logger",
    "orphan_messages",
    "status_of",
    "new_instance",
    "fmi2OK",
    "fmi2Warning",
    "fmi2Error",
    "fmi2CoSimulation",
    "FMICallException",
    "INPUTS",
    "piecewise_constant",
]


# fmpy's native proxy (which formats the variadic message) keeps one Python
# logger for the whole process; it dispatches here on componentEnvironment.
_LOGGERS: Dict[int, "Logger"] = {}
_ORPHANS: List[Tuple[object, int, str]] = []
_NEXT_ENV = itertools.count(0x5EED)


def _dispatch(env, instance_name, status, category, message) -> None:
    text = message.decode("utf-8", "replace") if message else ""
    logger = _LOGGERS.get(env)
    if logger is None:
        _ORPHANS.append((env, status, text))
    else:
        cat = category.decode("utf-8", "replace") if category else ""
        logger.records.append((status, cat, text))


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)
_ALLOC = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


class Logger:
    """Collects the log messages of the instances made with its callbacks,
    recognised by their componentEnvironment (a unique number, `env`)."""

    def __init__(self) -> None:
        self.records: List[Tuple[int, str, str]] = []
        self.env = next(_NEXT_ENV)
        _LOGGERS[self.env] = self
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _DISPATCH
        self.callbacks.allocateMemory = _ALLOC
        self.callbacks.freeMemory = _FREE
        self.callbacks.componentEnvironment = self.env
        addLoggerProxy(ctypes.byref(self.callbacks))

    def clear(self) -> None:
        self.records.clear()

    def messages(self, min_status: int = fmi2OK) -> List[str]:
        return [m for s, _, m in self.records if s >= min_status]


def orphan_messages() -> List[Tuple[object, int, str]]:
    """Messages whose componentEnvironment matched no Logger."""
    return list(_ORPHANS)


def status_of(call: Callable[[], int]) -> int:
    """The fmi2Status of a raw fmpy call (fmpy raises on error statuses)."""
    try:
        res = call()
    except FMICallException as e:
        return e.status
    return fmi2OK if res is None else res


def new_instance(md, unzipdir, logger: Logger, name: str = "plant", model_exchange: bool = False):
    """Loads the library and instantiates one FMU with `logger` (logging on)."""
    cls = FMU2Model if model_exchange else FMU2Slave
    fmu = cls(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate(callbacks=logger.callbacks, loggingOn=True)
    return fmu


# The inputs of the benchmark network, in the order of the signal table.
INPUTS = ["T_amb", "HP.T_supply_set", "HP.m_flow_set", "A.m_flow_set", "B.m_flow_set", "C.m_flow_set"]


def piecewise_constant(segments, stop_time: float, names=None) -> np.ndarray:
    """A structured array for fmpy's `input=`: `segments` is a list of
    (start time, tuple of values of `names`, by default INPUTS); each change is written twice at
    its time (value before, value after), which fmpy treats as an input
    event, so the values are held constant in between (zero-order hold)
    both in Co-Simulation and in Model Exchange."""
    dtype = [("time", np.float64)] + [(n, np.float64) for n in (INPUTS if names is None else names)]
    rows = []
    for k, (t, values) in enumerate(segments):
        if k == 0:
            assert t == 0.0
        else:
            rows.append((t,) + tuple(segments[k - 1][1]))
        rows.append((t,) + tuple(values))
    rows.append((stop_time,) + tuple(segments[-1][1]))
    return np.array(rows, dtype=dtype)
