"""Communication points hit every event exactly."""
import pytest

from supercav_cosim.cosim.timegrid import communication_points


def test_uniform_grid_without_accumulated_round_off():
    pts = communication_points(0.0, 20.0, 1e-3, [5.0])
    assert len(pts) == 20001
    assert pts[5000] == 5.0 and pts[-1] == 20.0
    assert max(abs(b - a - 1e-3) for a, b in zip(pts, pts[1:])) < 1e-12


def test_event_off_the_grid_is_inserted():
    pts = communication_points(0.0, 1.0, 0.1, [0.25])
    assert 0.25 in pts and len(pts) == 12
    assert pts[pts.index(0.25) - 1] == pytest.approx(0.2)


def test_last_step_is_shortened_to_end_at_stop():
    pts = communication_points(0.0, 1.05, 0.1)
    assert pts[-1] == 1.05 and pts[-2] == pytest.approx(1.0)


def test_events_outside_the_run_are_ignored():
    assert communication_points(0.0, 1.0, 0.5, [-1.0, 0.0, 1.0, 7.0]) == [0.0, 0.5, 1.0]
