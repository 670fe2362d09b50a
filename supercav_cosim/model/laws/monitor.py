"""ftc_active's monitor of each actuator (docs/MODEL.md, "Active FTC" and "Fault detection under noise"): the
threshold test on an ideal servo's exact positions (:func:`monitor_update`) and the sequential test on noisy,
lagging ones (:func:`sequential_update`, a CUSUM whose threshold follows from a stated false-alarm rate,
:func:`cusum_threshold`).  Pure functions of the monitor's memory (:class:`Monitor`); ftc_active
(model/laws/ftc_active.py) holds one per actuator.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from .active_config import ActiveConfig

#: a servo moving at less than this fraction of the believed rate through a run of detections is slow
SLOW_FRACTION = 0.95


class Monitor(NamedTuple):
    """One actuator's monitor between samples."""

    position: float | None = None        # the position reported at the previous sample
    suspect_since: float | None = None   # start of the run of samples detected and still
    locked: bool = False
    angle: float = 0.0                   # the lock angle, when locked
    residual: float = 0.0
    slow_since: float | None = None      # start of the run of samples detected and moving
    speed: float = 0.0                   # the fastest the servo moved during that run, rad/s
    rate: float = math.inf               # the servo's rate as the monitor has seen it (inf: as believed)
    # the sequential test (fdi.test = cusum): the two CUSUM statistics, in units of fdi.residual_std, and from an
    # alarm on, its time and what the reported position did since (its value then, the largest excursion from
    # it, the sum and count of the positions reported)
    cusum_up: float = 0.0
    cusum_down: float = 0.0
    alarm_since: float | None = None
    anchor: float = 0.0
    excursion: float = 0.0
    total: float = 0.0
    count: int = 0
    model_anchor: float = 0.0            # where the servo model had the servo at the alarm

    @property
    def slow(self) -> bool:
        """The servo isolated as slow: the monitor has seen a rate below the believed one."""
        return self.rate < math.inf


def monitor_update(m: Monitor, position: float, previous_command: float | None, t: float, dt: float,
                   cfg: ActiveConfig, believed_rate: float = math.inf) -> Monitor:
    """The monitor after the sample at t (see the module docstring); ``previous_command`` is None at the first
    sample (nothing to compare with); ``believed_rate`` is the rate limit the law believes in, rad/s."""
    residual = 0.0 if previous_command is None else abs(position - previous_command)
    if m.locked:
        if abs(position - m.angle) > cfg.release_threshold:
            return Monitor(position, residual=residual, rate=m.rate)
        return m._replace(position=position, residual=residual)
    if residual <= cfg.residual_threshold or m.position is None or dt <= 0.0:
        return Monitor(position, residual=residual, rate=m.rate)
    moved = abs(position - m.position)
    if moved <= cfg.motion_threshold * dt:   # detected and still: a lock once it lasts
        since = t if m.suspect_since is None else m.suspect_since
        locked = t - since >= cfg.persistence - 1e-9
        return Monitor(position, since, locked, position if locked else 0.0, residual, rate=m.rate)
    # detected and moving: slow once it lasts without ever reaching the believed rate
    since = t if m.slow_since is None else m.slow_since
    speed = max(m.speed, moved / dt)
    rate = m.rate
    if t - since >= cfg.persistence - 1e-9 and speed < SLOW_FRACTION * min(believed_rate, m.rate):
        rate = speed
    return Monitor(position, None, False, 0.0, residual, since, speed, rate)


#: Siegmund's correction of the CUSUM threshold for Gaussian increments (Siegmund 1985, "Sequential Analysis",
#: ch. X; Basseville & Nikiforov 1993, "Detection of Abrupt Changes", eq. 5.2.44)
SIEGMUND_CORRECTION = 1.166


def cusum_false_alarm_samples(threshold: float, drift: float) -> float:
    """Mean number of samples between false alarms of the two-sided CUSUM of :func:`sequential_update` on white
    N(0, 1) increments: half the one-sided run length of Siegmund's approximation,
    ARL+ = (exp(2 nu b) - 2 nu b - 1) / (2 nu^2), b = h + 1.166 (b^2 when nu = 0)."""
    b = threshold + SIEGMUND_CORRECTION
    if drift == 0.0:
        return b * b / 2.0
    x = 2.0 * drift * b
    return (math.expm1(x) - x) / (2.0 * drift * drift) / 2.0


def cusum_threshold(false_alarm_samples: float, drift: float) -> float:
    """The threshold h whose :func:`cusum_false_alarm_samples` is ``false_alarm_samples`` (bisection: it grows
    with h)."""
    lo, hi = 0.0, 1.0
    while cusum_false_alarm_samples(hi, drift) < false_alarm_samples:
        lo, hi = hi, 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if cusum_false_alarm_samples(mid, drift) < false_alarm_samples:
            lo = mid
        else:
            hi = mid
    return lo


def sequential_update(m: Monitor, position: float, expected: float | None, t: float, cfg: ActiveConfig,
                      believed_rate: float = math.inf, lag: float = 0.0) -> tuple[Monitor, bool]:
    """The monitor after the sample at t with the sequential test (fdi.test = cusum; docs/MODEL.md, "Fault
    detection under noise"), and whether the law's servo model starts again from the reported position.

    ``expected`` is where the law's servo model has the servo at the time of the report (None at the first
    sample), ``lag`` how far the model then was from the command it was moving to.  The residual r = position -
    expected, normalised by s = sqrt(fdi.residual_std^2 + (fdi.servo_tolerance lag)^2) (the sensor's noise, and
    a servo whose dynamics are known to within the tolerance: an error of the lag in proportion to it; the
    threshold selector of Emami-Naeini et al. 1988), feeds a two-sided CUSUM (Page 1954): g+ = max(0, g+ + r/s -
    nu), g- = max(0, g- - r/s - nu), an alarm when either exceeds h.  From the alarm, through fdi.persistence: a
    reported position that stays within fdi.still_band of its value at the alarm, the model more than the band
    away from it at the end, is a lock (at the mean of the positions reported); one that moved more than twice the
    band, slower than the rate believed, while the model moved further by more than twice the band, is a slow
    servo (the law is given the speed seen); anything else was a transient the model did not explain.  Each ends
    the alarm and the statistics start again; a lock, its release and a slow servo start the model again from the
    reported position."""
    if expected is None:
        return Monitor(position, rate=m.rate), False
    r = position - expected
    if m.locked:
        if abs(position - m.angle) > cfg.release_threshold:
            return Monitor(position, residual=abs(r), rate=m.rate), True
        return m._replace(position=position, residual=abs(r)), True
    spread = cfg.residual_std if lag == 0.0 else math.hypot(cfg.residual_std, cfg.servo_tolerance * lag)
    s = r / spread
    up = max(0.0, m.cusum_up + s - cfg.cusum_drift)
    down = max(0.0, m.cusum_down - s - cfg.cusum_drift)
    m = m._replace(position=position, residual=abs(r), cusum_up=up, cusum_down=down)
    if m.alarm_since is None:
        if max(up, down) <= cfg.cusum_threshold:
            return m, False
        return m._replace(alarm_since=t, anchor=position, excursion=0.0, total=position, count=1,
                          model_anchor=expected), False
    m = m._replace(excursion=max(m.excursion, abs(position - m.anchor)), total=m.total + position, count=m.count + 1)
    elapsed = t - m.alarm_since
    if elapsed < cfg.persistence - 1e-9:
        return m, False
    ended = Monitor(position, residual=abs(r), rate=m.rate)
    angle = m.total / m.count
    if m.excursion <= cfg.still_band and abs(expected - angle) > cfg.still_band:
        return ended._replace(locked=True, angle=angle), True
    moved = abs(position - m.anchor)
    speed = moved / elapsed if elapsed > 0.0 else math.inf
    # slow: it moved, slower than believed, and the model moved further by more than the band's width (a servo
    # that only lags more than the model does, its bandwidth off, moves as far: that is no slow servo)
    behind = abs(expected - m.model_anchor) - moved > 2.0 * cfg.still_band
    if moved > 2.0 * cfg.still_band and speed < SLOW_FRACTION * min(believed_rate, m.rate) and behind:
        return ended._replace(rate=speed), True
    return ended, False
