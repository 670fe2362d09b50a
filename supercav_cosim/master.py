"""An FMI 2.0 co-simulation master on fmpy's low-level API (``fmpy.fmi2.FMU2Slave``).

The system is data, as an SSP would hold it: a list of :class:`Component` (instance name, FMU, parameter
values) and a list of :class:`Connection` (``instance.output -> instance.input``).  The master knows nothing
about the vehicle; :func:`loop_system` builds the project's plant/controller/faults loop from a scenario, and a
user can add a component (a sensor-noise block, a second vehicle) by adding to the lists.

Algorithm:

* instantiate every component, set up the experiment, enter initialisation, apply the parameters, then
  exchange values along the connections (one pass per component, so values propagate along any acyclic
  chain: the controller sees the plant's initial outputs), and exit initialisation;
* communication points on a fixed step that also hits every event time (fault onsets and ends) exactly;
* Gauss-Seidel: in component order, set a component's inputs from the current outputs, step it, read its
  outputs; Jacobi: every component steps on the outputs of the previous communication point;
* per component and step one vectorised fmi2SetReal and one fmi2GetReal (plus fmi2GetBoolean where a
  Boolean is recorded), with value references resolved once and the value buffers allocated once.

Recording, row k at t_k: a *sampled* component (all of its Real outputs have variability discrete, a
zero-order-hold block) is read after its doStep(t_k), giving the value it holds over [t_k, t_k+1); any other
component is read before its doStep(t_k), after its inputs are set.  At the final time sampled components
repeat their last values.  This is the row layout of the monolithic engine (results.py).
"""
from __future__ import annotations

import ctypes
import math
import shutil
import sys
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks

from .results import COLUMNS, Trajectory
from .timegrid import communication_points


class CosimError(RuntimeError):
    """A co-simulation that could not be set up or run (bad wiring, an FMU that failed)."""


@dataclass(frozen=True)
class Component:
    """One FMU instance of the system."""

    name: str
    fmu: Path
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """``source.output -> target.input``."""

    source: str
    output: str
    target: str
    input: str

    @classmethod
    def parse(cls, text: str) -> "Connection":
        """From ``"plant.z -> controller.z"``."""
        left, right = (s.strip() for s in text.split("->"))
        (s, o), (t, i) = left.split(".", 1), right.split(".", 1)
        return cls(s, o, t, i)


@dataclass(frozen=True)
class System:
    """Components in stepping order (for Gauss-Seidel) and the connections between them."""

    components: Sequence[Component]
    connections: Sequence[Connection]


# ---------------------------------------------------------------------------------------------
# The project's loop
# ---------------------------------------------------------------------------------------------
#: plant -> controller -> faults -> plant, by connector name
LOOP_CONNECTIONS = [Connection.parse(c) for c in (
    "plant.z -> controller.z", "plant.theta -> controller.theta", "plant.w -> controller.w",
    "plant.q -> controller.q",
    "controller.delta_f_cmd -> faults.delta_f_cmd", "controller.delta_c_cmd -> faults.delta_c_cmd",
    "faults.delta_f -> plant.delta_f", "faults.delta_c -> plant.delta_c",
)]
#: model identifier of each instance of the loop
LOOP_MODELS = {"plant": "SupercavitatingVehicle", "controller": "AdaptiveFTCController",
               "faults": "ActuatorFaultInjector"}


def loop_system(scenario, law: str, fmu_dir: str | Path) -> System:
    """The plant/controller/faults loop of ``scenario`` with control law ``law``.

    Gauss-Seidel order: controller, faults, plant (the monolithic engine's zero-order hold).  FMUs come from
    ``fmu_dir`` unless the scenario's ``[fmus]`` table names others.
    """
    params = scenario.component_parameters(law)
    comps = []
    for name in ("controller", "faults", "plant"):
        path = scenario.fmus.get(name, Path(fmu_dir) / f"{LOOP_MODELS[name]}.fmu")
        comps.append(Component(name, Path(path), params[name]))
    return System(comps, LOOP_CONNECTIONS)


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------
class _Instance:
    """An instantiated component with its value references and buffers resolved once."""

    def __init__(self, comp: Component, unzip_root: Path, messages: list):
        if not comp.fmu.is_file():
            raise CosimError(f"{comp.name}: no such FMU {comp.fmu}")
        self.name = comp.name
        self.md = read_model_description(str(comp.fmu))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(str(comp.fmu), str(unzip_root / comp.name))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=comp.name)

        def log(env, instance, status, category, message):
            if status >= 2:  # discard, error, fatal
                messages.append(f"{instance.decode()}: {message.decode()}")

        self._logger = fmi2CallbackLoggerTYPE(log)
        cb = fmi2CallbackFunctions()
        cb.logger, cb.allocateMemory, cb.freeMemory = (self._logger, defaultCallbacks.allocateMemory,
                                                       defaultCallbacks.freeMemory)
        self._callbacks = cb
        self.fmu.instantiate(callbacks=cb)
        reals = [v for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.sampled = bool(reals) and all(v.variability == "discrete" for v in reals)
        self.parameters = comp.parameters

    def var(self, name: str, causality: str):
        v = self.vars.get(name)
        if v is None or v.causality != causality:
            raise CosimError(f"{self.name} has no {causality} named {name!r}")
        return v

    def apply_parameters(self) -> None:
        for name, value in self.parameters.items():
            v = self.vars.get(name)
            if v is None or v.causality not in ("parameter", "input"):
                raise CosimError(f"{self.name} has no parameter named {name!r}")
            vr = [v.valueReference]
            if v.type == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.fmu.setInteger(vr, [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean(vr, [bool(value)])
            else:
                self.fmu.setString(vr, [str(value)])

    def prepare_io(self, inputs: list[str], outputs: list[str], booleans: list[str]) -> None:
        """Resolve value references and allocate ctypes buffers for the vectorised calls."""
        f = self.fmu
        self.n_in, self.n_out, self.n_bool = len(inputs), len(outputs), len(booleans)
        self.in_vr = (ctypes.c_uint * max(1, self.n_in))(*[self.var(n, "input").valueReference for n in inputs])
        self.in_val = (ctypes.c_double * max(1, self.n_in))()
        self.out_vr = (ctypes.c_uint * max(1, self.n_out))(*[self.var(n, "output").valueReference for n in outputs])
        self.out_val = (ctypes.c_double * max(1, self.n_out))()
        self.bool_vr = (ctypes.c_uint * max(1, self.n_bool))(*[self.var(n, "output").valueReference
                                                                for n in booleans])
        self.bool_val = (ctypes.c_int * max(1, self.n_bool))()
        # what a row records: the latest values for a sampled component; otherwise the values at the start of
        # the step: those of outputs with no direct feedthrough are the ones read after the previous step, and
        # only the outputs that depend on the inputs (ModelStructure/Outputs dependencies; none given = all)
        # are read again once the new inputs are set
        if self.sampled:
            self.rec_val, self.rec_bool = self.out_val, self.bool_val
            self.n_ff = 0
        else:
            self.rec_val = (ctypes.c_double * max(1, self.n_out))()
            self.rec_bool = (ctypes.c_int * max(1, self.n_bool))()
            direct = {u.variable.name for u in self.md.outputs if u.dependencies is None or u.dependencies}
            ff = [i for i, n in enumerate(outputs) if n in direct]
            self.n_ff = len(ff)
            self.ff_pos = ff
            self.ff_vr = (ctypes.c_uint * max(1, self.n_ff))(*[self.out_vr[i] for i in ff])
            self.ff_val = (ctypes.c_double * max(1, self.n_ff))()
        # the shared library's functions themselves (argument types set by fmpy), without fmpy's Python
        # wrapper: the status is checked here
        self._set = f.dll.fmi2SetReal
        self._get = f.dll.fmi2GetReal
        self._get_bool = f.dll.fmi2GetBoolean
        self._step = f.dll.fmi2DoStep
        self.c = f.component
        self.calls = 0

    def set_inputs(self) -> None:
        if self.n_in:
            self.calls += 1
            if self._set(self.c, self.in_vr, self.n_in, self.in_val) > 1:
                raise CosimError(f"{self.name}: fmi2SetReal failed")

    def read_outputs(self) -> None:
        if self.n_out:
            self.calls += 1
            if self._get(self.c, self.out_vr, self.n_out, self.out_val) > 1:
                raise CosimError(f"{self.name}: fmi2GetReal failed")
        if self.n_bool:
            self.calls += 1
            if self._get_bool(self.c, self.bool_vr, self.n_bool, self.bool_val) > 1:
                raise CosimError(f"{self.name}: fmi2GetBoolean failed")

    def record_latest(self) -> None:
        """Record the values last read (of a continuous component: after its previous step)."""
        ctypes.memmove(self.rec_val, self.out_val, ctypes.sizeof(self.out_val))
        ctypes.memmove(self.rec_bool, self.bool_val, ctypes.sizeof(self.bool_val))

    def keep_for_record(self) -> None:
        """Record the values at the start of the step (call after the inputs are set, before doStep)."""
        self.record_latest()
        if self.n_ff:
            self.calls += 1
            if self._get(self.c, self.ff_vr, self.n_ff, self.ff_val) > 1:
                raise CosimError(f"{self.name}: fmi2GetReal failed")
            rec, val = self.rec_val, self.ff_val
            for j, i in enumerate(self.ff_pos):
                rec[i] = val[j]

    def do_step(self, t: float, h: float) -> None:
        self.calls += 1
        if self._step(self.c, t, h, 1) > 1:
            raise CosimError(f"{self.name}: fmi2DoStep({t:.17g}, {h:.17g}) failed")


def run_system(system: System, start: float, stop: float, step: float, events: Sequence[float] = (),
               coupling: str = "gauss-seidel", record: Sequence[str] | None = None,
               progress: bool = False, stats: dict | None = None) -> Trajectory:
    """Co-simulate ``system`` and return the recorded outputs (``instance.output`` columns).

    ``stats``, if given, receives ``steps``, ``fmi_calls_per_step`` (set/get/doStep in the stepping loop) and
    ``loop_s``, the wall time of the stepping loop alone (without loading and initialising the FMUs).
    """
    if coupling not in ("gauss-seidel", "jacobi"):
        raise CosimError(f"unknown coupling {coupling!r}")
    names = [c.name for c in system.components]
    if len(set(names)) != len(names):
        raise CosimError(f"duplicate component names in {names}")
    grid = communication_points(start, stop, step, events)
    messages: list[str] = []
    tmp = Path(tempfile.mkdtemp(prefix="supercav_cosim_"))
    insts: dict[str, _Instance] = {}
    try:
        for comp in system.components:
            insts[comp.name] = _Instance(comp, tmp, messages)
        for c in system.connections:
            for side, causality, var in ((c.source, "output", c.output), (c.target, "input", c.input)):
                if side not in insts:
                    raise CosimError(f"connection {c.source}.{c.output} -> {c.target}.{c.input}: "
                                     f"no component {side!r}")
                insts[side].var(var, causality)
        if record is None:
            record = [f"{n}.{v.name}" for n, i in insts.items() for v in i.md.modelVariables
                      if v.causality == "output"]
        return _run(insts, system, grid, coupling, list(record), messages, progress, stats)
    except Exception as e:
        if messages and not isinstance(e, CosimError):
            raise CosimError(f"{e}; FMU messages: {' | '.join(messages[-5:])}") from e
        raise
    finally:
        for inst in insts.values():
            try:
                inst.fmu.terminate()
            except Exception:  # noqa: BLE001 - an FMU in error state may refuse; free it anyway
                pass
            try:
                inst.fmu.freeInstance()
            except Exception:  # noqa: BLE001
                pass
        shutil.rmtree(tmp, ignore_errors=True)


def _run(insts: dict[str, _Instance], system: System, grid: list[float], coupling: str, record: list[str],
         messages: list[str], progress: bool, stats: dict | None) -> Trajectory:
    order = [insts[c.name] for c in system.components]
    # what each component must read (connections + recorded) and write (connections)
    reads: dict[str, list[str]] = {n: [] for n in insts}
    bools: dict[str, list[str]] = {n: [] for n in insts}
    writes: dict[str, list[str]] = {n: [] for n in insts}
    for c in system.connections:
        if c.output not in reads[c.source]:
            reads[c.source].append(c.output)
        writes[c.target].append(c.input)
    for col in record:
        inst_name, var = col.split(".", 1)
        if inst_name not in insts:
            raise CosimError(f"recorded column {col}: no component {inst_name!r}")
        v = insts[inst_name].var(var, "output")
        target = bools if v.type == "Boolean" else reads
        if var not in target[inst_name]:
            target[inst_name].append(var)
    for n, inst in insts.items():
        inst.prepare_io(writes[n], reads[n], bools[n])
    # connection copy plan: (source instance, index in its output buffer, target instance, index in input buffer)
    plan = [(insts[c.source], reads[c.source].index(c.output), insts[c.target], i)
            for n in insts for i, c in enumerate(cn for cn in system.connections if cn.target == n)]
    by_target = {n: [p for p in plan if p[2] is insts[n]] for n in insts}
    # where each recorded column comes from: per buffer, (numpy view, buffer positions, column positions)
    groups = []
    for inst in insts.values():
        for is_bool, buf, names_ in ((False, inst.rec_val, reads[inst.name]), (True, inst.rec_bool, bools[inst.name])):
            pairs = [(names_.index(col.split(".", 1)[1]), j) for j, col in enumerate(record)
                     if col.split(".", 1)[0] == inst.name and col.split(".", 1)[1] in names_]
            if pairs:
                groups.append((np.ctypeslib.as_array(buf), _index([p[0] for p in pairs]),
                               _index([p[1] for p in pairs])))

    def pull(inst: _Instance) -> None:
        for src, si, _, ti in by_target[inst.name]:
            inst.in_val[ti] = src.out_val[si]

    def store_row(row: np.ndarray) -> None:
        for view, buf_idx, col_idx in groups:
            row[col_idx] = view[buf_idx]

    # ---- initialisation, with an exchange so that every input sees its source's initial output ----
    t0 = grid[0]
    for inst in order:
        inst.fmu.setupExperiment(startTime=t0, stopTime=grid[-1])
        inst.fmu.enterInitializationMode()
        inst.apply_parameters()
    for _ in range(len(order)):
        for inst in order:
            inst.read_outputs()
        for inst in order:
            pull(inst)
            inst.set_inputs()
    for inst in order:
        inst.fmu.exitInitializationMode()
        inst.read_outputs()

    data = np.empty((len(grid), len(record)))
    calls_before = sum(i.calls for i in order)
    continuous = [i for i in order if not i.sampled]
    ticker = _Progress(grid[-1] - t0) if progress else None
    step_fn = _gauss_seidel_step if coupling == "gauss-seidel" else _jacobi_step
    loop_start = _time.perf_counter()
    for k in range(len(grid) - 1):
        t = grid[k]
        h = grid[k + 1] - t
        try:
            step_fn(order, continuous, pull, t, h)
        except Exception as e:
            raise CosimError(f"step at t = {t:g} failed: {e}" + (f"; {' | '.join(messages[-5:])}" if messages
                                                                  else "")) from None
        store_row(data[k])
        if ticker:
            ticker.update(t + h - t0)
    if stats is not None:
        stats["loop_s"] = _time.perf_counter() - loop_start
        stats["steps"] = len(grid) - 1
        stats["fmi_calls_per_step"] = (sum(i.calls for i in order) - calls_before) / (len(grid) - 1)
    for inst in continuous:  # the final row: the values after the last step, with the inputs of that step
        inst.record_latest()
    store_row(data[-1])
    return Trajectory(["time"] + record, np.column_stack([np.array(grid), data]))


def _index(positions: list[int]):
    """A slice where the positions are consecutive (much cheaper per row than an index array)."""
    if positions == list(range(positions[0], positions[0] + len(positions))):
        return slice(positions[0], positions[0] + len(positions))
    return np.array(positions)


def _gauss_seidel_step(order, continuous, pull, t, h):
    # in order: inputs from the latest outputs, then the step.  A continuous component is read before its
    # step (its value at t, feedthrough included) for the record, and after it for the components downstream;
    # a sampled one is read after its step (the value it holds from t).
    for inst in order:
        pull(inst)
        inst.set_inputs()
        if not inst.sampled:
            inst.keep_for_record()
        inst.do_step(t, h)
        inst.read_outputs()


def _jacobi_step(order, continuous, pull, t, h):
    # every component on the outputs of the previous communication point
    for inst in order:
        pull(inst)
    for inst in order:
        inst.set_inputs()
    for inst in continuous:
        inst.keep_for_record()
    for inst in order:
        inst.do_step(t, h)
    for inst in order:
        inst.read_outputs()


class _Progress:
    """A line per second on stderr: simulated time, percentage, speed."""

    def __init__(self, span: float):
        self.span = span
        self.t0 = self.last = _time.perf_counter()

    def update(self, done: float) -> None:
        now = _time.perf_counter()
        if now - self.last >= 1.0:
            self.last = now
            print(f"  t = {done:8.3f} s  {100 * done / self.span:5.1f} %  ({done / (now - self.t0):.2f} s/s)",
                  file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
def simulate_cosim(scenario, law: str, coupling: str = "gauss-seidel", fmu_dir: str | Path | None = None,
                   progress: bool = False, stats: dict | None = None) -> Trajectory:
    """Co-simulate the scenario's loop; columns as the monolithic engine's (results.COLUMNS)."""
    from .build import ROOT, build_fmus, fmus_are_current

    fmu_dir = Path(fmu_dir) if fmu_dir is not None else ROOT / "build"
    if not fmus_are_current(fmu_dir):
        build_fmus(fmu_dir, quiet=not progress)
    system = loop_system(scenario, law, fmu_dir)
    return run_system(system, scenario.start, scenario.stop, scenario.step, scenario.event_times(), coupling,
                      record=COLUMNS[1:], progress=progress, stats=stats)
