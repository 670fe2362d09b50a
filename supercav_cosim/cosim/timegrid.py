"""Communication points: a fixed step that also hits every fault onset and end time exactly."""
from __future__ import annotations

import math
from typing import Iterable


def communication_points(start: float, stop: float, step: float, events: Iterable[float] = ()) -> list[float]:
    """start, start + h, ..., stop, with each event time in (start, stop) inserted.

    Grid points are computed as start + k h (no accumulated round-off).  A grid point within 1e-6 h of an
    event is replaced by the event, so an onset at 5 s on a 1 ms grid is the point 5.0 itself; otherwise
    the step before the event is shortened.  The last step may be shorter so that the grid ends at stop.
    """
    if not step > 0.0 or not stop > start:
        raise ValueError("need step > 0 and stop > start")
    snap = 1e-6 * step
    n = max(1, math.ceil((stop - start) / step - 1e-9))
    points = [start + k * step for k in range(n)] + [stop]
    for ev in sorted(set(events)):
        if not start < ev < stop:
            continue
        k = round((ev - start) / step)
        if abs(points[k] - ev) <= snap if k < len(points) else False:
            points[k] = ev
        else:
            points.append(ev)
    points = sorted(set(points))
    # a final point within snap of its predecessor is merged into stop
    if len(points) > 1 and points[-1] - points[-2] <= snap:
        del points[-2]
    return points
