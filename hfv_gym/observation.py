"""The observation every policy sees, classical or learned: its layout, scaling and decoding.

One layout for all controllers, so none sees more than another. Angles and angular rates are in
degrees (deg/s, deg/s^2) to keep learned policies' inputs of order one; ``dS`` is in units of
``dS_max`` and the previous elevator deflection in units of the position limit (it equals the
previous action after the limits). The rate estimates are backward differences of the measured
(noisy) states, zero at reset: measurable quantities that let a policy infer the disturbance.

==== ================ ============ =====================================================
idx  name             unit         meaning
==== ================ ============ =====================================================
0    alpha            deg          measured angle of attack (deviation from trim)
1    q                deg/s        measured pitch rate
2    theta            deg          measured pitch angle (deviation from trim)
3    alpha_c          deg          reference for alpha (0 where alpha is not tracked)
4    q_c              deg/s        reference for q (0 where q is not tracked)
5    theta_c          deg          reference for theta
6-8  e_alpha..e_theta deg, deg/s   tracking errors ``x - x_c`` on tracked channels, else 0
9    alpha_rate       deg/s        ``(alpha_k - alpha_{k-1}) / dt`` of the measurements
10   q_rate           deg/s^2      ``(q_k - q_{k-1}) / dt``
11   theta_rate       deg/s        ``(theta_k - theta_{k-1}) / dt``
12   dS               1            variable-structure area change / dS_max (eq 80, known)
13   elevator_prev    1            the last command after the limits / position limit
14-16 tracked_*       1            1 where the task tracks alpha, q, theta, else 0
17   elevator         1            measured deflection / position limit (v1; a position
                                   sensor with the measurements' delay and no noise)
==== ================ ============ =====================================================

Entries 0-2 and 17 are ``sensor_delay_steps`` steps old. With the ideal elevator (which
applies the command at once) entry 17 equals entry 13 where there is no delay. HFV-v0's
observation is entries 0-16.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hfv_gym.layouts import OBSERVATION, OBSERVATION_V0_SIZE

#: The entries' names, in order (HFV-v1); HFV-v0's are the first ``OBSERVATION_V0_SIZE``.
OBSERVATION_LABELS = OBSERVATION.names
OBSERVATION_V0_LABELS = OBSERVATION_LABELS[:OBSERVATION_V0_SIZE]
N_OBS = len(OBSERVATION_LABELS)
RAD_TO_DEG = 180.0 / math.pi
#: Half-width of the observation box: generous bounds, never reached in flight.
OBS_BOUND = 1.0e4


class Measurement(NamedTuple):
    """A decoded observation in SI units; every field has leading batch dimensions ``...``."""

    x: np.ndarray  # (..., 3) measured [alpha, q, theta], rad, rad/s, rad
    x_c: np.ndarray  # (..., 3) references, rad, rad/s, rad
    e: np.ndarray  # (..., 3) tracking errors on tracked channels, SI
    x_rate: np.ndarray  # (..., 3) backward-difference rates, rad/s, rad/s^2, rad/s
    dS: np.ndarray  # (...,) area change, m^2
    elevator_prev: np.ndarray  # (...,) the last command after the limits, rad
    tracked: np.ndarray  # (..., 3) bool
    elevator: np.ndarray  # (...,) measured deflection, rad (v0: the last command: the ideal
    #                       elevator, undelayed, applies it)


def decode(obs: np.ndarray, dS_max: float, elevator_limit: float) -> Measurement:
    """Turn observations of shape ``(18,)`` or ``(n, 18)`` (v1; or v0's 17) into SI units.

    Raises ``ValueError`` naming the problem for a wrong shape or a non-finite entry.
    """
    obs = np.asarray(obs, dtype=float)
    if obs.ndim not in (1, 2) or obs.shape[-1] not in (N_OBS, OBSERVATION_V0_SIZE):
        raise ValueError(f"observation must have shape ({N_OBS},) or (n, {N_OBS}) (v0: "
                         f"{OBSERVATION_V0_SIZE}), got {obs.shape}")  # fmt: skip
    if not np.isfinite(obs).all():
        bad = np.argwhere(~np.isfinite(obs))[0]
        raise ValueError(
            f"observation has a non-finite entry {obs[tuple(bad)]!r} at index {bad.tolist()}"
        )
    d = 1.0 / RAD_TO_DEG
    return Measurement(
        x=obs[..., 0:3] * d,
        x_c=obs[..., 3:6] * d,
        e=obs[..., 6:9] * d,
        x_rate=obs[..., 9:12] * d,
        dS=obs[..., 12] * dS_max,
        elevator_prev=obs[..., 13] * elevator_limit,
        tracked=obs[..., 14:17] > 0.5,
        elevator=(obs[..., 17] if obs.shape[-1] == N_OBS else obs[..., 13]) * elevator_limit,
    )
