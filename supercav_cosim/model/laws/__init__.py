"""The control laws, one file each, behind one interface (:class:`~.law.ControlLaw`), found by name.

``law`` (the interface and the configuration the laws share), ``backstepping`` (23) + (25), ``adaptation`` (32),
``ftc`` (23) + (31) + (32), ``ftc_constrained`` (the FTC within actuator limits, beyond the paper),
``ftc_active`` (that law with detection and isolation of a locked actuator, beyond the paper).  A law's name and
FMU code are declared in :data:`~..parameters.LAW_DECLARATIONS`; :data:`REGISTRY` maps each name to its class
(docs/EXTENDING.md, "Adding a law").
"""
from __future__ import annotations

from ..parameters import LAWS
from .backstepping import Backstepping
from .ftc import AdaptiveFTC
from .ftc_active import ActiveFTC
from .ftc_constrained import ConstrainedFTC
from .law import ControlLaw

#: law name -> its class, in the order of their FMU codes (parameters.LAWS)
REGISTRY: dict[str, type[ControlLaw]] = {law.name: law for law in
                                         sorted((AdaptiveFTC, Backstepping, ConstrainedFTC, ActiveFTC),
                                                key=lambda law: LAWS[law.name])}
if set(REGISTRY) != set(LAWS):
    raise ImportError(f"the registered laws {sorted(REGISTRY)} are not the declared ones {sorted(LAWS)}")


def law_class(name: str) -> type[ControlLaw]:
    """The class of the law ``name`` (a key of :data:`~..parameters.LAWS`)."""
    return REGISTRY[name]
