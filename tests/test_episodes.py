"""The episode table's level views (hfv_gym.episodes.level_view)."""

import numpy as np
import pytest

from hfv_gym.episodes import PLANT_PIECES, SERVO_LEVELS, level_view
from hfv_gym.layouts import EPISODE


def test_a_level_view_is_the_fields_rows():
    n = 7
    E = np.arange(EPISODE.size * n, dtype=float).reshape(EPISODE.size, n)
    servo = level_view(E, SERVO_LEVELS, (2, 15))
    plant = level_view(E, PLANT_PIECES, (5, 6))
    assert servo.shape == (3, n, 2, 15) and plant.shape == (2, n, 5, 6)
    for level, (free, saturated) in enumerate(SERVO_LEVELS):
        assert np.array_equal(servo[level, :, 0], E[EPISODE.slice(free)].T)
        assert np.array_equal(servo[level, :, 1], E[EPISODE.slice(saturated)].T)
    for level, (field,) in enumerate(PLANT_PIECES):
        assert np.array_equal(plant[level].reshape(n, 30), E[EPISODE.slice(field)].T)
    servo[2, 3, 1, 14] = -1.0  # a view: writes land in the table
    assert E[EPISODE.slice("servo_saturated_fine"), 3][14] == -1.0


def test_a_level_view_refuses_fields_that_are_not_adjacent_or_equally_spaced():
    E = np.zeros((EPISODE.size, 2))
    with pytest.raises(ValueError, match="not adjacent"):
        level_view(E, (("phi", "servo_free"),), (2, 15))
    with pytest.raises(ValueError, match="not equally spaced"):
        level_view(E, (("phi",), ("phi_sub",), ("phi_fine",)), (5, 6))
