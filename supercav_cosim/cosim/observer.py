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

An :class:`Observer` keeps the rows of *groups* of values (a component's Reals, its Booleans) and assembles the
:class:`~.trajectory.Trajectory` by column at the end.
"""
from __future__ import annotations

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
    the group's values, its column in the trajectory, 0 being ``time``), and whether the component is sampled."""

    width: int
    picks: tuple[tuple[int, int], ...]
    sampled: bool


class Observer:
    """Rows of ``groups`` over ``grid`` (the module docstring): ``observe`` row k of a group, ``fill`` what a row
    cut short lacks, ``final_row``; then :meth:`trajectory`."""

    def __init__(self, grid: Sequence[float], columns: list[str], groups: Sequence[Group]):
        self.grid, self.columns, self.groups = grid, columns, list(groups)
        self._rows = [np.zeros((len(grid), g.width)) for g in self.groups]
        self._last = [-1] * len(self.groups)            # the last row each group was observed at
        self._initial = [np.zeros(g.width) for g in self.groups]

    def start(self, g: int, values) -> None:
        """Group ``g``'s values after initialisation (what a first row cut short holds)."""
        self._initial[g][:] = values

    def observe(self, k: int, g: int, values) -> None:
        """Group ``g``'s values for row ``k`` (a sequence of numbers, or a numpy view of a buffer, copied)."""
        self._rows[g][k] = values
        self._last[g] = k

    def fill(self, k: int) -> None:
        """Row ``k``, cut short: each group not observed at k holds its values of row k - 1 (at k = 0, those
        after initialisation)."""
        for g, rows in enumerate(self._rows):
            if self._last[g] < k:
                rows[k] = rows[k - 1] if k > 0 else self._initial[g]

    def final_row(self, latest: Sequence) -> None:
        """The last row: a continuous group's ``latest[g]`` (its values after the last step), a sampled group's
        row before."""
        k = len(self.grid) - 1
        for group, rows, values in zip(self.groups, self._rows, latest):
            rows[k] = rows[k - 1] if group.sampled else values

    def trajectory(self, rows: int | None = None) -> Trajectory:
        """The first ``rows`` rows (default all) as a table: ``time``, then the columns."""
        rows = len(self.grid) if rows is None else rows
        data = np.empty((rows, len(self.columns)))
        data[:, 0] = self.grid[:rows]
        for group, values in zip(self.groups, self._rows):
            if group.picks:
                positions, columns = zip(*group.picks)
                data[:, list(columns)] = values[:rows, list(positions)]
        return Trajectory(list(self.columns), data)
