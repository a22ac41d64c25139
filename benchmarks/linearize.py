"""Any policy as a discrete linear controller at trim, by finite differences of its ``predict``.

One method for every policy, classical or learned, so that their margins are measured the same
way: the classical controllers are linear or linearizable in closed form, but NDI's inversion,
the adaptive laws and the observers' boundary layers would each need their own derivation;
the numerical linearization of the same ``predict`` the benchmark runs needs none, and the
closed form of the LQR controller checks it (``tests/test_margins.py``).

The controller, seen from the loop (the observation layout of :mod:`hfv_gym.observation`, at
zero noise and zero references, the tracked-channel mask of the design model, ``dS`` fixed)::

    m_k     = [x_k (3), x_{k-1} (3), u_{k-1}, delta_k]  what the observation is made of, SI
    s_{k+1} = F s_k + G m_k                             the policy's own state, if any
    u_k     = H s_k + D m_k                             command, rad (action x position limit)

``x_{k-1}`` and ``u_{k-1}`` enter through the observation's backward-difference rates and its
last command: memory the loop keeps for a memoryless policy too; ``delta_k`` is HFV-v1's
measured deflection (entry 17; a v0 policy, 17 entries, does not read it). The observation's
width is the one the policy accepts: HFV-v1's, else v0's. The policy's own state
is whatever ``predict`` returns as ``state`` (None, an array, or a tuple of arrays such as a
recurrent policy's hidden and cell states); its batch axis is found by calling ``predict`` on two
and on three observations. The operating point of that state is its fixed point at trim: the
state after at most ``SETTLE_STEPS`` calls (fewer once it stops changing) from a fresh start
(``episode_start`` true) on the trim observation, the previous deflection fed back; how far
from a fixed point it still is, and the deflection the policy commands at trim, are returned
with the model.

Steps: ``OBS_STEP`` (observation units: deg, deg/s, 1) and ``STATE_STEP`` relative to the
state's size, central differences, all perturbations in one batched ``predict`` call. Learned
policies compute in float32, so the steps are far above its resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hfv_gym.core import DesignModel
from hfv_gym.layouts import OBSERVATION, OBSERVATION_V0_SIZE
from hfv_gym.observation import N_OBS, RAD_TO_DEG

N_M = 8  # entries of m
ELEVATOR = OBSERVATION.at.elevator  # HFV-v1's measured deflection

OBS_STEP = 1e-3
STATE_STEP = 1e-4
SETTLE_STEPS = 300  # 3 s at dt = 0.01 s, at most
SETTLED = 1e-12  # relative change of the state at which it has reached its fixed point


@dataclass(frozen=True)
class LinearController:
    """``s+ = F s + G m, u = H s + D m`` (module docstring); ``m`` 8 entries, ``u`` rad."""

    F: np.ndarray  # (ns, ns)
    G: np.ndarray  # (ns, 8)
    H: np.ndarray  # (1, ns)
    D: np.ndarray  # (1, 8)
    dt: float  # s
    trim_deflection: float  # the deflection commanded at trim, rad
    state_residual: float  # max |s_{k+1} - s_k| at the operating point (0: a fixed point)


def trim_observation(
    design: DesignModel, dS: float, elevator_prev: float = 0.0, width: int = N_OBS
) -> np.ndarray:
    """The observation (``width`` entries) at trim, zero references, ``dS`` (m^2), last command
    (rad), which at rest is also the measured deflection."""
    obs = np.zeros(width)
    obs[12] = dS / design.params.dS_max
    obs[13] = elevator_prev / design.elevator_limit
    obs[14:17] = np.asarray(design.tracked, dtype=float)
    if width > ELEVATOR:
        obs[ELEVATOR] = obs[13]
    return obs


def observation_width(policy, design: DesignModel) -> int:
    """HFV-v1's observation width if the policy accepts it, else v0's (a ValueError of v0 too
    is the policy's own)."""
    try:
        policy.predict(trim_observation(design, 0.0)[None], state=None,
                       episode_start=np.ones(1, dtype=bool))  # fmt: skip
        return N_OBS
    except ValueError:
        policy.predict(trim_observation(design, 0.0, width=OBSERVATION_V0_SIZE)[None],
                       state=None, episode_start=np.ones(1, dtype=bool))  # fmt: skip
        return OBSERVATION_V0_SIZE


def observation_map(design: DesignModel, width: int = N_OBS) -> np.ndarray:
    """``d obs / d m`` (width, 8): how ``m = [x_k, x_{k-1}, u_{k-1}, delta_k]`` (SI) enters the
    observation."""
    T = np.zeros((width, N_M))
    I3 = np.eye(3) * RAD_TO_DEG
    T[0:3, 0:3] = I3  # measured state
    T[6:9, 0:3] = I3 * np.asarray(design.tracked, dtype=float)  # errors, zero references
    T[9:12, 0:3] = I3 / design.dt  # backward-difference rates
    T[9:12, 3:6] = -I3 / design.dt
    T[13, 6] = 1.0 / design.elevator_limit  # last command
    if width > ELEVATOR:
        T[ELEVATOR, 7] = 1.0 / design.elevator_limit  # measured deflection
    return T


def linearize(policy, design: DesignModel, dS: float = 0.0) -> LinearController:
    """The policy linearized at trim at area change ``dS`` (module docstring)."""
    limit = design.elevator_limit
    width = observation_width(policy, design)
    axes = _batch_axes(policy, trim_observation(design, dS, width=width))
    obs, state, a = _operating_point(policy, design, dS, axes, width)
    s0 = _flatten(state, axes)
    ns = s0.size
    # perturbation rows: observation entries, then state entries, each +h and -h
    obs_h, s_h = OBS_STEP, STATE_STEP * np.maximum(1.0, np.abs(s0))
    n = 2 * (width + ns)
    O = np.repeat(obs[None], n, axis=0)
    S = np.repeat(s0[None], n, axis=0)
    for j in range(width):
        O[2 * j, j] += obs_h
        O[2 * j + 1, j] -= obs_h
    for j in range(ns):
        r = 2 * (width + j)
        S[r, j] += s_h[j]
        S[r + 1, j] -= s_h[j]
    start = np.zeros(n, dtype=bool)
    action, new = policy.predict(O, state=_unflatten(S, state, axes), episode_start=start)
    u = np.asarray(action, dtype=float).reshape(n) * limit
    s_next = _flatten(new, axes, n) if ns else np.zeros((n, 0))
    steps = np.r_[np.full(width, 2 * obs_h), 2 * s_h]
    du = (u[0::2] - u[1::2]) / steps
    ds = (s_next[0::2] - s_next[1::2]) / steps[:, None]
    T = observation_map(design, width)
    _, s1 = policy.predict(obs[None], state=state, episode_start=np.zeros(1, dtype=bool))
    residual = float(np.max(np.abs(_flatten(s1, axes, 1)[0] - s0))) if ns else 0.0
    return LinearController(
        F=ds[width:].T.reshape(ns, ns),
        G=ds[:width].T @ T,
        H=du[width:][None],
        D=(du[:width] @ T)[None],
        dt=design.dt,
        trim_deflection=float(a * limit),
        state_residual=residual,
    )


def _operating_point(policy, design: DesignModel, dS: float, axes, width: int):
    """Trim observation, the policy's state at its fixed point there, and its action."""
    obs = trim_observation(design, dS, width=width)
    action, state = policy.predict(obs[None], state=None, episode_start=np.ones(1, dtype=bool))
    if axes is None:
        return obs, None, float(np.asarray(action).reshape(-1)[0])
    for _ in range(SETTLE_STEPS):
        u = float(np.asarray(action).reshape(-1)[0]) * design.elevator_limit
        obs = trim_observation(design, dS, u, width)
        action, new = policy.predict(obs[None], state=state,
                                     episode_start=np.zeros(1, dtype=bool))  # fmt: skip
        before, after = _flatten(state, axes, 1), _flatten(new, axes, 1)
        state = new
        if np.all(np.abs(after - before) <= SETTLED * (1.0 + np.abs(before))):
            break
    return obs, state, float(np.asarray(action).reshape(-1)[0])


def _parts(state) -> list[np.ndarray]:
    """The arrays of a state: None, an array, or (nested) tuples of them (a residual agent's
    ``(controller_state, model_state)``)."""
    if state is None:
        return []
    if isinstance(state, (tuple, list)):
        return [p for part in state for p in _parts(part)]
    return [np.asarray(state)]


def _rebuild(like, arrays):
    """``like``'s structure with its arrays replaced, in order, by those of the iterator."""
    if like is None:
        return None
    if isinstance(like, (tuple, list)):
        return type(like)(_rebuild(part, arrays) for part in like)
    return next(arrays)


def _batch_axes(policy, obs: np.ndarray) -> list[int] | None:
    """The batch axis of each array of the policy's state (None: a memoryless policy)."""
    shapes = []
    for n in (2, 3):
        _, state = policy.predict(np.repeat(obs[None], n, axis=0), state=None,
                                  episode_start=np.ones(n, dtype=bool))  # fmt: skip
        shapes.append([p.shape for p in _parts(state)])
    if not shapes[0]:
        return None
    axes = []
    for two, three in zip(*shapes):
        diff = [k for k, (a, b) in enumerate(zip(two, three)) if (a, b) == (2, 3)]
        if len(diff) != 1:
            raise ValueError(f"cannot tell the batch axis of a state part of shape {two}")
        axes.append(diff[0])
    return axes


def _flatten(state, axes, n: int | None = None) -> np.ndarray:
    """State parts -> ``(n, ns)`` rows (``(ns,)`` when ``n`` is None, from a batch of one)."""
    if axes is None:
        return np.zeros(0) if n is None else np.zeros((n, 0))
    rows = [np.moveaxis(p, ax, 0).reshape(p.shape[ax], -1) for p, ax in zip(_parts(state), axes)]
    flat = np.concatenate(rows, axis=1).astype(float)
    return flat[0] if n is None else flat


def _unflatten(S: np.ndarray, like, axes):
    """Rows ``(n, ns)`` -> a state structured like ``like``, with batch ``n``."""
    if axes is None:
        return None
    parts, start = [], 0
    for p, ax in zip(_parts(like), axes):
        moved = np.moveaxis(p, ax, 0)
        size = int(np.prod(moved.shape[1:]))
        block = S[:, start : start + size].reshape((len(S),) + moved.shape[1:])
        parts.append(np.moveaxis(block.astype(p.dtype), 0, ax))
        start += size
    return _rebuild(like, iter(parts))
