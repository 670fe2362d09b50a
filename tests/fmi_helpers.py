"""Low-level FMU access for the tests: an fmpy FMU2Slave (FMU3Slave) with a logger that records messages."""
from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave

from supercav_cosim.cosim.status import FMI2_ERROR
from supercav_cosim.loop.description import LOOP
from supercav_cosim.loop.foreign import REFERENCE

#: the loop's FMUs, model identifier -> block, in stepping order (supercav_cosim/loop/description.py), and the
#: reference block a foreign controller's loop has first (loop/foreign.py): every per-FMU test runs over these, so a
#: block added to the loop is tested without editing a list
BLOCKS = {c.model: c.block for c in LOOP.components} | {REFERENCE.model: REFERENCE.block}
MODELS = list(BLOCKS)
#: the FMI versions the FMUs are built for (conftest.py ``fmus_of``), which a test of FMU behaviour runs over
FMI_VERSIONS = (2, 3)
FMI3_OK, FMI3_WARNING, FMI3_DISCARD, FMI3_ERROR, FMI3_FATAL = range(5)


class _Adapter:
    """What a test of either FMI version calls the same way: the FMU's own function, the errors logged, a step, the
    FMU state, free.  Each version's class names fmpy's FMU-state methods (:attr:`STATE_CALLS`)."""

    #: fmpy's get, set, free, serialize and deserialize of an FMU state
    STATE_CALLS: tuple[str, str, str, str, str]

    def raw(self, function, *args):
        """The FMU's own function, its status returned (fmpy's wrappers raise)."""
        return getattr(self.fmu.dll, function)(self.fmu.component, *args)

    def errors(self):
        return [m for s, _, m in self.log if s >= FMI2_ERROR]   # fmi3Error has fmi2Error's code

    def do_step(self, t, h):
        self.fmu.doStep(t, h)

    def get_state(self):
        return getattr(self.fmu, self.STATE_CALLS[0])()

    def set_state(self, state):
        getattr(self.fmu, self.STATE_CALLS[1])(state)

    def free_state(self, state):
        getattr(self.fmu, self.STATE_CALLS[2])(state)

    def serialize(self, state) -> bytes:
        return bytes(getattr(self.fmu, self.STATE_CALLS[3])(state))

    def deserialize(self, data: bytes):
        return getattr(self.fmu, self.STATE_CALLS[4])(data)

    def free(self):
        self.fmu.freeInstance()
        if self.own_dir:
            shutil.rmtree(self.dir, ignore_errors=True)


class Instance(_Adapter):
    """One instance of an FMU; ``log`` collects (status, category, message) of every logger call."""

    STATE_CALLS = ("getFMUstate", "setFMUstate", "freeFMUstate", "serializeFMUstate", "deSerializeFMUstate")

    def __init__(self, path, name="instance", unzip_dir=None, logging_on=False):
        self.md = read_model_description(str(path))
        self.own_dir = unzip_dir is None
        self.dir = unzip_dir or extract(str(path), tempfile.mkdtemp(prefix="fmu_"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)

        def record(env, instance, status, category, message):
            self.log.append((status, category.decode(), message.decode()))

        self._logger = fmi2CallbackLoggerTYPE(record)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def set(self, **values):
        for name, v in values.items():
            name = name.replace("__", ".")
            if isinstance(v, bool):
                self.fmu.setBoolean([self.vr[name]], [v])
            elif isinstance(v, int):
                self.fmu.setInteger([self.vr[name]], [v])
            else:
                self.fmu.setReal([self.vr[name]], [float(v)])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def enter_initialization(self, start=0.0):
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()

    def exit_initialization(self):
        self.fmu.exitInitializationMode()

    def initialize(self, start=0.0, **params):
        self.enter_initialization(start)
        self.set(**params)
        self.exit_initialization()



class Instance3(_Adapter):
    """One instance of an FMI 3.0 FMU through FMPy's FMU3Slave; ``log`` collects (status, category, message)."""

    STATE_CALLS = ("getFMUState", "setFMUState", "freeFMUState", "serializeFMUState", "deserializeFMUState")

    def __init__(self, path, name="instance", event_mode=False, early_return=False, unzip_dir=None):
        self.md = read_model_description(str(path))
        self.own_dir = unzip_dir is None
        self.dir = unzip_dir or extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)

        def record(env, status, category, message):
            self.log.append((status, category.decode(), message.decode()))

        self.fmu.instantiate(eventModeUsed=event_mode, earlyReturnAllowed=early_return, logMessage=record)
        self.c = self.fmu.component

    def set(self, **values):
        for name, v in values.items():
            vr = [self.vr[name.replace("__", ".")]]
            if isinstance(v, bool):
                self.fmu.setBoolean(vr, [v])
            elif isinstance(v, int):
                self.fmu.setInt32(vr, [v])
            else:
                self.fmu.setFloat64(vr, [float(v)])

    def enter_initialization(self, start=0.0):
        self.fmu.enterInitializationMode(startTime=start)

    def exit_initialization(self):
        self.fmu.exitInitializationMode()

    def initialize(self, **params):
        self.enter_initialization()
        self.set(**params)
        self.exit_initialization()

    def get(self, *names):
        return self.fmu.getFloat64([self.vr[n] for n in names])

    def get_status(self, name):
        """(status, value) of the Float64 ``name``."""
        v = (ctypes.c_double * 1)()
        return self.raw("fmi3GetFloat64", (ctypes.c_uint * 1)(self.vr[name]), ctypes.c_size_t(1), v,
                        ctypes.c_size_t(1)), v[0]

    def step(self, t, h):
        """fmi3DoStep: (status, eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime)."""
        flags, last = [ctypes.c_bool() for _ in range(3)], ctypes.c_double()
        status = self.raw("fmi3DoStep", ctypes.c_double(t), ctypes.c_double(h), ctypes.c_bool(True),
                          *map(ctypes.byref, flags), ctypes.byref(last))
        return (status, *(f.value for f in flags), last.value)


#: each FMI version's instance, and the modelDescription's name of a Real variable's type
INSTANCE = {2: Instance, 3: Instance3}
REAL = {2: "Real", 3: "Float64"}


#: the C hosts' sources (tests/c_host/)
C_HOSTS = Path(__file__).resolve().parent / "c_host"


def build_c_host(dest: Path, source: str = "fmu_host.c", flags: tuple[str, ...] = (),
                 libs: tuple[str, ...] = ("-ldl", "-lm")) -> Path:
    """A C host of tests/c_host/ compiled into the folder ``dest`` against FMPy's FMI headers (one set of
    flags, -O1 -Wall, plus ``flags``: the sanitizers' build adds theirs)."""
    import fmpy
    exe = dest / Path(source).stem
    subprocess.run(["gcc", "-O1", "-Wall", *flags, f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    str(C_HOSTS / source), "-o", str(exe), *libs], check=True)
    return exe
