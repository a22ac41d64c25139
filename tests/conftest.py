"""Shared test helpers."""

import numpy as np
import pytest
from scipy.signal import place_poles

from hfv_gym import linear_model, make_params

_A, _B = linear_model(make_params())
#: A pole-placement state feedback on the nominal plant: keeps test episodes alive.
GAIN = place_poles(_A, _B, [-4.0, -5.0, -6.0]).gain_matrix[0]


def stabilising_action(obs: np.ndarray) -> np.ndarray:
    """Regulate [alpha, q, theta - theta_c] to zero from observations (deg), (n, 1) actions."""
    obs = np.atleast_2d(obs).astype(float)
    e = np.deg2rad(np.stack([obs[:, 0], obs[:, 1], obs[:, 2] - obs[:, 5]], axis=1))
    u = -(e @ GAIN)
    return np.clip(u / np.deg2rad(10.0), -1, 1)[:, None].astype(np.float32)


@pytest.fixture
def numba_threads():
    """Restore numba's thread count after a test that sets it; yields numba's own count."""
    import numba

    before = numba.get_num_threads()
    yield numba.config.NUMBA_NUM_THREADS
    numba.set_num_threads(before)
