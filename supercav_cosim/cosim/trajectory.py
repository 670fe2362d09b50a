"""The recorded result of a run: column names and a 2-D array, one row per communication point."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A result table: column names and a 2-D float array (one row per communication point), indexed by
    column name (``traj["plant.z"]``) and nothing else."""

    columns: list[str]
    data: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        if not isinstance(name, str):
            raise TypeError(f"a Trajectory is indexed by column name, not by {type(name).__name__}")
        return self.data[:, self.columns.index(name)]

    @property
    def time(self) -> np.ndarray:
        return self["time"]
