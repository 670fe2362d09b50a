"""The recording rule: which values make the row of each communication point, written once for the master's
Python loop (:mod:`.execution`) and the vehicle loop's monolithic engine (``loop/monolithic.py``); the master's C
loop (``native/stepper.c``) keeps the same rule and is held to the Python loop's bytes by tests/test_stepper.py.

Row k, at t_k, holds every recorded output of every component as it is over [t_k, t_k+1) given the component's
inputs at t_k:

* a *sampled* component (a zero-order hold: every Real output of variability discrete) is read after its step
  from t_k: the sample it took at t_k, which it holds over the step;
* any other (*continuous*) component is read before its step from t_k, once its inputs at t_k are set: the
  values of its outputs with no direct feedthrough are those after its previous step, the others are read again
  (:func:`read_after_step` says which is which);
* the last row, at the final time, takes no new sample: a continuous component's values after the last step
  (with that step's inputs), a sampled one's repeated (:meth:`Observer.final_row`);
* a row cut short by a failed step holds, for a component not read at t_k yet, its values of the row before (at
  the first row, those after initialisation: :meth:`Observer.fill`).

An :class:`Observer` keeps the rows of *groups* of values (a component's Reals, its Booleans), each group's rows
one after the other as raw numbers (a row is 8 bytes a value, or 4 for a group of C ints), and assembles the
:class:`~.trajectory.Trajectory` by column at the end.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .trajectory import Trajectory


def read_after_step(sampled: bool) -> bool:
    """Whether a component's row values are read after its step from t_k (a sampled component), not before it."""
    return sampled


@dataclass(frozen=True)
class Group:
    """Values of one component that are observed together: their number, for each recorded one (its position in
    the group's values, its column in the trajectory, 0 being ``time``), whether the component is sampled, and
    the type of a buffer the group is observed from (``"d"`` doubles, ``"i"`` C ints; a tuple of numbers is
    taken whatever it is)."""

    width: int
    picks: tuple[tuple[int, int], ...]
    sampled: bool
    buffer_type: str = "d"


class Observer:
    """Rows of ``groups`` over ``grid`` (the module docstring): ``observe`` each group's row k, in row order,
    ``fill`` what a row cut short lacks, ``final_row``; then :meth:`trajectory`."""

    def __init__(self, grid: Sequence[float], columns: list[str], groups: Sequence[Group]):
        self.grid, self.columns, self.groups = grid, columns, list(groups)
        self._rows = [bytearray() for _ in self.groups]    # each group's rows so far, raw
        self._size = [g.width * struct.calcsize(g.buffer_type) for g in self.groups]   # a row's bytes
        # a tuple of numbers as a row of the group's type
        self._pack = [struct.Struct(f"{g.width}{g.buffer_type}").pack for g in self.groups]
        self._initial = [bytes(self._pack[i](*(0,) * g.width)) for i, g in enumerate(self.groups)]

    def start(self, g: int, values) -> None:
        """Group ``g``'s values after initialisation (what a first row cut short holds)."""
        self._initial[g] = self._raw(g, values)

    def _raw(self, g: int, values) -> bytes:
        """A row of group ``g`` from a sequence of numbers, or from a buffer of the group's type."""
        return self._pack[g](*values) if isinstance(values, (tuple, list)) else bytes(values)

    def observe(self, k: int, g: int, values) -> None:
        """Group ``g``'s values for row ``k``, the next row of the group: a tuple of numbers, or a buffer of the
        group's type (a ctypes array, a numpy array, a memoryview: copied as it is now)."""
        self._rows[g] += self._pack[g](*values) if type(values) is tuple else memoryview(values)

    def fill(self, k: int) -> None:
        """Row ``k``, cut short: each group not observed at k holds its values of row k - 1 (at k = 0, those
        after initialisation)."""
        for g, rows in enumerate(self._rows):
            size = self._size[g]
            if len(rows) < (k + 1) * size:
                rows += rows[(k - 1) * size:k * size] if k > 0 else self._initial[g]

    def final_row(self, latest: Sequence) -> None:
        """The last row: a continuous group's ``latest[g]`` (its values after the last step), a sampled group's
        row before."""
        k = len(self.grid) - 1
        for g, (group, rows, values) in enumerate(zip(self.groups, self._rows, latest)):
            size = self._size[g]
            rows += rows[(k - 1) * size:k * size] if group.sampled else self._raw(g, values)

    def trajectory(self, rows: int | None = None) -> Trajectory:
        """The first ``rows`` rows (default all) as a table: ``time``, then the columns."""
        rows = len(self.grid) if rows is None else rows
        data = np.empty((rows, len(self.columns)))
        data[:, 0] = self.grid[:rows]
        for g, group in enumerate(self.groups):
            if group.picks and rows:
                values = np.frombuffer(self._rows[g], dtype=np.dtype(group.buffer_type), count=rows * group.width)
                positions, columns = zip(*group.picks)
                data[:, list(columns)] = values.reshape(rows, group.width)[:, list(positions)]
        return Trajectory(list(self.columns), data)
