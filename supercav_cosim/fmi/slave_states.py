"""FMU states of the slave (get, set and serialize FMU state): the whole internal state (the value buffer, the
time, the block's memory) as JSON behind the shim's header (format, GUID, length, checksum: fmi/native/
shim_states.c).  Serialized bytes are untrusted: :meth:`SlaveStates.check_state_bytes` and fmi2SetFMUstate check
a state whole (shape, finite times, every value within its variable's bounds, the block memory's shape) before
anything changes, and refuse a bad one with fmi2Error and a message naming what is wrong.

This module runs inside the FMUs (it is vendored with ``model/``): standard library and ``model/`` only.
"""
from __future__ import annotations

import json
import math
from typing import Any

from ..model.blocks.block import Block
from ..model.specs import ParameterError, real_value_error
from .state_machine import MODES

#: the keys of a serialized state (:meth:`SlaveStates._get_fmu_state`)
STATE_KEYS = ("buffer", "time", "start_time", "memory")


class InvalidState(ValueError):
    """An FMU state (decoded from untrusted bytes) this instance cannot take; the message says why."""


def _number(v: Any) -> bool:
    return type(v) in (int, float)


def _holds_nan(tree: Any) -> bool:
    """A decoded JSON value (lists, objects, None, numbers, booleans, strings) holds a NaN somewhere.  (A
    block's memory may hold infinities: a monitor's rate not yet seen.)"""
    stack = [tree]   # no recursion: the tree's depth is the input's
    while stack:
        v = stack.pop()
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)
        elif type(v) is float and math.isnan(v):
            return True
    return False


class SlaveStates:
    """The FMU-state methods of :class:`~.slave.BlockSlave` (a mixin: it uses the slave's buffer, slots, time,
    parameters and block)."""

    # ---- FMU state -----------------------------------------------------------------------------
    def _get_fmu_state(self) -> dict:
        return json.loads(json.dumps({
            "buffer": self._buf.tolist(), "time": self.time, "start_time": self.start_time,
            "memory": self.model.state() if self.model is not None else None}))

    def _set_fmu_state(self, state: Any) -> None:
        # everything is checked, and the block memory restored into a new block, before anything changes
        try:
            buffer, time, start_time, model = self._checked_state(state)
        except InvalidState as e:
            self.error(f"fmi2SetFMUstate: {e}; the instance is unchanged")
            return
        except Exception as e:  # noqa: BLE001 - nothing may escape to pythonfmu (it would be fmi2Fatal)
            self.error(f"fmi2SetFMUstate: the state cannot be taken ({type(e).__name__}: {e}); the instance is "
                       "unchanged")
            return
        buf = self._buf
        for i, v in enumerate(buffer):
            buf[i] = v
        self.time, self.start_time, self.model = time, start_time, model

    def check_state_bytes(self, payload) -> bool:
        """True when ``payload`` (a serialized state's JSON text; the shim has checked its header, length,
        checksum and nesting) is a state this instance can take; otherwise False, with the reason logged."""
        try:
            self._checked_state(self._fmu_state_from_bytes(bytes(payload)))
        except InvalidState as e:
            self.error(f"fmi2DeSerializeFMUstate: {e}")
            return False
        except Exception as e:  # noqa: BLE001 - nothing may escape to the shim's call
            self.error(f"fmi2DeSerializeFMUstate: the state cannot be taken ({type(e).__name__}: {e})")
            return False
        return True

    def _checked_state(self, state: Any) -> tuple[list[float], float, float, Block | None]:
        """(buffer, time, start time, block) of ``state`` when this instance can take it; otherwise raise
        :class:`InvalidState` naming the first thing wrong.  The block is built from the state's parameters
        and its memory restored, so a memory of the wrong shape is found here, not half-way through a set."""
        buffer, time, start_time = self._checked_header(state)
        mode = MODES[int(buffer[self._mode_slot])]
        values = self._checked_values(buffer)
        return buffer, time, start_time, self._checked_memory(state["memory"], mode, values, start_time)

    def _checked_header(self, state: Any) -> tuple[list[float], float, float]:
        """The state's keys, its buffer's length and numbers, its times, mode and stale flag."""
        if isinstance(state, InvalidState):
            raise state
        if not isinstance(state, dict) or sorted(state) != sorted(STATE_KEYS):
            raise InvalidState(f"expected an object with the keys {', '.join(STATE_KEYS)}")
        buffer = state["buffer"]
        if not isinstance(buffer, list) or len(buffer) != len(self._buf) or not all(_number(v) for v in buffer):
            raise InvalidState(f"expected a buffer of {len(self._buf)} numbers")
        buffer = [float(v) for v in buffer]
        for key in ("time", "start_time"):
            if not _number(state[key]) or not math.isfinite(state[key]):
                raise InvalidState(f"{key} = {state[key]!r}: not a finite number")
        time, start_time = float(state["time"]), float(state["start_time"])
        if time < start_time:
            raise InvalidState(f"time = {time!r} is before start_time = {start_time!r}")
        mode, stale = buffer[self._mode_slot], buffer[self._stale_slot]
        if buffer[self._time_slot] != time:
            raise InvalidState(f"the buffer's time {buffer[self._time_slot]!r} is not the state's time {time!r}")
        if mode not in range(len(MODES)):
            raise InvalidState(f"mode {mode!r}: expected one of 0..{len(MODES) - 1} ({', '.join(MODES)})")
        if stale not in (0.0, 1.0):
            raise InvalidState(f"the stale flag is {stale!r}: expected 0 or 1")
        return buffer, time, start_time

    def _checked_values(self, buffer: list[float]) -> dict[str, Any]:
        """The parameters in the buffer, checked as a setter checks them, and its inputs and outputs finite
        and within their bounds."""
        values = {}
        for vr, spec in self._params:
            v = buffer[vr]
            try:
                if spec.kind is not float and not v.is_integer():
                    raise ParameterError(spec.name, v, "expected an integer")
                values[spec.name] = spec.check(v if spec.kind is float else int(v))
            except ParameterError as e:
                raise InvalidState(f"parameter {spec.name} = {v!r}: {e.reason}") from None
        for vr, sig in zip(range(self._in_lo, self._out_hi), self.block.INPUTS + self.block.OUTPUTS):
            v = buffer[vr]
            if real_value_error(sig, v) is not None:
                bounds = f"[{sig.min if sig.min is not None else '-inf'}, {sig.max if sig.max is not None else 'inf'}]"
                raise InvalidState(f"{sig.name} = {v!r}: not a finite number within {bounds}")
        return values

    def _checked_memory(self, memory: Any, mode: str, values: dict[str, Any], start_time: float) -> Block | None:
        """The block built from ``values`` with ``memory`` restored (None when the mode has no memory)."""
        if mode == "step" and memory is None:
            raise InvalidState("a state in step mode needs its block memory")
        if mode in ("instantiated", "initialization") and memory is not None:
            raise InvalidState(f"a state in {mode} mode has no block memory")
        if memory is None:
            return None
        if _holds_nan(memory):
            raise InvalidState("the block memory holds a NaN")
        try:
            model = self.block.from_values(values, start_time)
            model.restore(memory)
            same = json.dumps(model.state(), sort_keys=True) == json.dumps(memory, sort_keys=True)
        except ParameterError as e:
            raise InvalidState(f"parameter {e.name} = {e.value!r}: {e.reason}") from None
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as e:
            raise InvalidState(f"the block memory does not fit the block: {type(e).__name__}: {e}") from None
        if not same:
            raise InvalidState("the block memory does not fit the block: it does not read back as given")
        return model

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> Any:
        # never raises (pythonfmu would make it fmi2Fatal): undecodable bytes give an InvalidState, which
        # fmi2SetFMUstate refuses
        try:
            return json.loads(state.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as e:
            return InvalidState(f"the state is not JSON text: {type(e).__name__}: {e}")
