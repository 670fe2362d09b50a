"""Scenario files: TOML in ``scenarios/`` (or anywhere, by path), validated into a :class:`Scenario`.

One section per component of the loop (:data:`~.description.LOOP`), plus the run's own tables.  Layout
(every table but ``[simulation]`` is optional; every key has the default of Table 1 / Section 4)::

    description = "free text"
    [simulation]   start, stop, step (communication step h), laws = ["ftc", "backstepping"], coupling
    [plant]        plant FMU parameters: Table 1 names (g m R_n R L C_x0 n V sigma rho),
                   planing_model ("paper" | "restoring" | "off"), substeps, z0 theta0 w0 q0
    [controller]   gains: kappa1_1 kappa1_2 kappa2_1 kappa2_2 lambda gamma epsilon0 rho_hat0_1
                   rho_hat0_2 boundary_layer filter_bandwidth
    [controller.nominal]  the controller's nominal vehicle: Table 1 names and planing_model
    [controller.limits.fin], [controller.limits.cavitator]  u_max, rate, natural_frequency, damping: the limits
                   and the servo the constrained laws believe in; by default the actuator block's
                   faults.<actuator>.u_max, rate_limit.rate, servo.natural_frequency and servo.damping
    [controller.<law>]  (law: ftc, backstepping, ftc_constrained, ftc_active) gains for that law only, over
                   [controller]; ftc_active takes [controller.ftc_constrained] first (it is that law plus its
                   monitor), then its own table, which also holds the monitor's fdi.* and reconfig.* values
    [reference]    kind ("setpoint" | "step" | "ramp" | "sine"), z theta w q time z_final rate
                   amplitude omega phase
    [faults.fin], [faults.cavitator]  u_max, and sub-tables rate_limit, effectiveness, bias, stuck, each
                   with enabled, onset, end (rate_limit's enabled defaults to true, the others' to false)
    [controller.estimator]  enabled, accel_noise_w, accel_noise_q, disturbance_w, disturbance_q, and per signal
                   [controller.estimator.<signal>] measured, period, delay, std, initial: the state estimator the
                   laws fly on when enabled (model/estimation.py); measured, period and delay default to the
                   sensor block's; a signal not measured needs the estimator
    [sensors.z], [sensors.theta], [sensors.w], [sensors.q]  measured (false: the output is 0.0), period
                   (s; 0 = every communication point), delay (s), quantization (the signal's unit; 0 = none);
                   sub-tables scale, bias, drift, noise, freeze, each with enabled, onset, end (model/sensors.py)
    [metrics]      windows = [[t0, t1], ...], tolerance = {z = .., theta = .., w = .., q = ..}
    [fmus]         one key per component (plant, sensors, controller, faults): an FMU to use instead of
                   the built one
    [fmus.map.controller]  with it, the controller FMU is foreign (:mod:`.foreign`): our signal = its variable;
                   [controller] then sets its parameters by its own names, and the laws do not apply

The keys below a component's section (for ``[controller]`` with ``nominal.`` and ``reference.`` prefixes)
are, joined with dots, exactly the FMU parameter names, so a scenario section is the parameter set of one
component.  Angles are in radians, as everywhere in the project.

Every error is a :class:`ScenarioError` naming the file, the key and the value.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..cosim.system import COUPLINGS
from ..model.blocks.controller_block import ControllerBlock
from ..model.laws import law_class
from ..model.laws.law import ControllerConfig
from ..model.parameters import ACTUATORS, LAWS, REFERENCE_KINDS, SENSOR_SIGNALS
from ..model.specs import ParameterError
from . import catalog
from .description import LOOP, LoopDescription
from .foreign import REFERENCE, ForeignController, foreign_from_raw
from .metrics_table import DEFAULT_TOLERANCE, SIGNALS, MetricsConfig, metrics_config  # noqa: F401 - SIGNALS, DEFAULT_TOLERANCE re-exported
from .toml_tables import (
    ScenarioError,
    checked_table,
    flatten,
    law_list,
    number,
    read_header,
    read_toml,
    set_override,
    table_at,
)

CONTROLLER_TABLE = ControllerBlock.table()
#: the component whose section has per-law tables and takes the [reference] table
CONTROLLER = "controller"
#: the actuator block's instance name (a contract: the result columns ``faults.*``, the scenario section
#: ``[faults]``), whose section holds the actuators' faults and, under the block's parameter names, their physical
#: limits
ACTUATOR_BLOCK = "faults"
#: the sensor block's instance name, whose section ``[sensors]`` holds what each sensor measures, when and how
SENSOR_BLOCK = "sensors"
#: where a scenario gives the actuators' physical limits: actuators.<fin|cavitator>.<key>, the key naming the
#: actuator block's parameter <fin|cavitator>.<name> (:func:`_actuator_limits`)
ACTUATOR_LIMITS_SECTION = "actuators"
ACTUATOR_LIMIT_KEYS = {"u_max": "u_max", "rate": "rate_limit.rate", "natural_frequency": "servo.natural_frequency",
                       "damping": "servo.damping"}

@dataclass(frozen=True)
class Scenario:
    """A validated scenario.  ``values`` holds, per component of the loop, its complete FMU parameter set
    (enumerations as integers; the controller's without ``law``, which each run sets).

    ``path`` is the file that was read; ``source`` is how the scenario was named, which results record: the
    path as given (relative to where the command ran) or the shipped name.
    """

    path: Path
    source: str
    name: str
    description: str
    start: float
    stop: float
    step: float
    laws: tuple[str, ...]
    coupling: str
    values: Mapping[str, Mapping[str, Any]]
    metrics: MetricsConfig
    fmus: Mapping[str, Path]
    #: per law, the controller values of its ``[controller.<law>]`` table (over ``controller_values``)
    law_values: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    #: a controller FMU not ours, in the loop in place of ours (:mod:`.foreign`), and what does not apply to it
    foreign: ForeignController | None = None
    foreign_note: str = ""

    @property
    def runs(self) -> tuple[str, ...]:
        """What a run of the scenario simulates: each of its laws, or the foreign controller's one run (named by
        its model name)."""
        return (self.foreign.model_name,) if self.foreign else self.laws

    @property
    def loop(self) -> LoopDescription:
        """The loop the scenario runs: :data:`~.description.LOOP`, or with the foreign controller in it."""
        return self.foreign.loop if self.foreign else LOOP

    @property
    def controller_values(self) -> Mapping[str, Any]:
        """The controller's parameters common to every law."""
        return self.values[CONTROLLER]

    def controller_parameters(self, law: str) -> dict[str, Any]:
        """The controller FMU's complete parameter set for control law ``law``."""
        # the law's [controller.<law>] tables, in the order it takes them (ftc_active: ftc_constrained's, then its own)
        own = {k: v for table in law_class(law).SCENARIO_TABLES for k, v in self.law_values.get(table, {}).items()}
        return {**self.values[CONTROLLER], **own, "law": LAWS[law]}

    def parameters(self, name: str, law: str | None = None) -> dict[str, Any]:
        """Component ``name``'s complete parameter set (the controller's for control law ``law``, default the
        scenario's first)."""
        if name == CONTROLLER:
            return dict(self.foreign.parameters) if self.foreign else self.controller_parameters(law or self.laws[0])
        return dict(self.values[name])

    def config(self, name: str, law: str | None = None) -> Any:
        """Component ``name``'s block configuration (``Block.configure`` of its parameters)."""
        return LOOP.by_name[name].block.configure(self.parameters(name, law))

    def controller(self, law: str) -> ControllerConfig:
        """The controller block's configuration with control law ``law``."""
        return ControllerBlock.configure(self.controller_parameters(law))

    def component_parameters(self, law: str) -> dict[str, dict[str, Any]]:
        """Parameter values per component instance of the loop, for one law."""
        return {name: self.parameters(name, law) for name in self.loop.names}

    def _fault_configs(self):
        """(scenario section, configuration) of every component that has faults (``fault_onsets``)."""
        for c in LOOP.components:
            if c.name != CONTROLLER:
                config = self.config(c.name)
                if hasattr(config, "fault_onsets"):
                    yield c.section, config

    @property
    def fault_onsets(self) -> dict[str, float]:
        """Scenario key of every enabled fault (``faults.fin.effectiveness``, ``sensors.z.bias``) -> its onset
        (the blocks' ``fault_onsets``: :meth:`~.model.blocks.ActuatorConfig.fault_onsets`,
        :meth:`~.model.blocks.SensorConfig.fault_onsets`)."""
        return {f"{section}.{fault}": t for section, config in self._fault_configs()
                for fault, t in config.fault_onsets(self.start).items()}

    @property
    def fault_onset(self) -> float | None:
        """When the first fault begins (the earliest of :attr:`fault_onsets`): what the metrics' recovery
        times count from and the figures mark; None without faults."""
        return min(self.fault_onsets.values(), default=None)

    def event_times(self) -> list[float]:
        """Fault onset/end times and the reference's switching time: the grid hits each exactly."""
        events = [t for _, config in self._fault_configs() for t in config.event_times()]
        ref = self.controller(self.laws[0]).reference
        if ref.kind in ("step", "ramp"):
            events.append(ref.time)
        return sorted(set(events))


# ---------------------------------------------------------------------------------------------
_TOP_KEYS = ({"description", "simulation", "reference", "metrics", "fmus", ACTUATOR_LIMITS_SECTION}
             | {c.section for c in LOOP.components})
_SIM_KEYS = {"start", "stop", "step", "laws", "coupling"}


def _actuator_limits(raw: dict, source: str, overriding: bool) -> None:
    """Move the ``[actuators]`` table (each actuator's physical limits) into the actuator block's parameters:
    ``actuators.<a>.u_max`` is ``faults.<a>.u_max`` and ``actuators.<a>.rate`` is ``faults.<a>.rate_limit.rate``
    (the block's parameter names, which a scenario may still give: :data:`ACTUATOR_LIMIT_KEYS`).  In a file,
    giving a limit both ways is an error; with ``overriding`` (the ``--set`` assignments, applied after the
    file) the ``[actuators]`` value wins."""
    table = raw.pop(ACTUATOR_LIMITS_SECTION, {})
    if not isinstance(table, dict):
        raise ScenarioError(source, ACTUATOR_LIMITS_SECTION, table, "expected a table")
    faults_section = LOOP.by_name[ACTUATOR_BLOCK].section
    specs = LOOP.by_name[ACTUATOR_BLOCK].block.table()
    for actuator, limits in table.items():
        where = f"{ACTUATOR_LIMITS_SECTION}.{actuator}"
        if actuator not in ACTUATORS or not isinstance(limits, dict):
            raise ScenarioError(source, where, limits, f"expected a table per actuator, one of {list(ACTUATORS)}")
        for key, value in limits.items():
            if key not in ACTUATOR_LIMIT_KEYS:
                raise ScenarioError(source, f"{where}.{key}", value,
                                    f"unknown key (expected one of {sorted(ACTUATOR_LIMIT_KEYS)})")
            name = f"{actuator}.{ACTUATOR_LIMIT_KEYS[key]}"
            try:
                value = specs[name].check(value)
            except ParameterError as e:
                raise ScenarioError(source, f"{where}.{key}", value, e.reason) from None
            *parents, leaf = name.split(".")
            held = f"{faults_section}.{name}"
            node = table_at(raw, [faults_section, *parents], lambda p, at=f"{where}.{key}", v=value, held=held:
                             ScenarioError(source, at, v, f"{p} in {held} is not a table"))
            if leaf in node and not overriding:
                raise ScenarioError(source, f"{where}.{key}", value,
                                    f"also given as {held}; give it once")
            node[leaf] = value


def _simulation(source: str, sim: Mapping[str, Any]) -> tuple[float, float, float, list[str], str]:
    """(start, stop, step, laws, coupling) of the [simulation] table."""
    for k, v in sim.items():
        if k not in _SIM_KEYS:
            raise ScenarioError(source, f"simulation.{k}", v, f"unknown key (expected one of {sorted(_SIM_KEYS)})")
    start = number(source, "simulation.start", sim.get("start", 0.0))
    if "stop" not in sim:
        raise ScenarioError(source, "simulation.stop", None, "missing")
    stop = number(source, "simulation.stop", sim["stop"])
    if stop <= start:
        raise ScenarioError(source, "simulation.stop", stop, f"must be > simulation.start = {start:g}")
    step = number(source, "simulation.step", sim.get("step", 1e-3), positive=True)
    if step > stop - start:
        raise ScenarioError(source, "simulation.step", step, f"must be <= stop - start = {stop - start:g}")
    laws = law_list(source, "simulation.laws", sim.get("laws", ["ftc"]), ScenarioError)
    coupling = sim.get("coupling", "gauss-seidel")
    if coupling not in COUPLINGS:
        raise ScenarioError(source, "simulation.coupling", coupling, f"expected one of {list(COUPLINGS)}")
    return start, stop, step, laws, coupling


def _controller(source: str, raw: Mapping[str, Any], faults: Mapping[str, Any],
                sensors: Mapping[str, Any]) -> tuple[dict, dict]:
    """(the controller's values, each law's own gains) from [controller], [controller.<law>] and [reference];
    the limits the constrained law believes default to the actuator block's (``faults``), what the estimator
    believes of each sensor (measured, period, delay) to the sensor block's (``sensors``)."""
    controller_given = flatten(raw.get(CONTROLLER, {}))
    if "law" in controller_given:
        raise ScenarioError(source, "controller.law", controller_given["law"], "set the laws in simulation.laws")
    for k, v in controller_given.items():
        if k.startswith("reference."):
            raise ScenarioError(source, f"controller.{k}", v, "set the reference in the [reference] table")
    ref_given = flatten(raw.get("reference", {}))
    per_law = {law: {k.split(".", 1)[1]: v for k, v in controller_given.items() if k.split(".", 1)[0] == law}
               for law in LAWS}
    controller_given = {k: v for k, v in controller_given.items() if k.split(".", 1)[0] not in LAWS}
    law_values = {}
    for law, given in per_law.items():
        for k, v in given.items():
            if k == "law" or k.startswith(("reference.", "limits.", "nominal.")):
                raise ScenarioError(source, f"controller.{law}.{k}", v,
                                    "a law's own table holds gains only; set this in [controller] or [reference]")
        if given:
            checked = checked_table(source, f"controller.{law}", CONTROLLER_TABLE, given)
            law_values[law] = {k: checked[k] for k in given}
    controller_values = checked_table(source, "controller", CONTROLLER_TABLE, controller_given)
    reference_values = checked_table(source, "reference", CONTROLLER_TABLE, ref_given,
                                     rename=lambda k: f"reference.{k}")
    if reference_values["reference.kind"] == REFERENCE_KINDS["external"]:  # given by name or by its code
        raise ScenarioError(source, "reference.kind", ref_given.get("kind"), "a scenario needs a built-in reference")
    controller_values.update({k: v for k, v in reference_values.items() if k.startswith("reference.")})
    controller_values.pop("law")
    # the constrained law believes the actuator block's limits unless [controller.limits] says otherwise
    for actuator in ACTUATORS:
        for limit, fault_key in ACTUATOR_LIMIT_KEYS.items():
            if f"limits.{actuator}.{limit}" not in controller_given:
                controller_values[f"limits.{actuator}.{limit}"] = faults[f"{actuator}.{fault_key}"]
    _estimator_beliefs(source, controller_values, controller_given, sensors)
    return controller_values, law_values


def _estimator_beliefs(source: str, values: dict, given: Mapping[str, Any], sensors: Mapping[str, Any]) -> None:
    """The estimator believes the sensors' data sheet (measured, period, delay) unless
    [controller.estimator.<signal>] says otherwise; a signal not measured needs the estimator."""
    for signal in SENSOR_SIGNALS:
        for key in ("measured", "period", "delay"):
            if f"estimator.{signal}.{key}" not in given:
                values[f"estimator.{signal}.{key}"] = sensors[f"{signal}.{key}"]
        if not sensors[f"{signal}.measured"] and not values["estimator.enabled"]:
            raise ScenarioError(source, f"sensors.{signal}.measured", False, "the laws read every state: a signal "
                                "that is not measured needs the state estimator ([controller.estimator] enabled)")


def _fmus(source: str, table: Mapping[str, Any], folder: Path) -> dict[str, Path]:
    """The [fmus] table: a component's FMU file in place of the built one, relative to the scenario's folder."""
    fmus = {}
    for k, v in table.items():
        if k not in LOOP.names:
            raise ScenarioError(source, f"fmus.{k}", v, f"unknown key (expected one of {LOOP.names})")
        if not isinstance(v, str):
            raise ScenarioError(source, f"fmus.{k}", v, "expected a path")
        p = (folder / v).resolve()
        if not p.is_file():
            raise ScenarioError(source, f"fmus.{k}", v, f"no such FMU ({p})")
        fmus[k] = p
    return fmus


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = (), source: str | None = None) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file (layout: the module docstring), or the name of a shipped scenario
        (:func:`~.catalog.find`: a file that exists wins).
    overrides : sequence of str
        ``key.path=value`` assignments applied to the file's contents before validation (``run --set``); the
        value is a TOML literal or a bare string.
    source : str, optional
        How the scenario is recorded in results (default: ``path`` as given, or the shipped name).

    Returns
    -------
    Scenario
        Every value checked against the blocks' declarations, missing ones at their defaults; the blocks'
        cross-field checks (cavity geometry, fault windows) passed.

    Raises
    ------
    ScenarioError
        The first problem found, as the one line ``FILE: KEY = VALUE: reason``.
    """
    found = catalog.find(path, "scenario")
    if found is None:
        raise ScenarioError(str(path), "", None, catalog.not_found("scenario"))
    path, label = found
    label = source = source if source is not None else label
    raw = read_toml(path, source, ScenarioError)[1]
    _actuator_limits(raw, source, overriding=False)
    for o in overrides:
        set_override(raw, o, source)
    if overrides:
        source = f"{source} (with --set {' '.join(overrides)})"
        _actuator_limits(raw, source, overriding=True)
    description = read_header(raw, source, _TOP_KEYS, ScenarioError, tables=True)
    foreign, note = foreign_from_raw(raw, source, path.parent, _is_ours)
    start, stop, step, laws, coupling = _simulation(source, raw.get("simulation", {}))
    values = {c.name: checked_table(source, c.section, c.block.table(), flatten(raw.get(c.section, {})))
              for c in LOOP.components if c.name != CONTROLLER}
    values[CONTROLLER], law_values = _controller(source, raw, values[ACTUATOR_BLOCK], values[SENSOR_BLOCK])
    # the reference block's parameters (a foreign controller's loop): the controller's reference and nominal V
    values[REFERENCE.name] = {**{k: v for k, v in values[CONTROLLER].items() if k.startswith("reference.")},
                              "V": values[CONTROLLER]["nominal.V"]}
    metrics = metrics_config(source, raw.get("metrics", {}))
    fmus = _fmus(source, raw.get("fmus", {}), path.parent)

    scenario = Scenario(path=path, source=label, name=path.stem, description=description, start=start, stop=stop,
                        step=step, laws=tuple(laws), coupling=coupling, values=values, metrics=metrics, fmus=fmus,
                        law_values=law_values, foreign=foreign, foreign_note=note)
    # Cross-field checks of the blocks (cavity geometry, fault windows), naming the key that caused them.
    checks = [(f"{c.section}.", lambda name=c.name: scenario.config(name)) for c in LOOP.components
              if c.name != CONTROLLER]
    checks += [("controller.nominal.", lambda law=law: scenario.controller(law)) for law in laws]
    for prefix, build in checks:
        try:
            build()
        except ParameterError as e:
            raise ScenarioError(source, prefix + e.name, e.value, e.reason) from None
    return scenario


def _is_ours(key: str) -> bool:
    """Whether ``key`` of ``[controller]`` is our controller's (a parameter a scenario gives there, or in a law's
    own table)."""
    if key == "law" or key.startswith("reference."):  # set by simulation.laws and [reference]
        return False
    return key in CONTROLLER_TABLE or key.split(".", 1)[0] in LAWS
