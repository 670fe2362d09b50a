"""The monolithic engine: the loop's blocks of ``model/`` in this process, no FMI, walked in the loop's
Gauss-Seidel order along its connections, under the co-simulation master's recording rule
(:mod:`..cosim.observer`).

At each communication point t_k (fixed step h, with every fault onset/end on the grid) each block reads its
inputs from the latest outputs of its sources: the sensor block samples the plant's state, the controller
computes u_k from the measured state and the reference (zero-order hold), the actuator block applies saturation
and faults to u_k, giving tau_k, and the plant integrates from t_k to t_k+1 with tau_k held (rho_hat is
integrated too).  A block's row values at t_k are its ``outputs`` with its inputs at t_k (a sampled block's are
its sample, which it holds over the step); what the blocks after a continuous one read are its outputs after the
step, at t_k+1 with those inputs.
"""
from __future__ import annotations

from operator import itemgetter

from ..cosim.observer import Group, Observer
from ..cosim.timegrid import communication_points
from ..cosim.trajectory import Trajectory
from ..model.specs import EnvelopeError
from .description import LOOP, LoopDescription
from .scenario import Scenario


class Diverged(Exception):
    """The vehicle left the model's envelope (docs/MODEL.md, "Envelope"): an outcome of the run, not a failure.

    ``trajectory`` holds the rows up to the last communication point before it; ``time`` (s) is when it left,
    ``reason`` says how (variable, value, limit).
    """

    def __init__(self, trajectory: Trajectory, time: float, reason: str):
        super().__init__(f"diverged at t = {time:.6g} s: {reason}")
        self.trajectory, self.time, self.reason = trajectory, time, reason


def _wiring(loop: LoopDescription) -> tuple[list, list, list]:
    """(start values, an input picker and an output span per block): every output of every block, then the start
    values of the unconnected inputs, in one flat list; each block's inputs are picked out of it by index."""
    offsets, n = [], 0
    for c in loop.components:
        offsets.append(n)
        n += len(c.block.OUTPUTS)
    values = [s.start for c in loop.components for s in c.block.OUTPUTS]
    where = {(c.name, s.name): offsets[i] + j for i, c in enumerate(loop.components)
             for j, s in enumerate(c.block.OUTPUTS)}
    sources = loop.sources()
    pickers = []
    for c in loop.components:
        fed = {inp: (src, out) for inp, src, out in sources[c.name]}
        index = []
        for s in c.block.INPUTS:
            if s.name in fed:
                index.append(where[fed[s.name]])
            else:
                index.append(len(values))
                values.append(s.start)
        pickers.append(itemgetter(*index) if len(index) > 1 else (lambda v, i=index[0]: (v[i],)))
    spans = [slice(offsets[i], offsets[i] + len(c.block.OUTPUTS)) for i, c in enumerate(loop.components)]
    return values, pickers, spans


def simulate_monolithic(scenario: Scenario, law: str, loop: LoopDescription = LOOP) -> Trajectory:
    """The loop of ``scenario`` with control law ``law`` in this process (the module docstring); the
    columns are ``loop.columns()``, as the co-simulation's.

    Raises
    ------
    Diverged
        The vehicle left the model's envelope; it carries the rows up to then.
    """
    start = scenario.start
    grid = communication_points(start, scenario.stop, scenario.step, scenario.event_times())
    blocks = [c.block(c.block.configure(scenario.parameters(c.name, law)), start) for c in loop.components]
    values, pickers, spans = _wiring(loop)
    steps = list(zip(blocks, pickers, spans, [c.block.SAMPLED for c in loop.components]))
    observer = Observer(grid, loop.columns(), [Group(span.stop - span.start, tuple(
        (j, span.start + j + 1) for j in range(span.stop - span.start)), sampled) for _, _, span, sampled in steps])
    # initialisation: the outputs at the start, passed along the connections once per block (as the master
    # does), so that every block sees its sources' initial outputs
    for _ in blocks:
        for block, pick, span, _sampled in steps:
            values[span] = block.outputs(pick(values), start)
    for i, (_, _, span, _) in enumerate(steps):
        observer.start(i, values[span])
    observe = observer.observe
    for k in range(len(grid) - 1):
        t = grid[k]
        h = grid[k + 1] - t
        for i, (block, pick, span, sampled) in enumerate(steps):
            inputs = pick(values)
            out = block.outputs(inputs, t)
            observe(k, i, out)
            try:
                block.advance(inputs, t, h)
            except EnvelopeError as e:
                observer.fill(k)
                raise Diverged(observer.trajectory(k + 1), e.time, e.reason) from None
            values[span] = out if sampled else block.outputs(inputs, t + h)
    observer.final_row([values[span] for _, _, span, _ in steps])
    return observer.trajectory()
