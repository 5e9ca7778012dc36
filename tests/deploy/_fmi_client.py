"""FMPy (an FMI client written elsewhere) driving the exported FMUs in the tests."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave


class Slave:
    """One instance of an FMU (FMI 2.0 or 3.0), unzipped into ``where``, with its log kept."""

    def __init__(self, fmu: Path, where: Path, name: str | None = None) -> None:
        self.md = read_model_description(str(fmu))
        where.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(where)
        self.dir = where
        ident = self.md.coSimulation.modelIdentifier
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        self.h = float(self.md.defaultExperiment.stepSize)
        self.log: list[tuple[int, str]] = []
        self.v3 = self.md.fmiVersion.startswith("3")
        kind = FMU3Slave if self.v3 else FMU2Slave
        self.fmu = kind(
            guid=self.md.guid,
            unzipDirectory=str(where),
            modelIdentifier=ident,
            instanceName=name or ident,
        )

    def _logger2(self, env, instance, status, category, message):
        self.log.append((status, message.decode()))

    def _logger3(self, env, status, category, message):
        self.log.append((status, message.decode()))

    def instantiate(self) -> None:
        if self.v3:
            self.fmu.instantiate(logMessage=self._logger3)
            return
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._logger2)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb
        self.fmu.instantiate(callbacks=cb)

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def start(self, t0: float = 0.0) -> Slave:
        self.instantiate()
        if self.v3:
            self.fmu.enterInitializationMode(startTime=t0)
        else:
            self.fmu.setupExperiment(startTime=t0)
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def get(self, names: list[str]) -> list[float]:
        vrs = [self.vr[n] for n in names]
        return self.fmu.getFloat64(vrs) if self.v3 else self.fmu.getReal(vrs)

    def set(self, names: list[str], values) -> None:
        vrs, vals = [self.vr[n] for n in names], [float(v) for v in values]
        if self.v3:
            self.fmu.setFloat64(vrs, vals)
        else:
            self.fmu.setReal(vrs, vals)

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def co_simulate(
    plant: Slave,
    controller: Slave,
    n: int,
    gains: dict[str, float] | None = None,
    order: str = "gauss-seidel",
) -> dict[str, np.ndarray]:
    """The pair connected by name at the sample period, ``n`` communication points.

    ``order="gauss-seidel"`` (the issue's): at each ``t_k`` the controller's inputs
    from the plant's outputs, the controller's step over ``[t_k, t_k + h]``, the
    plant's input from the controller's output, the plant's step.
    ``order="feedthrough"`` (a master following the declared dependencies): the
    controller's inputs, its output read at ``t_k``, the plant's input, then the plant
    stepped before the controller. Returns the plant's outputs at ``t_0 .. t_{n-1}``.
    """
    h = plant.h
    assert controller.h == h
    plant.start()
    controller.start()
    if gains:
        controller.set(list(gains), list(gains.values()))
    ins, cmd = controller.names("input"), controller.names("output")
    outs = plant.names("output")
    rows = []
    for k in range(n):
        t = k * h
        rows.append(plant.get(outs))
        controller.set(ins, plant.get(ins))
        if order == "gauss-seidel":
            controller.step(t, h)
            plant.set(cmd, controller.get(cmd))
            plant.step(t, h)
        else:
            plant.set(cmd, controller.get(cmd))
            plant.step(t, h)
            controller.step(t, h)
    plant.close()
    controller.close()
    a = np.array(rows)
    return {name: a[:, i] for i, name in enumerate(outs)}


def moved_copy(fmu: Path, elsewhere: Path) -> Path:
    """The FMU file copied to another folder (the original folder removed)."""
    elsewhere.mkdir(parents=True, exist_ok=True)
    target = elsewhere / fmu.name
    shutil.copy2(fmu, target)
    shutil.rmtree(fmu.parent)
    return target
