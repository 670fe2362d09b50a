"""A co-simulation's checkpoint: everything the master needs to go on from a communication point.

:func:`~.execution.run_system` takes one at ``checkpoint_at`` (the first communication point at or after that
time) and resumes from one given as ``resume``: the rows recorded before that point, each component's
output buffers as the master last read them, and each FMU's serialized state (fmi2SerializeFMUstate, whose
header names the FMU's GUID: fmi/native/shim_states.c).  It is tied to the system it was taken in: the
components' FMUs (their GUIDs, so another build of an FMU is refused), parameters, connections,
communication grid, coupling and recorded columns, hashed; a resume in any other system is refused.

On disk (:meth:`Checkpoint.to_bytes`) it is a numpy ``.npz`` archive: ``meta`` (JSON text), ``rows``, and per
component ``<name>.out``, ``<name>.bool`` and ``<name>.state``; it is read with ``allow_pickle=False``.
"""
from __future__ import annotations

import ctypes
import hashlib
import io
import json
import zipfile
from dataclasses import dataclass, field

import numpy as np

from .system import CosimError

FORMAT = "supercav-cosim checkpoint 1"


class CheckpointError(CosimError):
    """A checkpoint that cannot be used here; the message says why, in one line."""


def system_key(components: list[tuple[str, str, dict]], connections: list[str], grid: list[float], coupling: str,
               record: list[str]) -> str:
    """A hash of what a checkpoint is tied to, the FMUs' GUIDs apart: (name, model identifier, parameters) per
    component, the connections, the grid, the coupling and the recorded columns."""
    text = json.dumps([components, connections, [float(t).hex() for t in grid], coupling, record], sort_keys=True,
                      default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class Checkpoint:
    """The master's state at communication point ``step`` (time ``time``); see the module docstring."""

    system: str
    guids: dict[str, str]
    step: int
    time: float
    rows: np.ndarray
    outputs: dict[str, np.ndarray] = field(default_factory=dict)
    booleans: dict[str, np.ndarray] = field(default_factory=dict)
    states: dict[str, bytes] = field(default_factory=dict)

    def check(self, system: str, guids: dict[str, str], grid: list[float]) -> None:
        """Raise :class:`CheckpointError` unless this checkpoint was taken in this system."""
        if guids != self.guids:
            changed = sorted(n for n in set(guids) | set(self.guids) if guids.get(n) != self.guids.get(n))
            raise CheckpointError(f"taken with other FMUs (another build of {', '.join(changed)}): its GUIDs differ")
        if system != self.system:
            raise CheckpointError("taken in another system (scenario, law, parameters, grid, coupling or recorded "
                                  "columns differ)")
        if not (0 < self.step < len(grid)) or grid[self.step] != self.time:
            raise CheckpointError(f"its time {self.time!r} is not communication point {self.step} of this grid")

    def to_bytes(self) -> bytes:
        meta = {"format": FORMAT, "system": self.system, "guids": self.guids, "step": self.step,
                "time": self.time.hex()}
        arrays = {"meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), "rows": self.rows}
        for name in self.guids:
            arrays[f"{name}.out"] = self.outputs[name]
            arrays[f"{name}.bool"] = self.booleans[name]
            arrays[f"{name}.state"] = np.frombuffer(self.states[name], dtype=np.uint8)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        return buf.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> "Checkpoint":
        """Raises :class:`CheckpointError` for anything that is not a whole checkpoint of this format."""
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                meta = json.loads(npz["meta"].tobytes().decode())
                if not isinstance(meta, dict) or meta.get("format") != FORMAT:
                    raise CheckpointError(f"not a checkpoint of this format ({FORMAT!r})")
                guids = dict(meta["guids"])
                return cls(str(meta["system"]), guids, int(meta["step"]), float.fromhex(meta["time"]),
                           np.asarray(npz["rows"], dtype=np.float64),
                           {n: np.asarray(npz[f"{n}.out"], dtype=np.float64) for n in guids},
                           {n: np.asarray(npz[f"{n}.bool"], dtype=np.int32) for n in guids},
                           {n: npz[f"{n}.state"].tobytes() for n in guids})
        except CheckpointError:
            raise
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, UnicodeDecodeError) as e:
            raise CheckpointError(f"not a readable checkpoint ({type(e).__name__}: {e})") from None


def write_file(path, checkpoints: dict[str, Checkpoint]) -> None:
    """Write named checkpoints (one per run, e.g. per control law) as one zip file, ``<name>.npz`` each;
    through a temporary file renamed into place, so a killed run leaves no partial file."""
    import os
    import tempfile
    from pathlib import Path
    path = Path(path)
    fd, partial = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_STORED) as z:
            for name, checkpoint in checkpoints.items():
                z.writestr(f"{name}.npz", checkpoint.to_bytes())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(partial, 0o666 & ~umask)   # mkstemp's 0600 is for its own secrecy, not the file's
        os.replace(partial, path)
    except BaseException:
        os.unlink(partial)
        raise


def read_file(path) -> dict[str, Checkpoint]:
    """The named checkpoints of a file :func:`write_file` wrote; :class:`CheckpointError` names the file and
    what is wrong with it."""
    try:
        with zipfile.ZipFile(path) as z:
            names = [n for n in z.namelist() if n.endswith(".npz")]
            if not names:
                raise CheckpointError(f"{path}: not a checkpoint file (no checkpoint in it)")
            return {n[:-4]: Checkpoint.from_bytes(z.read(n)) for n in names}
    except CheckpointError as e:
        if str(e).startswith(f"{path}:"):
            raise
        raise CheckpointError(f"{path}: {e}") from None
    except (OSError, zipfile.BadZipFile) as e:
        raise CheckpointError(f"{path}: not a readable checkpoint file ({type(e).__name__}: {e})") from None


class CheckpointPlan:
    """Checkpoints of one run: the one to take, at grid point :attr:`take_step`, handed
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
