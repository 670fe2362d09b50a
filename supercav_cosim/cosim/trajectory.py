"""The recorded result of a run: column names and a 2-D array, one row per communication point."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Trajectory(NamedTuple):
    """A result table: column names and a 2-D float array (one row per communication point)."""

    columns: list[str]
    data: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:  # type: ignore[override]
        return self.data[:, self.columns.index(name)]

    @property
    def time(self) -> np.ndarray:
        return self["time"]
