"""FMI status codes (FMI 2.0's, which are FMI 3.0's too) and the one place a returned status is checked (as
FMPy's ``fmi2.py`` does)."""
from __future__ import annotations

from .system import CosimError

FMI2_OK, FMI2_WARNING, FMI2_DISCARD, FMI2_ERROR, FMI2_FATAL, FMI2_PENDING = range(6)
STATUS_NAMES = {FMI2_OK: "fmi2OK", FMI2_WARNING: "fmi2Warning", FMI2_DISCARD: "fmi2Discard",
                FMI2_ERROR: "fmi2Error", FMI2_FATAL: "fmi2Fatal", FMI2_PENDING: "fmi2Pending"}


class FmiCallError(CosimError):
    """An FMI function that returned fmi2Discard or worse; names the instance, the function and the status."""

    def __init__(self, instance: str, function: str, status: int, detail: str = ""):
        self.instance, self.function, self.status = instance, function, status
        name = STATUS_NAMES.get(status, f"status {status}")
        super().__init__(f"{instance}: {function}{detail} returned {name}")


def check_status(status: int, instance: str, function: str, detail: str = "") -> None:
    """Raise :class:`FmiCallError` unless ``status`` is fmi2OK or fmi2Warning."""
    if status > FMI2_WARNING:
        raise FmiCallError(instance, function, status, detail)
