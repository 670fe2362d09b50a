"""The co-simulation algorithm: wiring the connections, initialisation, and one communication step under either
coupling.

* Gauss-Seidel: in component order, set a component's inputs from the current outputs, step it, read its
  outputs; a component downstream sees the step's new outputs of those before it.
* Jacobi: every component steps on the outputs of the previous communication point.

Each step reads each component's row values where the recording rule says (:func:`~.observer.read_after_step`)
and hands them to the observer; the C loop (``native/stepper.c``) makes the same calls in the same order.
"""
from __future__ import annotations

from .fmi2_instance import Fmi2Instance
from .observer import Observer
from .system import COUPLINGS, CosimError, System


def wire(insts: dict[str, Fmi2Instance], system: System, record: list[str]) -> tuple[dict, dict]:
    """Resolve what each component reads (connections and recorded columns: Reals, Booleans) and writes
    (connections), prepare its buffers, and give it its sources; returns (reads, bools) by instance name."""
    reads: dict[str, list[str]] = {n: [] for n in insts}
    bools: dict[str, list[str]] = {n: [] for n in insts}
    writes: dict[str, list[str]] = {n: [] for n in insts}
    for c in system.connections:
        if c.output not in reads[c.source]:
            reads[c.source].append(c.output)
        writes[c.target].append(c.input)
    for col in record:
        inst_name, var = col.split(".", 1)
        if inst_name not in insts:
            raise CosimError(f"recorded column {col}: no component {inst_name!r}")
        v = insts[inst_name].var(var, "output")
        target = bools if v.type == "Boolean" else reads
        if var not in target[inst_name]:
            target[inst_name].append(var)
    for n, inst in insts.items():
        inst.prepare_io(writes[n], reads[n], bools[n])
    # connection copy plan: (source instance, index in its output buffer, target instance, index in input buffer)
    plan = [(insts[c.source], reads[c.source].index(c.output), insts[c.target], i)
            for n in insts for i, c in enumerate(cn for cn in system.connections if cn.target == n)]
    for inst in insts.values():
        inst.sources = [(src.out_val, si, ti) for src, si, target, ti in plan if target is inst]
    return reads, bools


def initialise(order: list[Fmi2Instance], grid: list[float]) -> None:
    """Set up, initialise with the parameters, and exchange values so that every input sees its source's
    initial output (one pass per component: along any acyclic chain); the record buffers then hold the initial
    outputs."""
    for inst in order:
        inst.enter_initialization(grid[0], grid[-1])
        inst.apply_parameters()
    for _ in range(len(order)):
        for inst in order:
            inst.read_outputs()
        for inst in order:
            inst.pull()
            inst.set_inputs()
    for inst in order:
        inst.exit_initialization()
        inst.read_outputs()
        inst.record_latest()   # what a first row cut short holds (observer.py)


def observe(observer: Observer, k: int, inst: Fmi2Instance) -> None:
    """Row k of ``inst``: its record buffers (its Reals and Booleans) to the observer."""
    for g, view in inst.row_groups:
        observer.observe(k, g, view)


def gauss_seidel_step(order: list[Fmi2Instance], t, h, k: int, observer: Observer) -> None:
    """Step k from t (ctypes doubles t, h): in order, inputs from the latest outputs, then the step.  A continuous
    component is read before its step (its values at t, feedthrough included) for the record, and after it for the
    components downstream; a sampled one is read after its step (the values it holds from t)."""
    for inst in order:
        inst.pull()
        inst.set_inputs()
        if not inst.read_after_step:
            inst.keep_for_record()
            observe(observer, k, inst)
        inst.do_step(t, h)
        inst.read_outputs()
        if inst.read_after_step:
            observe(observer, k, inst)


def jacobi_step(order: list[Fmi2Instance], t, h, k: int, observer: Observer) -> None:
    """Step k from t: every component on the outputs of the previous communication point; the continuous ones read
    for the record once all inputs are set, the sampled ones after all steps."""
    for inst in order:
        inst.pull()
    for inst in order:
        inst.set_inputs()
    for inst in order:
        if not inst.read_after_step:
            inst.keep_for_record()
            observe(observer, k, inst)
    for inst in order:
        inst.do_step(t, h)
    for inst in order:
        inst.read_outputs()
        if inst.read_after_step:
            observe(observer, k, inst)


#: coupling -> its step
STEPS = {"gauss-seidel": gauss_seidel_step, "jacobi": jacobi_step}


def check_coupling(coupling: str) -> None:
    if coupling not in COUPLINGS:
        raise CosimError(f"unknown coupling {coupling!r}")
