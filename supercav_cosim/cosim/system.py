"""A co-simulation system as data: components (FMU instances with parameter values) and connections.

This is what an SSP's SystemStructure.ssd holds, and what :func:`~.execution.run_system` runs.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

#: the couplings a system is stepped with (:mod:`.algorithm`): Gauss-Seidel (the default) and Jacobi; declared
#: here, where the system is data, so that a scenario can name one without loading the master
COUPLINGS = ("gauss-seidel", "jacobi")


class CosimError(RuntimeError):
    """A co-simulation that could not be set up or run (bad wiring, an FMU that failed)."""


class StepFailed(CosimError):
    """A component's fmi2DoStep failed.  ``partial`` holds the recorded rows up to and including the
    communication point the failed step started from (``time``); ``messages`` are what the FMUs logged.
    ``terminated_at``: when the step was discarded by a component that asks to terminate the simulation (FMI 2.0's
    fmi2Terminated, FMI 3.0's terminateSimulation), the time it stopped at (fmi2LastSuccessfulTime,
    lastSuccessfulTime), else None; ``reason``, then, the message it logged with status discard."""

    def __init__(self, message: str, partial, time: float, component: str, messages: list[str],
                 terminated_at: float | None = None, reason: str | None = None):
        super().__init__(message)
        self.partial, self.time, self.component, self.messages = partial, time, component, messages
        self.terminated_at, self.reason = terminated_at, reason


@dataclass(frozen=True)
class Component:
    """One FMU instance of the system: its instance name, the FMU file, and parameter values by variable name."""

    name: str
    fmu: Path
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """``source.output -> target.input``."""

    source: str
    output: str
    target: str
    input: str

    @classmethod
    def parse(cls, text: str) -> "Connection":
        """From ``"plant.z -> controller.z"``."""
        try:
            left, right = (s.strip() for s in text.split("->"))
            (s, o), (t, i) = left.split(".", 1), right.split(".", 1)
        except ValueError:
            raise CosimError(f"connection {text!r}: expected 'source.output -> target.input'") from None
        return cls(s, o, t, i)

    def __str__(self) -> str:
        return f"{self.source}.{self.output} -> {self.target}.{self.input}"


@dataclass(frozen=True)
class System:
    """Components in stepping order (for Gauss-Seidel) and the connections between them."""

    components: Sequence[Component]
    connections: Sequence[Connection]
