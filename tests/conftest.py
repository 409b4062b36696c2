"""Shared fixtures: the packed FMUs (built by test.sh / `bogie pack`) and helpers to
drive them through fmpy with a logger that records what the FMU says."""

import os
import pathlib
import shutil

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, calloc, free

ROOT = pathlib.Path(__file__).resolve().parent.parent
FMU_DIR = pathlib.Path(os.environ.get("FMU_DIR", ROOT / "target" / "fmu"))


def fmu_path(name: str) -> str:
    p = FMU_DIR / f"{name}.fmu"
    if not p.exists():
        pytest.fail(f"{p} missing: run `cargo run --release -p bogie -- pack` first")
    return str(p)


def _model_fixtures(prefix: str, model: str):
    """The session fixtures `<prefix>_fmu` (the packed FMU's path), `<prefix>_md` (its
    model description) and `<prefix>_dir` (the FMU unpacked, removed at the end)."""

    def path():
        return fmu_path(model)

    def md():
        return read_model_description(fmu_path(model))

    def unpacked():
        d = extract(fmu_path(model))
        yield d
        shutil.rmtree(d, ignore_errors=True)

    return tuple(
        pytest.fixture(f, scope="session", name=f"{prefix}_{kind}")
        for f, kind in ((path, "fmu"), (md, "md"), (unpacked, "dir"))
    )


bogie_fmu, bogie_md, bogie_dir = _model_fixtures("bogie", "BogieTrack")
det_fmu, det_md, det_dir = _model_fixtures("det", "CccDetector")


_RECORDERS = {}


def _dispatch(env, instance, status, category, message):
    # fmpy's native logger proxy (which formats the variadic arguments) keeps one
    # target per process: route by componentEnvironment to the instance's recorder.
    rec = _RECORDERS.get(env or 0)
    if rec is not None:
        rec(env, instance, status, category, message)


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)


class Recorder:
    """A logger callback that keeps (status, category, message)."""

    def __init__(self):
        self.messages = []
        self.id = len(_RECORDERS) + 1
        _RECORDERS[self.id] = self

    def __call__(self, env, instance, status, category, message):
        self.messages.append((status, category.decode() if category else "", message.decode() if message else ""))

    def text(self):
        return "\n".join(m for _, _, m in self.messages)

    def callbacks(self):
        cb = fmi2CallbackFunctions()
        cb.logger = _DISPATCH
        cb.componentEnvironment = self.id
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            from ctypes import byref

            addLoggerProxy(byref(cb))
        except Exception:
            pass
        self._keep = cb
        return cb


def vrs(md):
    return {v.name: v.valueReference for v in md.modelVariables}


def slave(md, unzipdir, name="inst", recorder=None, logging_on=False):
    """An instantiated FMU2Slave with a recording logger."""
    rec = recorder or Recorder()
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate(callbacks=rec.callbacks(), loggingOn=logging_on)
    s.recorder = rec
    return s


def initialize(s, start_time=0.0):
    """setupExperiment, enter and exit initialisation."""
    s.setupExperiment(startTime=start_time)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def started(md, unzipdir, name="inst"):
    """An instance past initialisation, at t = 0."""
    return initialize(slave(md, unzipdir, name))
