"""An FMI 2.0 and FMI 3.0 co-simulation master on fmpy's low-level API (``fmpy.fmi2.FMU2Slave``,
``fmpy.fmi3.FMU3Slave``).

The system is data (:mod:`.system`): components (instance name, FMU, parameter values) and connections
(``instance.output -> instance.input``).  The master knows nothing about the FMUs beyond their
modelDescription.xml: a user adds a component (a sensor-noise block, a second vehicle) by adding to the lists.

Algorithm:

* instantiate every component, set up the experiment, enter initialisation, apply the parameters, then
  exchange values along the connections (one pass per component, so values propagate along any acyclic
  chain: a controller sees the plant's initial outputs), and exit initialisation;
* communication points on a fixed step that also hits every event time (fault onsets and ends) exactly;
* Gauss-Seidel: in component order, set a component's inputs from the current outputs, step it, read its
  outputs; Jacobi: every component steps on the outputs of the previous communication point;
* per component and step one vectorised fmi2SetReal and one fmi2GetReal (plus fmi2GetBoolean where a
  Boolean is recorded), with value references resolved once and the value buffers allocated once.  Every
  status is checked by :func:`~.fmi2.check_status`.

The stepping loop runs in C by default (:mod:`.stepper`, ``native/stepper.c``: the same calls in the same
order on the same buffers, so the same bytes); ``master="python"`` runs it in Python, the reference.  Either
way a Ctrl-C (SIGINT) during the steps is held while the FMUs' own Python runs (which would otherwise turn it
into a failed fmi2DoStep) and raised as KeyboardInterrupt between steps (Python) or between chunks of steps
of about 0.1 s (C).

Recording, row k at t_k: a *sampled* component (all of its Real outputs have variability discrete, a
zero-order-hold block) is read after its doStep(t_k), giving the value it holds over [t_k, t_k+1); any other
component is read before its doStep(t_k), after its inputs are set.  At the final time sampled components
repeat their last values.

An FMI 3.0 FMU takes part like an FMI 2.0 one, through its fmi3SetFloat64, fmi3GetFloat64, fmi3GetBoolean
and fmi3DoStep (:class:`_Instance3`); it is instantiated without event mode and without early return, so it
steps on the same grid (which hits every fault onset and end) and gives the same values.
"""
from __future__ import annotations

import atexit
import ctypes
import shutil
import signal
import sys
import tempfile
import threading
import time as _time
from pathlib import Path
from typing import Sequence

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave

from .checkpoint import Checkpoint, CheckpointError, system_key
from .fmi2 import FMI2_DISCARD, FMI2_OK, FmiCallError, check_status
from .stepper import CStepper
from .system import Component, CosimError, StepFailed, System
from .timegrid import communication_points
from .trajectory import Trajectory

#: the stepping loops: in C (the default) or in Python (the reference)
MASTERS = ("c", "python")


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------
#: FMUs extracted by this process: (path, size, mtime) -> folder.  An FMU is extracted once per process, not
#: per run: a campaign's worker runs thousands of cases, and an instance freed in a folder is reused by the
#: FMU's shim for the next one instantiated from the same folder (fmi/native/fmu_shim.c)
_EXTRACTED: dict[tuple, str] = {}
_EXTRACT_ROOT: list[Path] = []


def _extracted(fmu: Path) -> str:
    st = fmu.stat()
    key = (str(fmu.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _EXTRACTED or not Path(_EXTRACTED[key], "modelDescription.xml").is_file():
        if not _EXTRACT_ROOT:
            _EXTRACT_ROOT.append(Path(tempfile.mkdtemp(prefix="supercav_fmus_")))
            atexit.register(shutil.rmtree, _EXTRACT_ROOT[0], True)
        _EXTRACTED[key] = extract(str(fmu), str(_EXTRACT_ROOT[0] / f"{len(_EXTRACTED)}_{fmu.stem}"))
    return _EXTRACTED[key]


class _Instance:
    """An instantiated component with its value references and buffers resolved once."""

    def __init__(self, comp: Component, messages: list, md):
        self.name = comp.name
        self.md = md
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = _extracted(Path(comp.fmu))
        self._instantiate(comp, messages)
        self.c = self.fmu.component
        self.dll = self.fmu.dll
        reals = [v for v in self.md.modelVariables if v.causality == "output" and v.type in self.REAL_TYPES]
        self.sampled = bool(reals) and all(v.variability == "discrete" for v in reals)
        self.parameters = comp.parameters

    #: the FMI functions of the stepping loop (set and get the Reals, get the Booleans, step), in that order
    STEP_FUNCTIONS = ("fmi2SetReal", "fmi2GetReal", "fmi2GetBoolean", "fmi2DoStep")
    #: the modelDescription's names of a Real variable's type
    REAL_TYPES = ("Real",)

    def _instantiate(self, comp: Component, messages: list) -> None:
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=comp.name)

        def log(env, instance, status, category, message):
            self._logged(messages, instance.decode(), status, message)

        self._logger = fmi2CallbackLoggerTYPE(log)
        cb = fmi2CallbackFunctions()
        cb.logger, cb.allocateMemory, cb.freeMemory = (self._logger, defaultCallbacks.allocateMemory,
                                                       defaultCallbacks.freeMemory)
        self._callbacks = cb
        try:
            self.fmu.instantiate(callbacks=cb)
        except Exception as e:  # noqa: BLE001 - fmpy raises a bare Exception when fmi2Instantiate returns NULL
            raise CosimError(f"{comp.name}: fmi2Instantiate failed: {e}") from None
        self._ask_for_discard_messages()

    #: the log category of the messages that say why a step was discarded (fmi/slave.py LOG_CATEGORIES)
    DISCARD_CATEGORY = "logStatusDiscard"
    #: the message an FMU logged with status discard, last (why it cannot go on), or None
    discard_message: str | None = None

    def _logged(self, messages: list, name: str, status: int, message: bytes) -> None:
        """A message the FMU logged: kept in ``messages`` from status discard up, and a discard's text, why it
        cannot go on, as :attr:`discard_message`."""
        if status >= FMI2_DISCARD:
            text = message.decode()
            messages.append(f"{name}: {text}")
            if status == FMI2_DISCARD:
                self.discard_message = text

    def _ask_for_discard_messages(self) -> None:
        """Debug logging on for :data:`DISCARD_CATEGORY` when the FMU declares it: FMI 2.0 and 3.0 log a discard
        only in debug mode."""
        if any(c.name == self.DISCARD_CATEGORY for c in self.md.logCategories):
            self.fmu.setDebugLogging(True, [self.DISCARD_CATEGORY])

    def terminated_at(self) -> float | None:
        """After a step returned fmi2Discard: the time the FMU stopped at when it asks to terminate the simulation
        (fmi2GetBooleanStatus(fmi2Terminated), fmi2GetRealStatus(fmi2LastSuccessfulTime)); None when it does not
        or cannot say."""
        terminated, last = ctypes.c_int(0), ctypes.c_double(0.0)
        if (self.dll.fmi2GetBooleanStatus(self.c, _FMI2_TERMINATED, ctypes.byref(terminated)) != FMI2_OK
                or not terminated.value):
            return None
        if self.dll.fmi2GetRealStatus(self.c, _FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(last)) != FMI2_OK:
            return None
        return last.value

    def enter_initialization(self, start: float, stop: float) -> None:
        self.call("fmi2SetupExperiment", 0, 0.0, start, 1, stop)
        self.call("fmi2EnterInitializationMode")

    def exit_initialization(self) -> None:
        self.call("fmi2ExitInitializationMode")

    def release(self) -> None:
        """Terminate (its status not checked: an FMU in an error state may refuse) and free the instance."""
        self.dll.fmi2Terminate(self.c)
        self.fmu.freeInstance()   # fmi2FreeInstance, then the shared library is unloaded

    def state_bytes(self) -> bytes:
        """The instance's serialized FMU state."""
        state = self.fmu.getFMUstate()
        data = bytes(self.fmu.serializeFMUstate(state))
        self.fmu.freeFMUstate(state)
        return data

    def restore_state(self, data: bytes) -> None:
        """Take the serialized FMU state ``data``; fmpy raises on a status worse than a warning."""
        state = self.fmu.deSerializeFMUstate(data)
        self.fmu.setFMUstate(state)
        self.fmu.freeFMUstate(state)

    def call(self, function: str, *args) -> int:
        """Call the FMI function ``function`` of this instance; its status is checked."""
        status = getattr(self.dll, function)(self.c, *args)
        check_status(status, self.name, function)
        return status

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
            function, ctype, convert = self.SETTERS.get(v.type, self.SETTERS["String"])
            vr, buf = (ctypes.c_uint * 1)(v.valueReference), (ctype * 1)(convert(value))
            status = getattr(self.dll, function)(self.c, vr, 1, buf, *self._value_count(1))
            check_status(status, self.name, function, f" of {name} = {value!r}")

    #: the setter of a parameter by its type: (FMI function, ctypes type, conversion)
    SETTERS = {"Real": ("fmi2SetReal", ctypes.c_double, float), "Integer": ("fmi2SetInteger", ctypes.c_int, int),
               "Enumeration": ("fmi2SetInteger", ctypes.c_int, int), "Boolean": ("fmi2SetBoolean", ctypes.c_int, bool),
               "String": ("fmi2SetString", ctypes.c_char_p, lambda v: str(v).encode())}

    @staticmethod
    def _value_count(n: int) -> tuple:
        """The arguments after the values of a get or set: none in FMI 2.0 (FMI 3.0: nValues)."""
        return ()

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
        # the per-step calls go to the shared library's functions themselves, without fmpy's Python wrapper and
        # without ctypes' argument conversion (half the cost of a call): every argument is passed as a ctypes
        # object of exactly the C type, and the status is checked here
        self._set, self._get, self._get_bool, self._step = (
            _raw_function(getattr(f.dll, name)) for name in self.STEP_FUNCTIONS)
        self.c_arg = ctypes.c_void_p(self.c)
        self.n_in_arg, self.n_out_arg, self.n_bool_arg, self.n_ff_arg = (
            ctypes.c_size_t(n) for n in (self.n_in, self.n_out, self.n_bool, self.n_ff))
        # what follows the values in each call (FMI 3.0's nValues; nothing in FMI 2.0)
        self._in_counts, self._out_counts, self._bool_counts, self._ff_counts = (
            self._value_count(n) for n in (self.n_in, self.n_out, self.n_bool, self.n_ff))

    def pull(self) -> None:
        """Copy the connected outputs (as last read) into the input buffer."""
        in_val = self.in_val
        for out_val, si, ti in self.sources:
            in_val[ti] = out_val[si]

    def set_inputs(self) -> None:
        if self.n_in:
            status = self._set(self.c_arg, self.in_vr, self.n_in_arg, self.in_val, *self._in_counts)
            if status != FMI2_OK:
                check_status(status, self.name, self.STEP_FUNCTIONS[0])

    def read_outputs(self) -> None:
        if self.n_out:
            status = self._get(self.c_arg, self.out_vr, self.n_out_arg, self.out_val, *self._out_counts)
            if status != FMI2_OK:
                check_status(status, self.name, self.STEP_FUNCTIONS[1])
        if self.n_bool:
            self._read_booleans()

    def _read_booleans(self) -> None:
        status = self._get_bool(self.c_arg, self.bool_vr, self.n_bool_arg, self.bool_val)
        if status != FMI2_OK:
            check_status(status, self.name, self.STEP_FUNCTIONS[2])

    def record_latest(self) -> None:
        """Record the values last read (of a continuous component: after its previous step)."""
        ctypes.memmove(self.rec_val, self.out_val, ctypes.sizeof(self.out_val))
        ctypes.memmove(self.rec_bool, self.bool_val, ctypes.sizeof(self.bool_val))

    def keep_for_record(self) -> None:
        """Record the values at the start of the step (call after the inputs are set, before doStep)."""
        self.record_latest()
        if self.n_ff:
            status = self._get(self.c_arg, self.ff_vr, self.n_ff_arg, self.ff_val, *self._ff_counts)
            if status != FMI2_OK:
                check_status(status, self.name, self.STEP_FUNCTIONS[1])
            rec, val = self.rec_val, self.ff_val
            for j, i in enumerate(self.ff_pos):
                rec[i] = val[j]

    def calls_per_step(self) -> int:
        """FMI calls this component takes in one step of the loop: set, get (Real, Boolean), the re-read of
        feedthrough outputs, doStep."""
        return (self.n_in > 0) + (self.n_out > 0) + (self.n_bool > 0) + (self.n_ff > 0) + 1

    def do_step(self, t: ctypes.c_double, h: ctypes.c_double) -> None:
        status = self._step(self.c_arg, t, h, _FMI2_TRUE)
        if status != FMI2_OK:
            check_status(status, self.name, "fmi2DoStep", f"({t.value:.17g}, {h.value:.17g})")


_FMI2_TRUE = ctypes.c_int(1)
#: fmi2StatusKind's fmi2LastSuccessfulTime and fmi2Terminated
_FMI2_LAST_SUCCESSFUL_TIME, _FMI2_TERMINATED = 2, 3


class _Instance3(_Instance):
    """An FMI 3.0 co-simulation component: the calls of :class:`_Instance` through FMI 3.0's functions (with
    their counts of values).  Its Booleans are read into a buffer of C bools and copied into the same int buffers
    as FMI 2.0's; its step has FMI 3.0's results."""

    STEP_FUNCTIONS = ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3GetBoolean", "fmi3DoStep")
    REAL_TYPES = ("Float64",)
    SETTERS = {"Float64": ("fmi3SetFloat64", ctypes.c_double, float),
               "Int32": ("fmi3SetInt32", ctypes.c_int32, int), "Boolean": ("fmi3SetBoolean", ctypes.c_bool, bool),
               "String": ("fmi3SetString", ctypes.c_char_p, lambda v: str(v).encode())}

    @staticmethod
    def _value_count(n: int) -> tuple:
        return (ctypes.c_size_t(n),)

    def _instantiate(self, comp: Component, messages: list) -> None:
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=comp.name)

        def log(env, status, category, message):
            self._logged(messages, comp.name, status, message)  # fmi3Status: FMI 2.0's codes

        try:
            self.fmu.instantiate(visible=False, loggingOn=False, eventModeUsed=False, earlyReturnAllowed=False,
                                 logMessage=log)
        except Exception as e:  # noqa: BLE001 - fmpy raises a bare Exception when the instantiation returns NULL
            raise CosimError(f"{comp.name}: fmi3InstantiateCoSimulation failed: {e}") from None
        self._ask_for_discard_messages()

    def terminated_at(self) -> float | None:
        """After a step returned fmi3Discard: lastSuccessfulTime when that step set terminateSimulation, else
        None."""
        return self.last_time.value if self.step_flags[1] else None

    def enter_initialization(self, start: float, stop: float) -> None:
        self.call("fmi3EnterInitializationMode", False, 0.0, start, True, stop)

    def exit_initialization(self) -> None:
        self.call("fmi3ExitInitializationMode")

    def release(self) -> None:
        self.dll.fmi3Terminate(self.c)
        self.fmu.freeInstance()

    def state_bytes(self) -> bytes:
        state = self.fmu.getFMUState()
        data = bytes(self.fmu.serializeFMUState(state))
        self.fmu.freeFMUState(state)
        return data

    def restore_state(self, data: bytes) -> None:
        state = self.fmu.deserializeFMUState(data)
        self.fmu.setFMUState(state)
        self.fmu.freeFMUState(state)

    def prepare_io(self, inputs: list[str], outputs: list[str], booleans: list[str]) -> None:
        super().prepare_io(inputs, outputs, booleans)
        self.bool_bytes = (ctypes.c_bool * max(1, self.n_bool))()
        self.step_flags = (ctypes.c_bool * 3)()   # eventHandlingNeeded, terminateSimulation, earlyReturn
        self.last_time = ctypes.c_double()

    def _read_booleans(self) -> None:
        status = self._get_bool(self.c_arg, self.bool_vr, self.n_bool_arg, self.bool_bytes, *self._bool_counts)
        if status != FMI2_OK:
            check_status(status, self.name, self.STEP_FUNCTIONS[2])
        for j in range(self.n_bool):
            self.bool_val[j] = self.bool_bytes[j]

    def do_step(self, t: ctypes.c_double, h: ctypes.c_double) -> None:
        flags = self.step_flags
        status = self._step(self.c_arg, t, h, _FMI3_TRUE, ctypes.byref(flags, 0), ctypes.byref(flags, 1),
                            ctypes.byref(flags, 2), ctypes.byref(self.last_time))
        if status != FMI2_OK:
            check_status(status, self.name, "fmi3DoStep", f"({t.value:.17g}, {h.value:.17g})")


_FMI3_TRUE = ctypes.c_bool(True)


def _instance(comp: Component, messages: list) -> _Instance:
    """The instance of ``comp``, of the class for its FMU's FMI version (its modelDescription's)."""
    if not Path(comp.fmu).is_file():
        raise CosimError(f"{comp.name}: no such FMU {comp.fmu}")
    md = read_model_description(str(comp.fmu))
    return (_Instance3 if md.fmiVersion.startswith("3") else _Instance)(comp, messages, md)


def _raw_function(function):
    """The C function behind a ctypes function, callable without argument conversion (int status)."""
    return ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(function, ctypes.c_void_p).value)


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
        ``time`` and the recorded columns, one row per communication point (row layout: the module docstring).

    Raises
    ------
    StepFailed
        A component's fmi2DoStep returned fmi2Discard or worse: it carries the rows recorded up to that
        communication point and every message the FMUs logged.
    CosimError
        Bad wiring (an unknown component or variable, duplicate names), a missing FMU, or another FMI call that
        returned fmi2Discard or worse (:class:`~.fmi2.FmiCallError`, with the FMUs' last logged messages).
    """
    _check_run_options(system, coupling, master, checkpoint_at is not None or resume is not None)
    grid = communication_points(start, stop, step, events)
    messages: list[str] = []
    insts: dict[str, _Instance] = {}
    try:
        _load_instances(system, messages, insts)
        if record is None:
            record = [f"{n}.{v.name}" for n, i in insts.items() for v in i.md.modelVariables
                      if v.causality == "output"]
        checkpoints = None
        if checkpoint_at is not None or resume is not None:
            checkpoints = _Checkpoints([insts[c.name] for c in system.components], system, grid, coupling,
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
    if coupling not in ("gauss-seidel", "jacobi"):
        raise CosimError(f"unknown coupling {coupling!r}")
    if master not in MASTERS:
        raise CosimError(f"unknown master {master!r} (expected one of {MASTERS})")
    if checkpoints and master != "c":
        raise CosimError("checkpoints are taken and resumed by the C master (master 'c')")
    names = [c.name for c in system.components]
    if len(set(names)) != len(names):
        raise CosimError(f"duplicate component names in {names}")


def _load_instances(system: System, messages: list[str], insts: dict[str, _Instance]) -> None:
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


def _run(insts: dict[str, _Instance], system: System, grid: list[float], coupling: str, record: list[str],
         progress: bool, stats: dict | None, master: str, checkpoints: "_Checkpoints | None" = None) -> Trajectory:
    order = [insts[c.name] for c in system.components]
    reads, bools = _wire(insts, system, record)
    _initialise(order, grid)
    ticker = _Progress(grid[-1] - grid[0]) if progress else None
    if stats is not None:
        stats["steps"] = len(grid) - 1
        stats["fmi_calls_per_step"] = sum(i.calls_per_step() for i in order)
    with _HeldInterrupt() as interrupt:
        if master == "c":
            return _step_in_c(order, grid, coupling, record, reads, bools, ticker, interrupt, stats, checkpoints)
        return _step_in_python(order, grid, coupling, record, reads, bools, ticker, interrupt, stats)


def _wire(insts: dict[str, _Instance], system: System, record: list[str]) -> tuple[dict, dict]:
    """Resolve what each component reads (connections and recorded columns: Reals, Booleans) and writes
    (connections), prepare its buffers, and give it its sources; returns (reads, bools) by instance name."""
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
    for inst in insts.values():
        inst.sources = [(src.out_val, si, ti) for src, si, target, ti in plan if target is inst]
    return reads, bools


def _initialise(order: list[_Instance], grid: list[float]) -> None:
    """Set up, initialise with the parameters, and exchange values so that every input sees its source's
    initial output (one pass per component: along any acyclic chain)."""
    for inst in order:
        inst.enter_initialization(grid[0], grid[-1])
        inst.apply_parameters()
    for _ in range(len(order)):
        for inst in order:
            inst.read_outputs()
        for inst in order:
            inst.pull()
            inst.set_inputs()
    for inst in order:
        inst.exit_initialization()
        inst.read_outputs()


class _Recorder:
    """The Python loop's recording: each step appends every recording buffer to a bytearray (the cheapest copy
    from Python, and 8 bytes a value); the columns are picked out of them once at the end."""

    def __init__(self, order, grid, record, reads, bools):
        self.grid, self.record = grid, record
        self.recorders = []   # (history bytearray, buffer as bytes, dtype, buffer positions, column positions)
        for inst in order:
            for buf, dtype, names_ in ((inst.rec_val, np.float64, reads[inst.name]),
                                       (inst.rec_bool, np.int32, bools[inst.name])):
                pairs = [(names_.index(col.split(".", 1)[1]), j) for j, col in enumerate(record)
                         if col.split(".", 1)[0] == inst.name and col.split(".", 1)[1] in names_]
                if pairs:
                    self.recorders.append((bytearray(), memoryview(buf).cast("B"), dtype, [p[0] for p in pairs],
                                           [p[1] for p in pairs]))
        self.appends = [(history.extend, view) for history, view, *_ in self.recorders]

    def store_row(self) -> None:
        for extend, view in self.appends:
            extend(view)

    def assemble(self, rows: int) -> Trajectory:
        """The first ``rows`` recorded rows as a table."""
        data = np.empty((rows, 1 + len(self.record)))
        data[:, 0] = self.grid[:rows]
        for history, view, dtype, buf_pos, col_pos in self.recorders:
            table = np.frombuffer(history, dtype=dtype, count=rows * (view.nbytes // np.dtype(dtype).itemsize))
            table = table.reshape(rows, -1)
            data[:, [1 + j for j in col_pos]] = table[:, buf_pos]
        return Trajectory(["time"] + self.record, data)


def _step_in_python(order, grid, coupling, record, reads, bools, ticker, interrupt, stats) -> Trajectory:
    """The stepping loop of :func:`_run` in Python (``master="python"``, the reference)."""
    recorder = _Recorder(order, grid, record, reads, bools)
    store_row, assemble = recorder.store_row, recorder.assemble
    continuous = [i for i in order if not i.sampled]
    if coupling == "gauss-seidel":
        def step_fn(t, h):
            _gauss_seidel_step(order, t, h)
    else:
        def step_fn(t, h):
            _jacobi_step(order, continuous, t, h)
    loop_start = _time.perf_counter()
    for k in range(len(grid) - 1):
        t = grid[k]
        h = grid[k + 1] - t
        try:
            step_fn(ctypes.c_double(t), ctypes.c_double(h))
        except FmiCallError as e:
            def rows_to_k(k=k):
                store_row()
                return assemble(k + 1)
            raise _failed_step(e, t, rows_to_k, next(i for i in order if i.name == e.instance)) from None
        except Exception as e:
            raise CosimError(f"step at t = {t:g} failed: {e}") from None
        store_row()
        if interrupt.pending:
            interrupt.deliver()
        if ticker:
            ticker.update(t + h - grid[0])
    if stats is not None:
        stats["loop_s"] = _time.perf_counter() - loop_start
    for inst in continuous:  # the final row: the values after the last step, with the inputs of that step
        inst.record_latest()
    store_row()
    return assemble(len(grid))


def _failed_step(e: FmiCallError, t: float, rows, inst: "_Instance") -> CosimError:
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


class _Checkpoints:
    """Checkpoints of one run (:mod:`.checkpoint`): the one to take, at grid point :attr:`take_step`, handed
    to ``deliver``; the one to resume from, checked against this system when the run is set up."""

    def __init__(self, order, system, grid, coupling, record, take_at, deliver, resume):
        self.order, self.grid, self.deliver, self.resume = order, grid, deliver, resume
        params = {c.name: dict(c.parameters) for c in system.components}
        self.key = system_key([(i.name, i.md.coSimulation.modelIdentifier, params[i.name]) for i in order],
                              [str(c) for c in system.connections], grid, coupling, record)
        self.guids = {i.name: i.md.guid for i in order}
        self.take_step = None
        if take_at is not None:
            if not grid[0] < take_at <= grid[-1]:
                raise CheckpointError(f"checkpoint time {take_at!r} is not within ({grid[0]!r}, {grid[-1]!r}]")
            self.take_step = next(k for k, t in enumerate(grid) if t >= take_at)
        if resume is not None:
            resume.check(self.key, self.guids, grid)

    def restore(self, stepper) -> int:
        """Put the resumed checkpoint's FMU states, output buffers and rows in place; the step to go on from
        (0 without one)."""
        r = self.resume
        if r is None:
            return 0
        if r.rows.shape != (r.step, stepper.row_width):
            raise CheckpointError(f"its rows are {r.rows.shape}, not {(r.step, stepper.row_width)}")
        for inst in self.order:
            out, flags = r.outputs[inst.name], r.booleans[inst.name]
            if out.shape != (inst.n_out,) or flags.shape != (inst.n_bool,):
                raise CheckpointError(f"its buffers of {inst.name} have another size")
            try:
                inst.restore_state(r.states[inst.name])
            except Exception as e:  # noqa: BLE001 - fmpy raises a bare Exception on a status worse than a warning
                raise CheckpointError(f"{inst.name} refused its state: {e}") from None
            ctypes.memmove(inst.out_val, out.ctypes.data, 8 * inst.n_out)
            ctypes.memmove(inst.bool_val, flags.ctypes.data, 4 * inst.n_bool)
        stepper.rows[:r.step] = r.rows
        return r.step

    def take(self, k: int, stepper) -> None:
        states = {}
        for inst in self.order:
            states[inst.name] = inst.state_bytes()
        self.deliver(Checkpoint(
            self.key, self.guids, k, self.grid[k], stepper.rows[:k].copy(),
            {i.name: np.ctypeslib.as_array(i.out_val)[:i.n_out].copy() for i in self.order},
            {i.name: np.ctypeslib.as_array(i.bool_val)[:i.n_bool].astype(np.int32) for i in self.order}, states))


class _HeldInterrupt:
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


def _gauss_seidel_step(order, t, h):
    # in order: inputs from the latest outputs, then the step.  A continuous component is read before its
    # step (its value at t, feedthrough included) for the record, and after it for the components downstream;
    # a sampled one is read after its step (the value it holds from t).
    for inst in order:
        inst.pull()
        inst.set_inputs()
        if not inst.sampled:
            inst.keep_for_record()
        inst.do_step(t, h)
        inst.read_outputs()


def _jacobi_step(order, continuous, t, h):
    # every component on the outputs of the previous communication point
    for inst in order:
        inst.pull()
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
