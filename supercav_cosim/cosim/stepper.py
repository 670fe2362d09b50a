"""The master's stepping loop in C (``native/stepper.c``): compiled once with gcc, cached, called through ctypes.

:func:`compiled_stepper` returns the loaded library, compiling ``stepper.c`` first when no cached build of
this exact source is there.  The cache is ``$SUPERCAV_COSIM_CACHE``, else ``$XDG_CACHE_HOME/supercav-cosim``,
else ``~/.cache/supercav-cosim``; where that cannot be written (a read-only home), a folder of this user's
own in the temporary directory (created 0700, and used only if it is this user's and no one else can write
it).  A build goes to a temporary file renamed into place, so processes that compile at once (a campaign's
workers) never load a half-written library.  :class:`CStepper` lays a system's
instances out as the C structures and runs steps.

The library calls no Python and takes no lock: it is loaded with :class:`ctypes.CDLL`, which releases the
interpreter lock around each call, and each FMU function takes it when it runs Python (fmi/native/shim_python.c).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .system import CosimError

SOURCE = Path(__file__).with_name("native") / "stepper.c"
CFLAGS = ("-shared", "-fPIC", "-O2", "-Wall", "-Werror")

_LIBRARY: list[ctypes.CDLL] = []


def cache_dir() -> Path:
    """Where compiled steppers are kept (the module docstring)."""
    if os.environ.get("SUPERCAV_COSIM_CACHE"):
        return Path(os.environ["SUPERCAV_COSIM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "supercav-cosim"


def _private_temporary_folder() -> Path | None:
    """``<tmp>/supercav-cosim-<uid>``, created 0700; None unless it is this user's and only this user's to write
    (a library loaded from a folder others can write could be anyone's)."""
    folder = Path(tempfile.gettempdir()) / f"supercav-cosim-{os.getuid()}"
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        st = folder.lstat()
    except OSError:
        return None
    if not folder.is_dir() or folder.is_symlink() or st.st_uid != os.getuid() or st.st_mode & 0o022:
        return None
    return folder


def _writable(folder: Path) -> str | None:
    """A new temporary file in ``folder`` (created if missing), or None where that cannot be done."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(prefix=".stepper-", suffix=".so", dir=folder)
    except OSError:
        return None
    os.close(fd)
    return partial


def compiled_stepper() -> ctypes.CDLL:
    """The C stepping loop, compiled on first use and then loaded from the cache; raises :class:`CosimError`
    when it cannot be compiled (no gcc, or no writable cache folder)."""
    if _LIBRARY:
        return _LIBRARY[0]
    source = SOURCE.read_bytes()
    digest = hashlib.sha256(source + " ".join(CFLAGS).encode() + platform.machine().encode()).hexdigest()[:16]
    name = f"stepper-{digest}.so"
    folders = [cache_dir()]
    if not os.environ.get("SUPERCAV_COSIM_CACHE"):
        folders.append(_private_temporary_folder())
    folders = [f for f in folders if f is not None]
    library = next((f / name for f in folders if (f / name).is_file()), None)
    if library is None:
        partial, folder = None, None
        for folder in folders:
            partial = _writable(folder)
            if partial:
                break
        if partial is None:
            raise CosimError(f"the C master cannot write its compiled loop to {' or '.join(map(str, folders))} "
                             "(set SUPERCAV_COSIM_CACHE, or use --master python)")
        library = folder / name
        try:
            subprocess.run(["gcc", *CFLAGS, str(SOURCE), "-o", partial], check=True, capture_output=True, text=True)
            os.replace(partial, library)
        except FileNotFoundError:
            raise CosimError(f"gcc not found: the C master compiles {SOURCE.name} with it (install gcc, or use "
                             "--master python)") from None
        except subprocess.CalledProcessError as e:
            raise CosimError(f"compiling {SOURCE} failed: {' '.join(e.stderr.split())}") from None
        finally:
            if os.path.exists(partial):
                os.unlink(partial)
    try:
        lib = ctypes.CDLL(str(library))
    except OSError as e:
        raise CosimError(f"the C master's compiled loop {library} does not load ({e}); delete it to have it "
                         "compiled again") from None
    lib.stepper_run.restype = ctypes.c_size_t
    lib.stepper_run.argtypes = (ctypes.POINTER(_Component), ctypes.c_size_t, ctypes.c_int, ctypes.c_void_p,
                                ctypes.c_size_t, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t,
                                ctypes.POINTER(_Failure))
    lib.stepper_final_row.restype = None
    lib.stepper_final_row.argtypes = (ctypes.POINTER(_Component), ctypes.c_size_t, ctypes.c_void_p)
    _LIBRARY.append(lib)
    return lib


_uint_p, _double_p, _int_p, _size_p = (ctypes.POINTER(t) for t in (ctypes.c_uint, ctypes.c_double, ctypes.c_int,
                                                                    ctypes.c_size_t))


class _Component(ctypes.Structure):
    """stepper.c's ``stepper_component``."""
    _fields_ = [("instance", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("get_boolean", ctypes.c_void_p), ("do_step", ctypes.c_void_p), ("sampled", ctypes.c_int),
                ("n_in", ctypes.c_size_t), ("n_out", ctypes.c_size_t), ("n_bool", ctypes.c_size_t),
                ("n_ff", ctypes.c_size_t),
                ("in_vr", _uint_p), ("in_val", _double_p), ("out_vr", _uint_p), ("out_val", _double_p),
                ("bool_vr", _uint_p), ("bool_val", _int_p), ("ff_vr", _uint_p), ("ff_val", _double_p),
                ("ff_pos", _size_p), ("rec_val", _double_p), ("rec_bool", _int_p),
                ("n_sources", ctypes.c_size_t), ("source", ctypes.POINTER(_double_p)), ("target", _size_p),
                ("timed", ctypes.c_int), ("seconds", ctypes.c_double * 4), ("fmi3", ctypes.c_int),
                ("bool_bytes", ctypes.POINTER(ctypes.c_bool)), ("terminate", ctypes.c_bool),
                ("last_successful_time", ctypes.c_double)]


class _Failure(ctypes.Structure):
    """stepper.c's ``stepper_failure``."""
    _fields_ = [("component", ctypes.c_size_t), ("function", ctypes.c_int), ("status", ctypes.c_int),
                ("step", ctypes.c_size_t)]


def _address(function) -> int:
    return ctypes.cast(function, ctypes.c_void_p).value


class CStepper:
    """A system's instances (:class:`~.fmi2_instance.Fmi2Instance`, their buffers prepared) as stepper.c's
    structures.

    ``order`` is the stepping order; ``sources[i]`` lists, for instance i, (its source's output buffer, the
    index in it, the index in instance i's input buffer) per connection.  Rows are row_width doubles: each
    instance's Real outputs then its Boolean outputs, in order (:attr:`offsets` gives where each begins).
    """

    def __init__(self, order, sources, jacobi: bool, grid, timed: bool = False):
        self.lib = compiled_stepper()
        self.n = len(order)
        self.jacobi = int(jacobi)
        self.grid = np.ascontiguousarray(grid, dtype=np.float64)
        self.components = (_Component * self.n)()
        self.offsets, width = [], 0
        self.function_names = [inst.STEP_FUNCTIONS for inst in order]
        self._keep = []   # the arrays the structures point into
        for c, inst, links in zip(self.components, order, sources):
            self.offsets.append(width)
            width += inst.n_out + inst.n_bool
            dll = inst.dll
            c.instance = inst.c
            c.set_real, c.get_real, c.get_boolean, c.do_step = (_address(getattr(dll, f)) for f in inst.STEP_FUNCTIONS)
            c.fmi3 = int(inst.STEP_FUNCTIONS[0].startswith("fmi3"))
            if c.fmi3:
                c.bool_bytes = ctypes.cast(inst.bool_bytes, ctypes.POINTER(ctypes.c_bool))
            c.sampled, c.timed = int(inst.sampled), int(timed)
            c.n_in, c.n_out, c.n_bool, c.n_ff = inst.n_in, inst.n_out, inst.n_bool, inst.n_ff
            for name in ("in_vr", "in_val", "out_vr", "out_val", "bool_vr", "bool_val", "rec_val", "rec_bool"):
                setattr(c, name, ctypes.cast(getattr(inst, name), type(getattr(c, name))))
            if inst.n_ff:
                ff_pos = (ctypes.c_size_t * inst.n_ff)(*inst.ff_pos)
                c.ff_vr, c.ff_val = ctypes.cast(inst.ff_vr, _uint_p), ctypes.cast(inst.ff_val, _double_p)
                c.ff_pos = ctypes.cast(ff_pos, _size_p)
                self._keep.append(ff_pos)
            source = (_double_p * max(1, len(links)))(
                *[ctypes.cast(ctypes.addressof(out_val) + ctypes.sizeof(ctypes.c_double) * si, _double_p)
                  for out_val, si, _ in links])
            target = (ctypes.c_size_t * max(1, len(links)))(*[ti for _, _, ti in links])
            c.n_sources, c.source, c.target = len(links), ctypes.cast(source, ctypes.POINTER(_double_p)), \
                ctypes.cast(target, _size_p)
            self._keep += [source, target]
        self.row_width = width
        self.rows = np.zeros((len(self.grid), width))
        self.failure = _Failure()

    def run(self, k0: int, k1: int) -> int:
        """Steps k0 .. k1-1; the number done (short of k1 - k0 when a call failed: :attr:`failure`)."""
        return self.lib.stepper_run(self.components, self.n, self.jacobi, self.grid.ctypes.data, k0, k1,
                                    self.rows.ctypes.data, self.row_width, ctypes.byref(self.failure))

    def final_row(self) -> None:
        """The last row (after the last step)."""
        self.lib.stepper_final_row(self.components, self.n, self.rows[-1:].ctypes.data)

    def call_seconds(self) -> dict[tuple[int, str], float]:
        """With ``timed``: wall seconds spent in each component's (by position) FMI functions so far."""
        return {(i, f): c.seconds[j] for i, c in enumerate(self.components)
                for j, f in enumerate(self.function_names[i])}

    def failed_function(self) -> str:
        return self.function_names[self.failure.component][self.failure.function]

    def report_termination(self, i: int, inst) -> None:
        """What the last fmi3DoStep of component ``i`` said of terminating, into its instance
        (:meth:`~.fmi3_instance.Fmi3Instance.terminated_at` reads it); FMI 2.0 instances are asked after the step."""
        c = self.components[i]
        if c.fmi3:
            inst.step_flags[1], inst.last_time.value = c.terminate, c.last_successful_time
