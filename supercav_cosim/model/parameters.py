"""Every parameter of every block, declared once: name, kind, default, description, unit and bounds.

This module is the single source of truth for parameter names and defaults.  The equations' dataclasses
(:class:`~.vehicle.VehicleParams`, :class:`~.control.ControlGains`, :class:`~.reference.ReferenceConfig`,
:class:`~.faults.ActuatorFaults`) take their field defaults from here through :func:`default`; the blocks
(:mod:`.blocks`) assemble these lists, with prefixes, into the FMUs' parameter lists; the scenario loader
validates TOML values against them.  Enumerations are FMI Integers (many importers handle no Enumeration
type), with their names in the description.  The readings behind the values are in ``docs/MODEL.md``.
"""
from __future__ import annotations

import math
from dataclasses import field
from typing import Any

from .specs import ParameterSpec, prefixed, spec_table

#: Readings of the planing force (docs/MODEL.md): as printed, Dzielski-Kurdila restoring, or none.
PLANING_MODELS = {"paper": 0, "restoring": 1, "off": 2}
#: Control laws of the controller block, by name: the FMU's code of each (its ``law`` parameter) and what that
#: parameter's description says of it.  Each is a class of ``model/laws/`` registered under its name
#: (``model/laws/__init__.py``; docs/EXTENDING.md, "Adding a law").
LAW_DECLARATIONS = {
    "ftc": (0, "adaptive FTC (23)+(31)+(32)"),
    "backstepping": (1, "conventional backstepping (23)+(25)"),
    "ftc_constrained": (2, "ftc_constrained: the adaptive FTC with its command kept within the limits.* by a "
                           "command filter (beyond the paper)"),
    "ftc_active": (3, "ftc_active: ftc_constrained with detection and isolation of a locked actuator and "
                      "reconfiguration to the other (beyond the paper)"),
}
LAWS = {name: code for name, (code, _) in LAW_DECLARATIONS.items()}
#: the planing reading ftc_active's reconfigured law is designed with: one of PLANING_MODELS, or the nominal model's
RECONFIG_PLANING = {**PLANING_MODELS, "nominal": 3}
#: the planing reading of the estimator's model: one of RECONFIG_PLANING, or the law's (the nominal model's, and
#: reconfig.planing_model while ftc_active flies its reconfigured law)
ESTIMATOR_PLANING = {**RECONFIG_PLANING, "law": 4}
#: ftc_active's detection tests (docs/MODEL.md, "Active FTC" and "Fault detection under noise"): the residual
#: against a threshold (an ideal servo's), or a two-sided CUSUM on the residual against the servo model
FDI_TESTS = {"threshold": 0, "cusum": 1}
#: the CUSUM's default false-alarm figure: a mean of 1e9 samples between false alarms per actuator (1e6 s at 1 ms),
#: for white Gaussian residuals of std fdi.residual_std; fdi.cusum_threshold's default follows from it
#: (model/laws/monitor.py, :func:`cusum_threshold`)
CUSUM_FALSE_ALARM_SAMPLES = 1e9
#: Sources of the controller's reference (docs/MODEL.md, "References").
REFERENCE_KINDS = {"external": 0, "setpoint": 1, "step": 2, "ramp": 3, "sine": 4}
#: The two actuators of the actuator block, in the order of its inputs and outputs.
ACTUATORS = ("fin", "cavitator")


def _planing_spec(description: str) -> ParameterSpec:
    return ParameterSpec("planing_model", int, PLANING_MODELS["paper"], description, min=0, max=2,
                         choices=PLANING_MODELS)


# ---- Table 1 of the paper, plus rho (docs/MODEL.md) ----------------------------------------------
VEHICLE_SPECS: list[ParameterSpec] = [
    # bounds: generous physical ranges, so that the derived quantities of Eqs (2), (11), (12) stay finite
    ParameterSpec("g", float, 9.81, "Gravitational acceleration (Table 1)", "m/s2", min=0.0, max=100.0),
    ParameterSpec("m", float, 2.0, "Density ratio rho_b/rho of vehicle to water (Table 1)", "1",
                  min=0.01, max=100.0),
    ParameterSpec("R_n", float, 0.0191, "Cavitator radius (Table 1)", "m", min=1e-4, max=10.0),
    ParameterSpec("R", float, 0.0508, "Vehicle radius of the cylindrical body (Table 1)", "m", min=1e-4, max=10.0),
    ParameterSpec("L", float, 1.8, "Vehicle length (Table 1)", "m", min=1e-3, max=1000.0),
    ParameterSpec("C_x0", float, 0.82, "Cavitator drag coefficient at zero angle of attack (Table 1)", "1",
                  min=1e-3, max=10.0),
    ParameterSpec("n", float, 0.5, "Effectiveness of the fins relative to the cavitator (Table 1)", "1",
                  min=0.0, max=100.0),
    ParameterSpec("V", float, 75.0, "Forward speed, constant (Table 1)", "m/s", min=0.1, max=10000.0),
    ParameterSpec("sigma", float, 0.03, "Cavitation number (Table 1)", "1", min=1e-6),
    ParameterSpec("rho", float, 1000.0, "Water density (not in the paper; docs/MODEL.md)", "kg/m3",
                  min=1.0, max=1e5),
]

# ---- the plant's own options and initial state ---------------------------------------------------
PLANT_OPTION_SPECS: list[ParameterSpec] = [
    _planing_spec("Planing force reading: 0 = paper (Eq 9 as printed), 1 = restoring (Dzielski-Kurdila), 2 = off"),
    ParameterSpec("substeps", int, 1, "RK4 sub-steps per communication step", min=1, max=100000),
    ParameterSpec("z0", float, 0.0, "Initial depth z (positive down)", "m"),
    ParameterSpec("theta0", float, 0.0, "Initial pitch angle theta", "rad", min=-math.pi / 2, max=math.pi / 2),
    ParameterSpec("w0", float, 0.0, "Initial body-z velocity w", "m/s"),
    ParameterSpec("q0", float, 0.0, "Initial pitch rate q", "rad/s"),
]

#: the region in which the model (1)-(15) means anything (docs/MODEL.md, "Envelope")
ENVELOPE_SPECS: list[ParameterSpec] = [
    ParameterSpec("envelope.immersion_ratio", float, 2.0, "Largest immersion h of the tail in the cavity wall, as a "
                  "multiple of the body radius R (Eqs 9, 13; 2 = the whole tail diameter outside the cavity)", "1",
                  min=0.0, min_exclusive=True, allow_inf=True),
    ParameterSpec("envelope.attack_angle_max", float, 0.17453292519943295, "Largest body angle of attack "
                  "atan(|w|/V) for which the steady axisymmetric cavity of Eqs (11)-(12) holds (default 10 deg)",
                  "rad", min=0.0, min_exclusive=True, max=1.5707963267948966),
    ParameterSpec("envelope.depth_max", float, math.inf, "Largest |z|: beyond it the vehicle has lost its depth and "
                  "the run ends with that outcome, its time and depth (inf = no limit)", "m", min=0.0,
                  min_exclusive=True, allow_inf=True),
]

# ---- the controller: law, gains and initial adaptive values of Section 4 ---------------------------
GAIN_SPECS: list[ParameterSpec] = [
    ParameterSpec("law", int, LAWS["ftc"], "Control law: " + ", ".join(f"{code} = {what}" for code, what in
                                                                     LAW_DECLARATIONS.values()),
                  min=0, max=len(LAWS) - 1, choices=LAWS),
    ParameterSpec("kappa1_1", float, 20.0, "Virtual-control gain kappa1, force channel (Eq 23)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("kappa1_2", float, 20.0, "Virtual-control gain kappa1, moment channel (Eq 23)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("kappa2_1", float, 4.0, "Feedback gain kappa2, force channel (Eqs 25, 31)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("kappa2_2", float, 4.0, "Feedback gain kappa2, moment channel (Eqs 25, 31)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("lambda", float, 2.0, "Adaptation gain lambda (Eq 32)", "1/s", min=0.0, min_exclusive=True),
    ParameterSpec("gamma", float, 2.0, "Decay rate gamma of the adaptive gain epsilon (Eq 32)", "1/s", min=0.0),
    ParameterSpec("epsilon0", float, 20.0, "Initial adaptive gain epsilon(0) (Eq 32)", "1/s",
                  min=0.0, min_exclusive=True),
    ParameterSpec("rho_hat0_1", float, 10.0, "Initial uncertainty-bound estimate rho_hat_1(0) (Eq 32)", "m/s2",
                  min=0.0),
    ParameterSpec("rho_hat0_2", float, 2.0, "Initial uncertainty-bound estimate rho_hat_2(0) (Eq 32)", "rad/s2",
                  min=0.0),
    ParameterSpec("boundary_layer", float, 0.0, "Boundary layer phi of sign(e2) in (31); 0 = the paper's "
                  "sign function", "1", min=0.0),
    ParameterSpec("filter_bandwidth", float, math.inf, "Bandwidth omega_f of the command filter of ftc_constrained "
                  "(inf = the magnitude and rate limits only)", "rad/s", min=0.0, min_exclusive=True, allow_inf=True),
    ParameterSpec("prefilter_bandwidth", float, math.inf, "Bandwidth omega_r of the reference prefilter: the law "
                  "tracks a depth that leaves the measured depth and vertical speed at the first sample and follows "
                  "the reference through (s + omega_r)^3 (inf = the reference as given)", "rad/s", min=0.0,
                  min_exclusive=True, allow_inf=True),
]
#: ftc_active's monitor thresholds and its reconfigured law's LQR weights (model/laws/ftc_active.py, docs/MODEL.md)
ACTIVE_SPECS: list[ParameterSpec] = [
    ParameterSpec("fdi.residual_threshold", float, 0.008726646259971648, "ftc_active: residual |reported position "
                  "- previous command| above which an actuator's fault is detected (default 0.5 deg)", "rad",
                  min=0.0, min_exclusive=True),
    ParameterSpec("fdi.motion_threshold", float, 0.01, "ftc_active: position rate below which a detected actuator "
                  "counts as still (locked)", "rad/s", min=0.0),
    ParameterSpec("fdi.persistence", float, 0.02, "ftc_active: how long an actuator must be detected and still "
                  "before it is isolated as locked", "s", min=0.0),
    ParameterSpec("fdi.release_threshold", float, 0.008726646259971648, "ftc_active: movement away from the lock "
                  "angle that returns the law to normal (default 0.5 deg)", "rad", min=0.0, min_exclusive=True),
    ParameterSpec("reconfig.weight_depth", float, 30.0, "ftc_active, one actuator locked: LQR weight of the depth "
                  "error", "1/m2", min=0.0),
    ParameterSpec("reconfig.weight_integral", float, 120.0, "ftc_active, one actuator locked: LQR weight of the "
                  "integral of the depth error (of the pitch error when holding the attitude)", "1", min=0.0),
    ParameterSpec("reconfig.weight_pitch", float, 10.0, "ftc_active, one actuator locked: LQR weight of the pitch "
                  "error", "1/rad2", min=0.0),
    ParameterSpec("reconfig.weight_rates", float, 1.0, "ftc_active, one actuator locked: LQR weight of the pitch "
                  "rate (a tenth of it on the body-z velocity error)", "s2/rad2", min=0.0),
    ParameterSpec("reconfig.weight_input", float, 30.0, "ftc_active, one actuator locked: LQR weight of the free "
                  "actuator's deflection", "1/rad2", min=0.0, min_exclusive=True),
    ParameterSpec("reconfig.wall_lead", float, 0.5, "ftc_active, cavitator locked: lead time of the vertical speed "
                  "in the choice of wall, e = z - z_d + lead z'", "s", min=0.0),
    ParameterSpec("reconfig.wall_band", float, 0.02, "ftc_active, cavitator locked: the law changes walls when e "
                  "leaves +-this on the side the current wall makes worse", "m", min=0.0),
    ParameterSpec("fdi.test", int, FDI_TESTS["threshold"], "ftc_active: detection test, 0 = threshold (|residual| "
                  "above fdi.residual_threshold: an ideal servo's exact positions), 1 = cusum (a two-sided CUSUM on "
                  "the residual against the servo model, for noisy and lagging positions)", min=0, max=1,
                  choices=FDI_TESTS),
    ParameterSpec("fdi.residual_std", float, 8.726646259971648e-4, "ftc_active, cusum: standard deviation of the "
                  "residual of a healthy servo (its position sensor's noise, resolution and deadband; default 0.05 "
                  "deg)", "rad", min=0.0, min_exclusive=True),
    ParameterSpec("fdi.cusum_drift", float, 1.0, "ftc_active, cusum: reference value nu of the CUSUM, in units "
                  "of fdi.residual_std (half the smallest mean shift detected at once)", "1", min=0.0),
    ParameterSpec("fdi.cusum_threshold", float, 9.888780101921844, "ftc_active, cusum: alarm threshold h of the "
                  "CUSUM, in units of fdi.residual_std; the default gives 1e9 samples between false alarms per "
                  "actuator with nu = 1 (Siegmund's approximation, docs/MODEL.md)", "1", min=0.0,
                  min_exclusive=True),
    ParameterSpec("fdi.still_band", float, 6.1086523819801535e-3, "ftc_active, cusum: after an alarm, an actuator "
                  "whose reported position stays within +-this of its value at the alarm through fdi.persistence, "
                  "the servo model ending farther than this from it, is locked; one that moves more than twice "
                  "this, slower than the rate believed and less far than the model, is slow (default 0.35 deg)",
                  "rad", min=0.0, min_exclusive=True),
    ParameterSpec("reconfig.planing_model", int, RECONFIG_PLANING["nominal"], "ftc_active, one actuator locked: "
                  "planing force reading of the model the reconfigured law is designed on: 0 = paper, 1 = restoring, "
                  "2 = off, 3 = the nominal model's (nominal.planing_model)", min=0, max=3, choices=RECONFIG_PLANING),
    ParameterSpec("fdi.servo_tolerance", float, 0.2, "ftc_active, cusum: how well the servo's dynamics are known: "
                  "the residual's spread grows by this fraction of the servo model's distance to its command "
                  "(0.2: natural frequency and damping known to about 20 %)", "1", min=0.0),
]
#: ftc_active's parameters that only the sequential test (fdi.test = cusum) reads, and the choice of test
SEQUENTIAL_TEST_PARAMETERS = ("fdi.test", "fdi.residual_std", "fdi.cusum_drift", "fdi.cusum_threshold",
                              "fdi.still_band", "fdi.servo_tolerance")
#: the robust adaptation of ftc_constrained and ftc_active (docs/MODEL.md, "Bounded adaptation"): projection of
#: rho_hat onto [0, rho_max], a leakage that does not vanish, a dead zone on |v2|; the defaults give (32) as printed
ADAPTATION_SPECS: list[ParameterSpec] = [
    ParameterSpec("adaptation.rho_max_1", float, math.inf, "ftc_constrained/ftc_active: projection bound of "
                  "rho_hat_1, rho_hat_1 kept in [0, rho_max_1] (inf = none)", "m/s2", min=0.0, min_exclusive=True,
                  allow_inf=True),
    ParameterSpec("adaptation.rho_max_2", float, math.inf, "ftc_constrained/ftc_active: projection bound of "
                  "rho_hat_2, rho_hat_2 kept in [0, rho_max_2] (inf = none)", "rad/s2", min=0.0,
                  min_exclusive=True, allow_inf=True),
    ParameterSpec("adaptation.leakage", float, 0.0, "ftc_constrained/ftc_active: leakage sigma_0 added to "
                  "epsilon(t) of (32), rho_hat' = lambda D(|v2|) - (epsilon(t) + sigma_0) rho_hat: it does not decay "
                  "(0 = (32) as printed)", "1/s", min=0.0),
    ParameterSpec("adaptation.dead_zone_1", float, 0.0, "ftc_constrained/ftc_active: dead zone of the adaptation, "
                  "D(|v2_1|) = max(|v2_1| - dead_zone_1, 0) (0 = none)", "m/s", min=0.0),
    ParameterSpec("adaptation.dead_zone_2", float, 0.0, "ftc_constrained/ftc_active: dead zone of the adaptation, "
                  "D(|v2_2|) = max(|v2_2| - dead_zone_2, 0) (0 = none)", "rad/s", min=0.0),
]
#: the actuator limits the ftc_constrained law believes in, per actuator (a scenario defaults them to the
#: actuator block's u_max and rate_limit.rate)
LIMIT_SPECS: list[ParameterSpec] = [
    ParameterSpec("u_max", float, math.inf, "Magnitude limit the ftc_constrained law keeps its command within "
                  "(inf = none)", "rad", min=0.0, min_exclusive=True, allow_inf=True),
    ParameterSpec("rate", float, math.inf, "Rate limit the ftc_constrained law keeps its command within "
                  "(inf = none)", "rad/s", min=0.0, min_exclusive=True, allow_inf=True),
    ParameterSpec("natural_frequency", float, math.inf, "Servo natural frequency the constrained laws believe in: "
                  "their compensator and ftc_active's monitor run this servo model (inf = an ideal servo)", "rad/s",
                  min=0.0, min_exclusive=True, allow_inf=True),
    ParameterSpec("damping", float, 0.7, "Servo damping ratio the constrained laws believe in", "1", min=0.0,
                  min_exclusive=True, max=10.0),
]
#: the controller's nominal model (16)-(17) beyond Table 1
NOMINAL_OPTION_SPECS: list[ParameterSpec] = [
    _planing_spec("Planing force reading of the feed-forward F_p_bar: 0 = paper, 1 = restoring, 2 = off"),
]

# ---- the built-in reference generator --------------------------------------------------------------
REFERENCE_SPECS: list[ParameterSpec] = [
    ParameterSpec("kind", int, REFERENCE_KINDS["setpoint"],
                  "Reference source: 0 = external (inputs), 1 = setpoint, 2 = step, 3 = ramp, 4 = sine",
                  min=0, max=4, choices=REFERENCE_KINDS),
    ParameterSpec("z", float, 0.0, "Set-point (or base) depth z_d", "m"),
    ParameterSpec("theta", float, 0.0, "Set-point pitch theta_d (setpoint and step)", "rad",
                  min=-math.pi / 2, max=math.pi / 2),
    ParameterSpec("w", float, 0.0, "Set-point body-z velocity w_d", "m/s"),
    ParameterSpec("q", float, 0.0, "Set-point pitch rate q_d (setpoint and step)", "rad/s"),
    ParameterSpec("time", float, 0.0, "Time of the step, or start of the ramp", "s"),
    ParameterSpec("z_final", float, 0.0, "Depth after the step", "m"),
    ParameterSpec("rate", float, 0.0, "Depth rate of the ramp", "m/s"),
    ParameterSpec("amplitude", float, 1.0, "Depth amplitude of the sine", "m"),
    ParameterSpec("omega", float, 1.0, "Angular frequency of the sine", "rad/s", min=0.0),
    ParameterSpec("phase", float, 0.0, "Phase of the sine", "rad"),
]


# ---- one actuator of the actuator block (Eqs 18, 41, 42 and the faults of docs/MODEL.md) -------------
def _window_specs(what: str) -> list[ParameterSpec]:
    return [
        ParameterSpec("enabled", bool, False, f"Enable the {what}"),
        ParameterSpec("onset", float, 0.0, f"Onset time of the {what}", "s", window_flag="enabled"),
        ParameterSpec("end", float, math.inf, f"End time of the {what} (inf = permanent)", "s", allow_inf=True,
                      window_flag="enabled"),
    ]


def _oscillation_specs(what: str, unit: str, offset: float) -> list[ParameterSpec]:
    return [
        ParameterSpec("offset", float, offset, f"Constant part of the {what}", unit),
        ParameterSpec("amplitude", float, 0.0, f"Amplitude of the periodic part of the {what}", unit),
        ParameterSpec("omega", float, 0.0, f"Angular frequency of the periodic part of the {what}", "rad/s", min=0.0),
        ParameterSpec("phase", float, 0.0, f"Phase of the periodic part of the {what}", "rad"),
    ]


#: a generic fault window (the defaults of :class:`~.faults.Window`)
WINDOW_SPECS: list[ParameterSpec] = _window_specs("fault")
#: a generic oscillation offset + amplitude f(omega t + phase) (the defaults of :class:`~.faults.Oscillation`)
OSCILLATION_SPECS: list[ParameterSpec] = _oscillation_specs("fault", "1", 0.0)

ACTUATOR_SPECS: list[ParameterSpec] = (
    [ParameterSpec("u_max", float, math.inf, "Saturation limit |delta| <= u_max (Eq 18; inf = none)", "rad",
                   min=0.0, min_exclusive=True, allow_inf=True)]
    + prefixed("rate_limit", [
        # enabled by default, unlike the faults: a scenario that gives a rate means it (a rate of inf limits nothing)
        ParameterSpec("enabled", bool, True, "Enable the rate limit (a rate of inf limits nothing); from the "
                      "start it is a property of the actuator, with a later onset a fault (a slower actuator)"),
        ParameterSpec("rate", float, math.inf, "Maximum deflection rate (inf = none)", "rad/s",
                      min=0.0, min_exclusive=True, allow_inf=True),
        ParameterSpec("onset", float, 0.0, "Onset time of the rate limit", "s", window_flag="enabled"),
        ParameterSpec("end", float, math.inf, "End time of the rate limit (inf = permanent)", "s", allow_inf=True,
                      window_flag="enabled"),
    ])
    + prefixed("effectiveness", _window_specs("multiplicative fault g(t) = offset + amplitude cos(omega t + phase) "
                                               "(Eqs 18, 41)")
                + _oscillation_specs("effectiveness g", "1", 1.0))
    + prefixed("bias", _window_specs("additive fault d(t) = offset + amplitude sin(omega t + phase) (Eqs 18, 42)")
                + _oscillation_specs("additive fault d", "rad", 0.0))
    + prefixed("servo", [
        # the servo behind the fault stage (docs/MODEL.md, "Servo"): inf = ideal, the position reaches the
        # saturated, rate-limited command at the sample, which every scenario before the servo flew
        ParameterSpec("natural_frequency", float, math.inf, "Servo position loop: natural frequency omega_n of "
                      "p'' = omega_n^2 (sat(u) - p) - 2 zeta omega_n p', its speed within rate_limit.rate and its "
                      "position within u_max (inf = ideal: the position reaches the command at the sample, as it "
                      "does when omega_n h > 100)", "rad/s", min=0.0, min_exclusive=True, allow_inf=True),
        ParameterSpec("damping", float, 0.7, "Servo position loop: damping ratio zeta (with a finite "
                      "natural_frequency)", "1", min=0.0, min_exclusive=True, max=10.0),
        ParameterSpec("sensor.noise_std", float, 0.0, "Servo position sensor: standard deviation of the Gaussian "
                      "noise of the reported position (0 = none)", "rad", min=0.0),
        ParameterSpec("sensor.seed", int, 0, "Servo position sensor: seed of its noise sequence (the same seed "
                      "gives the same draws in every engine and importer)", min=0, max=2147483647),
        ParameterSpec("sensor.quantization", float, 0.0, "Servo position sensor: resolution; the reported position "
                      "rounded to the nearest multiple (0 = none)", "rad", min=0.0),
        ParameterSpec("sensor.deadband", float, 0.0, "Servo position sensor: deadband; the reported position "
                      "changes only when the sensed one leaves it by more than this (0 = none)", "rad", min=0.0),
    ])
    + prefixed("stuck", _window_specs("stuck-actuator fault") + [
        ParameterSpec("hold", bool, True, "Stuck at the position at onset (true) or at stuck.angle (false)"),
        ParameterSpec("angle", float, 0.0, "Angle the actuator is stuck at when hold is false", "rad"),
    ])
)


# ---- the sensor block (beyond the paper; docs/MODEL.md, "Sensor faults") ----------------------------
#: the measured signals of the sensor block, in the order of its inputs and outputs, with their units
SENSOR_SIGNALS = {"z": "m", "theta": "rad", "w": "m/s", "q": "rad/s"}
#: the units of a drift rate of each signal
_DRIFT_UNITS = {"m": "m/s", "rad": "rad/s", "m/s": "m/s2", "rad/s": "rad/s2", "1": "1/s"}


def sensor_fault_specs(unit: str) -> list[ParameterSpec]:
    """The sensor of one measured signal whose unit is ``unit`` (model/sensors.py): whether it is measured, its
    sample period and delay, its faults in the order applied, and its quantization (docs/MODEL.md, "Sensor
    faults")."""
    return (
        [ParameterSpec("measured", bool, True, "Whether the signal is measured: false = not measured, the measured "
                       "value 0.0 at every sample (it carries no information)"),
         ParameterSpec("period", float, 0.0, "Sample period T: a new sample at the first communication point at or "
                       "after start + j T (j = 0, 1, ...), held until the next (0 = a sample at every communication "
                       "point)", "s", min=0.0),
         ParameterSpec("delay", float, 0.0, "Transport delay: the sample taken at t measures the true value at "
                       "t - delay (the latest received at a communication point up to then)", "s", min=0.0)]
        + prefixed("scale", _window_specs("scale fault: measured = factor * true")
                 + [ParameterSpec("factor", float, 1.0, "Scale factor of the measured value", "1")])
        + prefixed("bias", _window_specs("sensor bias: measured += offset + amplitude sin(omega t + phase)")
                   + _oscillation_specs("sensor bias", unit, 0.0))
        + prefixed("drift", _window_specs("sensor drift: measured += rate (t - onset)")
                   + [ParameterSpec("rate", float, 0.0, "Drift rate of the measured value", _DRIFT_UNITS[unit])])
        + prefixed("noise", _window_specs("sensor noise: measured += std n, n standard normal, reproducible "
                                          "from seed")
                   + [ParameterSpec("std", float, 0.0, "Standard deviation of the Gaussian noise", unit, min=0.0),
                      ParameterSpec("seed", int, 0, "Seed of the noise sequence: the same seed gives the same draws "
                                    "in every engine and importer", min=0, max=2147483647)])
        + prefixed("freeze", _window_specs("frozen sensor: the measured value holds the value it had at onset"))
        + [ParameterSpec("quantization", float, 0.0, "Quantization step: the measured value, after the faults, "
                         "rounded to the nearest multiple, step floor(m / step + 0.5) (0 = none)", unit, min=0.0)]
    )


#: one signal's sensor with a neutral unit (the defaults of :class:`~.sensors.SignalFaults` and
#: :class:`~.sensors.SignalSampling`)
SENSOR_FAULT_SPECS: list[ParameterSpec] = sensor_fault_specs("1")


# ---- the controller's state estimator (beyond the paper; docs/MODEL.md, "State estimation") -------------
#: the noise std the estimator assumes per measured signal, by default the sensor suite of realistic_sensors
_ESTIMATOR_STD = {"z": 0.01, "theta": 1.7453292519943296e-3, "w": 0.05, "q": 3.490658503988659e-3}


def _estimator_signal_specs(signal: str, unit: str) -> list[ParameterSpec]:
    return prefixed(signal, [
        ParameterSpec("measured", bool, True, f"The estimator's belief: {signal} is measured (a scenario takes "
                      f"sensors.{signal}.measured by default)"),
        ParameterSpec("period", float, 0.0, f"The estimator's belief: sample period of the {signal} sensor (0 = "
                      f"every sample; a scenario takes sensors.{signal}.period by default)", "s", min=0.0),
        ParameterSpec("delay", float, 0.0, f"The estimator's belief: transport delay of the {signal} sensor (a "
                      f"scenario takes sensors.{signal}.delay by default)", "s", min=0.0),
        ParameterSpec("std", float, _ESTIMATOR_STD[signal], f"The estimator's belief: noise standard deviation of "
                      f"the {signal} sensor (its measurement covariance R)", unit, min=0.0, min_exclusive=True),
        ParameterSpec("initial", float, 0.0, f"Initial estimate of {signal} when it is not measured (a measured "
                      f"signal starts at its first measurement)", unit),
    ])


ESTIMATOR_SPECS: list[ParameterSpec] = (
    [ParameterSpec("enabled", bool, False, "The laws fly on the state estimator's estimates instead of the measured "
                   "signals (docs/MODEL.md, \"State estimation\")")]
    + [spec for signal, unit in SENSOR_SIGNALS.items() for spec in _estimator_signal_specs(signal, unit)]
    + [ParameterSpec("accel_noise_w", float, 0.1, "Process noise of the estimator's model: variance rate of the "
                     "error of w' (white)", "m2/s3", min=0.0),
       ParameterSpec("accel_noise_q", float, 0.1, "Process noise of the estimator's model: variance rate of the "
                     "error of q' (white)", "rad2/s3", min=0.0),
       ParameterSpec("disturbance_w", float, 1.0, "Process noise of the estimator's model: variance rate of the "
                     "derivative of the heave disturbance d_w (a random walk)", "m2/s5", min=0.0),
       ParameterSpec("planing_model", int, ESTIMATOR_PLANING["nominal"], "Planing force reading of the estimator's "
                     "model: 0 = paper, 1 = restoring, 2 = off, 3 = the nominal model's (nominal.planing_model), 4 = "
                     "the law's (the nominal model's, and ftc_active's reconfig.planing_model while it flies its "
                     "reconfigured law)", min=0, max=4, choices=ESTIMATOR_PLANING),
       ParameterSpec("feedforward", bool, True, "The constrained laws take the estimated disturbances d_w, d_q as "
                     "known accelerations (false: the estimates only)"),
       ParameterSpec("disturbance_q", float, 1.0, "Process noise of the estimator's model: variance rate of the "
                     "derivative of the pitch disturbance d_q (a random walk)", "rad2/s5", min=0.0)]
)

_TABLES = {id(specs): spec_table(specs) for specs in
           (VEHICLE_SPECS, PLANT_OPTION_SPECS, ENVELOPE_SPECS, GAIN_SPECS, ACTIVE_SPECS, ADAPTATION_SPECS,
            LIMIT_SPECS, NOMINAL_OPTION_SPECS, REFERENCE_SPECS, WINDOW_SPECS, OSCILLATION_SPECS, ACTUATOR_SPECS,
            SENSOR_FAULT_SPECS, ESTIMATOR_SPECS)}


def default(specs: list[ParameterSpec], name: str) -> Any:
    """The declared default of parameter ``name`` in ``specs``; an enumeration's default is given by its name."""
    spec = _TABLES[id(specs)][name]
    return spec.choice_name(spec.default) if spec.choices is not None else spec.default


def default_field(specs: list[ParameterSpec], name: str) -> Any:
    """A dataclass field whose default is the declared default of ``name`` in ``specs``."""
    return field(default=default(specs, name))

