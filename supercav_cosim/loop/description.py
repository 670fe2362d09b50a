"""The vehicle loop as data: its components in Gauss-Seidel order and the connections between them.

plant -> sensors -> controller -> faults (the actuator block) -> plant, and the servos' positions from the
actuator block back to the controller.  Everything that names the loop's blocks follows from :data:`LOOP`: the
scenario schema (one section per component), the ``[fmus]`` keys, both engines (:mod:`.simulation`: the monolithic
engine walks these connections in this order, the co-simulation master gets them as its system), the result
columns, the SSP and OSP files, and the tests' lists of FMUs.  Adding a block is one entry here
(docs/EXTENDING.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from ..cosim.system import Connection
from ..model.blocks.actuator_block import ActuatorBlock
from ..model.blocks.block import Block
from ..model.blocks.controller_block import ControllerBlock
from ..model.blocks.plant_block import PlantBlock
from ..model.blocks.sensor_block import SensorBlock


@dataclass(frozen=True)
class LoopComponent:
    """One block of the loop.

    ``name`` is the instance name: the result columns' prefix (``plant.z``), the ``[fmus]`` key, the SSP and
    OSP component.  ``model`` is its FMU's model identifier (the slave class in ``fmu_src/``).  ``section``
    is the scenario's top-level table that holds its parameters.
    """

    name: str
    block: type[Block]
    model: str
    section: str


@dataclass(frozen=True)
class LoopDescription:
    """Components in Gauss-Seidel stepping order and the connections ``source.output -> target.input``."""

    components: tuple[LoopComponent, ...]
    connections: tuple[Connection, ...]

    def __post_init__(self):
        names = [c.name for c in self.components]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate component names in {names}")
        by_name = self.by_name
        fed = set()
        for c in self.connections:
            for side, var, kind in ((c.source, c.output, "OUTPUTS"), (c.target, c.input, "INPUTS")):
                if side not in by_name:
                    raise ValueError(f"connection {c}: no component {side!r}")
                if var not in [s.name for s in getattr(by_name[side].block, kind)]:
                    raise ValueError(f"connection {c}: {side} has no {kind[:-1].lower()} {var!r}")
            if (c.target, c.input) in fed:
                raise ValueError(f"connection {c}: {c.target}.{c.input} is fed twice")
            fed.add((c.target, c.input))

    @property
    def by_name(self) -> dict[str, LoopComponent]:
        return {c.name: c for c in self.components}

    @property
    def names(self) -> list[str]:
        """Instance names, in stepping order."""
        return [c.name for c in self.components]

    @property
    def models(self) -> list[str]:
        """FMU model identifiers, in stepping order."""
        return [c.model for c in self.components]

    def columns(self) -> list[str]:
        """The result columns: ``time``, then every output of every component, in stepping order."""
        return ["time"] + [f"{c.name}.{s.name}" for c in self.components for s in c.block.OUTPUTS]

    def without(self, name: str) -> "LoopDescription":
        """The loop with component ``name`` taken out and its pass-through outputs (``Block.PASSTHROUGH``)
        wired straight to their sources: ``plant.z -> controller.z`` for the sensor block.  What the loop was
        before the block was added, for comparing against it."""
        removed = self.by_name[name]
        feeds = {c.input: (c.source, c.output) for c in self.connections if c.target == name}
        connections = []
        for c in self.connections:
            if c.target == name:
                continue
            if c.source == name:
                source, output = feeds[removed.block.PASSTHROUGH[c.output]]
                c = Connection(source, output, c.target, c.input)
            connections.append(c)
        return LoopDescription(tuple(x for x in self.components if x.name != name), tuple(connections))

    def sources(self) -> Mapping[str, list[tuple[str, str, str]]]:
        """Per component, its connected inputs: (input, source component, source output)."""
        out: dict[str, list[tuple[str, str, str]]] = {c.name: [] for c in self.components}
        for c in self.connections:
            out[c.target].append((c.input, c.source, c.output))
        return out


LOOP = LoopDescription(
    components=(
        LoopComponent("sensors", SensorBlock, "SensorFaultInjector", "sensors"),
        LoopComponent("controller", ControllerBlock, "AdaptiveFTCController", "controller"),
        LoopComponent("faults", ActuatorBlock, "ActuatorFaultInjector", "faults"),
        LoopComponent("plant", PlantBlock, "SupercavitatingVehicle", "plant"),
    ),
    connections=tuple(Connection.parse(c) for c in (
        "plant.z -> sensors.z", "plant.theta -> sensors.theta", "plant.w -> sensors.w", "plant.q -> sensors.q",
        "sensors.z_meas -> controller.z", "sensors.theta_meas -> controller.theta",
        "sensors.w_meas -> controller.w", "sensors.q_meas -> controller.q",
        "controller.delta_f_cmd -> faults.delta_f_cmd", "controller.delta_c_cmd -> faults.delta_c_cmd",
        "faults.delta_f -> plant.delta_f", "faults.delta_c -> plant.delta_c",
        # the servos' reported positions back to the controller (ftc_active's monitor): against the stepping
        # order, so the controller reads those of the previous sample, as a real servo loop does
        "faults.delta_f_pos -> controller.delta_f_meas", "faults.delta_c_pos -> controller.delta_c_meas",
    )),
)
