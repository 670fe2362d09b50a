"""The recording rule (supercav_cosim/cosim/observer.py), on hand-made rows: which values make row k, the last
row, a row cut short, and the columns picked out of each group; the engines record through it (the byte-identity
of the engines and loops is tests/test_cosim.py's and tests/test_stepper.py's)."""
import numpy as np
import pytest

from supercav_cosim.cosim.observer import Group, Observer, read_after_step


def _observer(grid=(0.0, 0.1, 0.2)):
    # group 0: a continuous component with two values, both recorded (columns 1 and 2); group 1: a sampled one
    # with three values, of which the third (column 3) and the first (column 4) are recorded
    groups = [Group(2, ((0, 1), (1, 2)), sampled=False), Group(3, ((2, 3), (0, 4)), sampled=True)]
    return Observer(list(grid), ["time", "c.a", "c.b", "s.z", "s.x"], groups)


def test_a_sampled_component_is_read_after_its_step_a_continuous_one_before():
    assert read_after_step(True) is True and read_after_step(False) is False


def test_rows_pick_each_groups_recorded_values_into_their_columns():
    obs = _observer()
    obs.observe(0, 0, (1.0, 2.0))
    obs.observe(0, 1, (10.0, 11.0, 12.0))
    obs.observe(1, 0, (3.0, 4.0))
    obs.observe(1, 1, (20.0, 21.0, 22.0))
    obs.final_row([(5.0, 6.0), (30.0, 31.0, 32.0)])
    tr = obs.trajectory()
    assert tr.columns == ["time", "c.a", "c.b", "s.z", "s.x"]
    assert tr.data.tolist() == [[0.0, 1.0, 2.0, 12.0, 10.0],
                                [0.1, 3.0, 4.0, 22.0, 20.0],
                                # the last row: the continuous group's latest values (5, 6); the sampled one's
                                # row before (its 22 and 20), not its latest (32, 30): it takes no sample there
                                [0.2, 5.0, 6.0, 22.0, 20.0]]


def test_a_row_cut_short_holds_the_previous_values_of_the_groups_not_reached():
    obs = _observer()
    obs.start(0, (-1.0, -2.0))
    obs.start(1, (-10.0, -11.0, -12.0))
    obs.observe(0, 0, (1.0, 2.0))
    obs.observe(0, 1, (10.0, 11.0, 12.0))
    obs.observe(1, 0, (3.0, 4.0))     # the step from 0.1 fails in group 1
    obs.fill(1)
    assert obs.trajectory(2).data.tolist() == [[0.0, 1.0, 2.0, 12.0, 10.0], [0.1, 3.0, 4.0, 12.0, 10.0]]


def test_a_first_row_cut_short_holds_the_values_after_initialisation():
    obs = _observer()
    obs.start(0, (-1.0, -2.0))
    obs.start(1, (-10.0, -11.0, -12.0))
    obs.observe(0, 0, (1.0, 2.0))
    obs.fill(0)
    assert obs.trajectory(1).data.tolist() == [[0.0, 1.0, 2.0, -12.0, -10.0]]


def test_observed_buffers_are_copied_when_observed():
    """The master hands the observer views of its ctypes buffers, which the next step overwrites."""
    obs = _observer()
    buffer = np.array([1.0, 2.0])
    obs.observe(0, 0, buffer)
    buffer[:] = (7.0, 8.0)
    obs.observe(1, 0, buffer)
    obs.observe(0, 1, (0.0, 0.0, 0.0))
    obs.observe(1, 1, (0.0, 0.0, 0.0))
    obs.final_row([buffer, (0.0, 0.0, 0.0)])
    assert obs.trajectory()["c.a"].tolist() == [1.0, 7.0, 7.0]


@pytest.mark.parametrize("rows", [1, 2, 3])
def test_a_trajectory_of_the_first_rows_has_their_times(rows):
    obs = _observer()
    for k in range(3):
        obs.observe(k, 0, (k, k))
        obs.observe(k, 1, (k, k, k))
    assert obs.trajectory(rows).time.tolist() == [0.0, 0.1, 0.2][:rows]
