"""An FMI 2.0 co-simulation component as the master sees it (:class:`Fmi2Instance`, on fmpy's ``FMU2Slave``):
instantiated once per run from an FMU extracted once per process, its per-step calls made straight to the FMU's
C functions with buffers allocated once, every status checked in one place (:mod:`.status`).  The FMI 3.0
component (:mod:`.fmi3_instance`) is the same with FMI 3.0's functions."""
from __future__ import annotations

import atexit
import ctypes
import os
import shutil
import tempfile
from pathlib import Path

from fmpy import extract
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from .observer import read_after_step
from .status import FMI2_DISCARD, FMI2_OK, check_status
from .system import Component, CosimError

#: FMUs extracted by this process: (path, size, mtime) -> folder.  An FMU is extracted once per process, not
#: per run: a campaign's worker runs thousands of cases, and an instance freed in a folder is reused by the
#: FMU's shim for the next one instantiated from the same folder (fmi/native/shim_instances.c)
_EXTRACTED: dict[tuple, str] = {}
#: process id -> the folder it extracts into: a process forked from one that extracted (a campaign's pool worker)
#: inherits its memory, and must not unzip into the parent's folder under the parent's count, where a sibling
#: unzips too (it overwrote a shared library another worker had loaded: SIGBUS)
_EXTRACT_ROOTS: dict[int, Path] = {}


def _remove_root(pid: int) -> None:
    if os.getpid() == pid:   # not a forked child's inherited handler
        shutil.rmtree(_EXTRACT_ROOTS[pid], ignore_errors=True)


def extracted(fmu: Path) -> str:
    st = fmu.stat()
    key = (str(fmu.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _EXTRACTED or not Path(_EXTRACTED[key], "modelDescription.xml").is_file():
        pid = os.getpid()
        if pid not in _EXTRACT_ROOTS:
            _EXTRACT_ROOTS[pid] = Path(tempfile.mkdtemp(prefix="supercav_fmus_"))
            atexit.register(_remove_root, pid)
        _EXTRACTED[key] = extract(str(fmu), str(_EXTRACT_ROOTS[pid] / f"{len(_EXTRACTED)}_{fmu.stem}"))
    return _EXTRACTED[key]


class Fmi2Instance:
    """An FMI 2.0 co-simulation component, instantiated, with its value references and buffers resolved once: the
    FMI calls of the algorithm (:mod:`.algorithm`), each status checked (:func:`~.status.check_status`)."""

    def __init__(self, comp: Component, messages: list, md):
        self.name = comp.name
        self.md = md
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.dir = extracted(Path(comp.fmu))
        self._instantiate(comp, messages)
        self.c = self.fmu.component
        self.dll = self.fmu.dll
        reals = [v for v in self.md.modelVariables if v.causality == "output" and v.type in self.REAL_TYPES]
        self.sampled = bool(reals) and all(v.variability == "discrete" for v in reals)
        self.read_after_step = read_after_step(self.sampled)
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

    #: the log category of the messages that say why a step was discarded (the project's FMUs declare it:
    #: fmi/slave.py LOG_CATEGORIES)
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
        #: the bytes of what a row records and of the values last read, Reals then Booleans (C ints): what the
        #: observer copies (observer.py)
        self.row_views = (_bytes_of(self.rec_val, self.n_out), _bytes_of(self.rec_bool, self.n_bool))
        self.latest_views = (_bytes_of(self.out_val, self.n_out), _bytes_of(self.bool_val, self.n_bool))
        # the per-step calls go to the shared library's functions themselves, without fmpy's Python wrapper and
        # without ctypes' argument conversion (half the cost of a call): every argument is passed as a ctypes
        # object of exactly the C type, and the status is checked here
        self._set, self._get, self._get_bool, self._step = (
            raw_function(getattr(f.dll, name)) for name in self.STEP_FUNCTIONS)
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


def _bytes_of(buffer, n: int) -> memoryview:
    """The first ``n`` values of a ctypes array, as bytes (its buffers have room for at least one value)."""
    return memoryview(buffer).cast("B")[:n * ctypes.sizeof(buffer._type_)]


def raw_function(function):
    """The C function behind a ctypes function, callable without argument conversion (int status)."""
    return ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(function, ctypes.c_void_p).value)
