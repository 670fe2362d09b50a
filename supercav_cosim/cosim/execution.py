"""Execution: a co-simulation run from start to stop (:func:`run_system`), on fmpy's low-level API.

The system is data (:mod:`.system`): components (instance name, FMU, parameter values) and connections
(``instance.output -> instance.input``).  The master knows nothing about the FMUs beyond their
modelDescription.xml: a user adds a component (a sensor-noise block, a second vehicle) by adding to the lists.
Its parts, as libcosim cuts its own:

* the FMI instances: :mod:`.fmi2_instance` and :mod:`.fmi3_instance`, one adapter per FMI version, every status
  checked in one place (:mod:`.status`); an FMI 3.0 FMU is instantiated without event mode and without early
  return, so it steps on the same grid (which hits every fault onset and end) and gives the same values;
* the algorithm: :mod:`.algorithm` (wiring, initialisation, a Gauss-Seidel or Jacobi step), on communication
  points of a fixed step that also hit every event time exactly (:mod:`.timegrid`);
* the observer: :mod:`.observer`, the recording rule;
* this module: the run, its stepping loop in C (:mod:`.stepper`, ``native/stepper.c``: the same calls in the same
  order on the same buffers, so the same bytes; the default) or in Python (``master="python"``, the reference),
  checkpoints (:mod:`.checkpoint`), interrupts and progress.  A Ctrl-C (SIGINT) during the steps is held while
  the FMUs' own Python runs (which would otherwise turn it into a failed fmi2DoStep) and raised as
  KeyboardInterrupt between steps (Python) or between chunks of steps of about 0.1 s (C).
"""
from __future__ import annotations

import ctypes
import signal
import sys
import threading
import time as _time
from pathlib import Path
from typing import Sequence

import numpy as np
from fmpy import read_model_description

from .algorithm import STEPS, check_coupling, initialise, wire
from .checkpoint import Checkpoint, CheckpointPlan
from .fmi2_instance import Fmi2Instance
from .fmi3_instance import Fmi3Instance
from .observer import Group, Observer
from .status import FMI2_DISCARD, FmiCallError, check_status
from .stepper import CStepper
from .system import Component, CosimError, StepFailed, System
from .timegrid import communication_points
from .trajectory import Trajectory

#: the stepping loops: in C (the default) or in Python (the reference)
MASTERS = ("c", "python")


def run_system(system: System, start: float, stop: float, step: float, events: Sequence[float] = (),
               coupling: str = "gauss-seidel", record: Sequence[str] | None = None,
               progress: bool = False, stats: dict | None = None, master: str = "c",
               checkpoint_at: float | None = None, on_checkpoint=None, resume: Checkpoint | None = None) -> Trajectory:
    """Co-simulate ``system`` from ``start`` to ``stop`` and return the recorded outputs.

    Parameters
    ----------
    system : System
        The components, in Gauss-Seidel stepping order, and the connections between them.
    start, stop : float
        Start and stop time, s.
    step : float
        Communication step h, s; the last step may be shorter so that the grid ends at ``stop``.
    events : sequence of float, optional
        Times the grid must hit exactly (a fault onset): a point is moved onto each, or inserted.
    coupling : {"gauss-seidel", "jacobi"}
        Gauss-Seidel steps the components in order, each on the latest outputs; Jacobi steps all of them on
        the outputs of the previous communication point.
    record : sequence of str, optional
        ``instance.output`` columns to record (default: every output of every component).
    progress : bool
        Print the simulated time and speed to stderr about once a second.
    stats : dict, optional
        Receives ``steps``, ``fmi_calls_per_step`` (set/get/doStep in the stepping loop) and ``loop_s``, the wall
        time of the stepping loop alone (without loading and initialising the FMUs).  Given with
        ``time_calls`` true, the C loop also times each FMI call: ``call_s`` maps (instance, function) to
        seconds.
    master : {"c", "python"}
        The stepping loop in C (:mod:`.stepper`) or in Python; both give the same bytes.
    checkpoint_at : float, optional
        Take a :class:`~.checkpoint.Checkpoint` at the first communication point at or after this time and
        hand it to ``on_checkpoint``; the run goes on.  The C master only.
    on_checkpoint : callable, optional
        Receives the checkpoint (e.g. to write ``Checkpoint.to_bytes()`` to a file).
    resume : Checkpoint, optional
        Go on from this checkpoint, taken in the same system (:meth:`~.checkpoint.Checkpoint.check`), instead
        of from the start: the result is the uninterrupted run's, to the bit.  The C master only.

    Returns
    -------
    Trajectory
        ``time`` and the recorded columns, one row per communication point (the recording rule: :mod:`.observer`).

    Raises
    ------
    StepFailed
        A component's fmi2DoStep returned fmi2Discard or worse: it carries the rows recorded up to that
        communication point and every message the FMUs logged.
    CosimError
        Bad wiring (an unknown component or variable, duplicate names), a missing FMU, or another FMI call that
        returned fmi2Discard or worse (:class:`~.status.FmiCallError`, with the FMUs' last logged messages).
    """
    _check_run_options(system, coupling, master, checkpoint_at is not None or resume is not None)
    grid = communication_points(start, stop, step, events)
    messages: list[str] = []
    insts: dict[str, Fmi2Instance] = {}
    try:
        _load_instances(system, messages, insts)
        if record is None:
            record = [f"{n}.{v.name}" for n, i in insts.items() for v in i.md.modelVariables
                      if v.causality == "output"]
        checkpoints = None
        if checkpoint_at is not None or resume is not None:
            checkpoints = CheckpointPlan([insts[c.name] for c in system.components], system, grid, coupling,
                                       list(record), checkpoint_at, on_checkpoint, resume)
        return _run(insts, system, grid, coupling, list(record), progress, stats, master, checkpoints)
    except StepFailed as e:
        e.messages = list(messages)
        if messages:
            e.args = (f"{e}; FMU messages: {' | '.join(messages[-5:])}",)
        raise
    except Exception as e:
        if not messages:
            raise
        raise CosimError(f"{e}; FMU messages: {' | '.join(messages[-5:])}") from e
    finally:
        for inst in insts.values():
            # an FMU in an error state may refuse to terminate (its status is not checked); it is freed anyway
            inst.release()


def _check_run_options(system: System, coupling: str, master: str, checkpoints: bool) -> None:
    """:func:`run_system`'s options and the components' names, before anything is loaded."""
    check_coupling(coupling)
    if master not in MASTERS:
        raise CosimError(f"unknown master {master!r} (expected one of {MASTERS})")
    if checkpoints and master != "c":
        raise CosimError("checkpoints are taken and resumed by the C master (master 'c')")
    names = [c.name for c in system.components]
    if len(set(names)) != len(names):
        raise CosimError(f"duplicate component names in {names}")


def _load_instances(system: System, messages: list[str], insts: dict[str, Fmi2Instance]) -> None:
    """Each component's FMU instantiated into ``insts`` (filled as they load, so that the caller frees those
    loaded when one fails), and each connection's variables looked up."""
    for comp in system.components:
        insts[comp.name] = _instance(comp, messages)
    for c in system.connections:
        for side, causality, var in ((c.source, "output", c.output), (c.target, "input", c.input)):
            if side not in insts:
                raise CosimError(f"connection {c.source}.{c.output} -> {c.target}.{c.input}: "
                                 f"no component {side!r}")
            insts[side].var(var, causality)


def _run(insts: dict[str, Fmi2Instance], system: System, grid: list[float], coupling: str, record: list[str],
         progress: bool, stats: dict | None, master: str, checkpoints: CheckpointPlan | None = None) -> Trajectory:
    order = [insts[c.name] for c in system.components]
    reads, bools = wire(insts, system, record)
    initialise(order, grid)
    ticker = Progress(grid[-1] - grid[0]) if progress else None
    if stats is not None:
        stats["steps"] = len(grid) - 1
        stats["fmi_calls_per_step"] = sum(i.calls_per_step() for i in order)
    with HeldInterrupt() as interrupt:
        if master == "c":
            return _step_in_c(order, grid, coupling, record, reads, bools, ticker, interrupt, stats, checkpoints)
        return _step_in_python(order, grid, coupling, record, reads, bools, ticker, interrupt, stats)


def _instance(comp: Component, messages: list) -> Fmi2Instance:
    """The instance of ``comp``, of the adapter for its FMU's FMI version (its modelDescription's)."""
    if not Path(comp.fmu).is_file():
        raise CosimError(f"{comp.name}: no such FMU {comp.fmu}")
    md = read_model_description(str(comp.fmu))
    return (Fmi3Instance if md.fmiVersion.startswith("3") else Fmi2Instance)(comp, messages, md)


def _observer(order: list[Fmi2Instance], grid: list[float], record: list[str], reads: dict, bools: dict) -> Observer:
    """The observer of ``record``: a group for each instance's Reals and one for its Booleans (their record buffers,
    :attr:`~.fmi2_instance.Fmi2Instance.row_views`), each given its values after initialisation."""
    columns = {col: j for j, col in enumerate(record, start=1)}
    groups: list[Group] = []
    for inst in order:
        inst.row_groups = []
        for names, view, kind in zip((reads[inst.name], bools[inst.name]), inst.row_views, "di"):
            picks = tuple((p, columns[f"{inst.name}.{n}"]) for p, n in enumerate(names)
                          if f"{inst.name}.{n}" in columns)
            inst.row_groups.append((len(groups), view))
            groups.append(Group(len(names), picks, inst.sampled, kind))
    observer = Observer(grid, ["time"] + record, groups)
    for inst in order:
        for g, view in inst.row_groups:
            observer.start(g, view)
    return observer


def _step_in_python(order, grid, coupling, record, reads, bools, ticker, interrupt, stats) -> Trajectory:
    """The stepping loop of :func:`_run` in Python (``master="python"``, the reference)."""
    observer = _observer(order, grid, record, reads, bools)
    step = STEPS[coupling]
    loop_start = _time.perf_counter()
    for k in range(len(grid) - 1):
        t = grid[k]
        h = grid[k + 1] - t
        try:
            step(order, ctypes.c_double(t), ctypes.c_double(h), k, observer)
        except FmiCallError as e:
            def rows_to_k(k=k):
                observer.fill(k)
                return observer.trajectory(k + 1)
            raise _failed_step(e, t, rows_to_k, next(i for i in order if i.name == e.instance)) from None
        except Exception as e:
            raise CosimError(f"step at t = {t:g} failed: {e}") from None
        if interrupt.pending:
            interrupt.deliver()
        if ticker:
            ticker.update(t + h - grid[0])
    if stats is not None:
        stats["loop_s"] = _time.perf_counter() - loop_start
    observer.final_row([view for inst in order for view in inst.latest_views])   # the groups' order
    return observer.trajectory()


def _failed_step(e: FmiCallError, t: float, rows, inst: Fmi2Instance) -> CosimError:
    """What a call of ``inst`` that failed in the step from t raises, in either loop: for fmi2DoStep, StepFailed
    with the rows up to t (``rows()``; values a component had not given for t yet are its previous ones), a
    result for the caller to judge, and, when the step was discarded by an FMU that asks to terminate, when it
    stopped and the message it gave; for any other call, CosimError."""
    if e.function not in ("fmi2DoStep", "fmi3DoStep"):
        return CosimError(f"step at t = {t:g} failed: {e}")
    terminated_at = inst.terminated_at() if e.status == FMI2_DISCARD else None
    return StepFailed(f"step at t = {t:g} failed: {e}", rows(), t, e.instance, [], terminated_at,
                      inst.discard_message if terminated_at is not None else None)


#: the C loop returns to Python about this often (s of wall time): progress, and Ctrl-C, are seen then
_C_CHUNK_SECONDS = 0.1


def _step_in_c(order, grid, coupling, record, reads, bools, ticker, interrupt, stats, checkpoints) -> Trajectory:
    """The stepping loop of :func:`_run` in C (:class:`~.stepper.CStepper`), in chunks of about
    :data:`_C_CHUNK_SECONDS`; failures are raised as the Python loop raises them."""
    timed = bool(stats and stats.get("time_calls"))
    stepper = CStepper(order, [inst.sources for inst in order], coupling == "jacobi", grid, timed)
    where = {}
    for inst, offset in zip(order, stepper.offsets):
        where.update({f"{inst.name}.{v}": offset + j for j, v in enumerate(reads[inst.name])})
        where.update({f"{inst.name}.{v}": offset + inst.n_out + j for j, v in enumerate(bools[inst.name])})
    columns = [where[col] for col in record]

    def assemble(rows: int) -> Trajectory:
        data = np.empty((rows, 1 + len(record)))
        data[:, 0] = grid[:rows]
        data[:, 1:] = stepper.rows[:rows, columns]
        return Trajectory(["time"] + record, data)

    steps, k, chunk = len(grid) - 1, 0, 16
    take = None
    if checkpoints is not None:
        k = checkpoints.restore(stepper)
        take = checkpoints.take_step
    loop_start = _time.perf_counter()
    while k < steps:
        end = min(steps, k + chunk, take if take is not None and take > k else steps)
        chunk_start = _time.perf_counter()
        k += stepper.run(k, end)
        if k < end:
            failure = stepper.failure
            inst, function = order[failure.component], stepper.failed_function()
            t, h = grid[k], grid[k + 1] - grid[k]
            detail = f"({t:.17g}, {h:.17g})" if function in ("fmi2DoStep", "fmi3DoStep") else ""
            stepper.report_termination(failure.component, inst)
            try:
                check_status(failure.status, inst.name, function, detail)
            except FmiCallError as e:
                raise _failed_step(e, t, lambda k=k: assemble(k + 1), inst) from None
        if k == take:
            checkpoints.take(k, stepper)
        if interrupt.pending:
            interrupt.deliver()
        if ticker:
            ticker.update(grid[k] - grid[0])
        # the next chunk is sized on this one's speed, growing at most fourfold
        elapsed = _time.perf_counter() - chunk_start
        chunk = max(1, min(4 * chunk, int(chunk * _C_CHUNK_SECONDS / max(elapsed, 1e-9))))
    if stats is not None:
        stats["loop_s"] = _time.perf_counter() - loop_start
        if timed:
            stats["call_s"] = {(order[i].name, f): sec for (i, f), sec in stepper.call_seconds().items()}
    stepper.final_row()
    return assemble(len(grid))


class HeldInterrupt:
    """Hold SIGINT while the steps run, for :meth:`deliver` to raise between steps.

    A SIGINT handled while an FMU's Python code runs in this process would raise KeyboardInterrupt inside the
    FMU, which pythonfmu turns into fmi2Error: the run would end as a failed step (or a divergence) instead
    of an interruption.  So the handler only notes it; :meth:`deliver` puts the previous handler back and
    raises the signal again, for it to act (KeyboardInterrupt by default).  Only the main thread can set a
    handler; elsewhere this does nothing (signals are handled in the main thread).
    """

    def __init__(self):
        self.pending = False
        self._previous = None

    def __enter__(self):
        # a handler installed from C cannot be put back from Python (getsignal gives None): left alone
        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is not None:
            self._previous = signal.signal(signal.SIGINT, self._note)
        return self

    def _note(self, signum, frame):
        self.pending = True

    def _restore(self):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def deliver(self):
        self._restore()
        self.pending = False
        signal.raise_signal(signal.SIGINT)

    def __exit__(self, exc_type, exc, tb):
        if self.pending:   # a Ctrl-C held until the end of the steps (or a failure) is still delivered
            self.deliver()
        self._restore()
        return False


class Progress:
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
