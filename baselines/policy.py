"""The one interface every controller in ``baselines`` implements: stable-baselines3's ``predict``.

``predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)``
takes one observation ``(18,)`` or a batch ``(n, 18)`` (HFV-v1; HFV-v0's 17 entries work too; layout
of :mod:`hfv_gym.observation`)
and returns the normalised elevator command, float32 ``(1,)`` or ``(n, 1)`` in ``[-1, 1]``
(``delta_e / elevator_limit``, clipped). A controller with memory (observer, adaptive
parameters, integrators) keeps it per environment in ``state``, a float64 array ``(n, k)`` like
a recurrent policy's hidden state: ``state=None`` is a fresh start, and rows where
``episode_start`` is true are reset. A controller without memory returns ``state=None``. So
``stable_baselines3.common.evaluation.evaluate_policy`` runs any of them, on one environment or
many, unchanged.

A controller is built from the environment's nominal design model
(``env.unwrapped.design_model()``) and its own gains, nothing else: it never sees a hidden draw.

Subclasses write their law once, per channel, on a :class:`Signals` record and a list of state
columns; it runs on Python floats for one observation and on ``(n,)`` columns for a batch
(:mod:`baselines.backend`).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from baselines.backend import Scalar, Vector
from baselines.model import NominalModel
from hfv_gym import DesignModel
from hfv_gym.observation import N_OBS, OBSERVATION_V0_LABELS, RAD_TO_DEG

DEG_TO_RAD = 1.0 / RAD_TO_DEG
#: The observation widths a controller takes: HFV-v1's and HFV-v0's (no deflection sensor).
OBS_WIDTHS = (N_OBS, len(OBSERVATION_V0_LABELS))


class Signals:
    """What a controller reads from an observation, in SI units: floats or ``(n,)`` columns."""

    __slots__ = ("x", "x_c", "dS", "elevator_prev", "elevator")

    def __init__(self, x, x_c, dS, elevator_prev, elevator) -> None:
        self.x = x  # (alpha, q, theta): rad, rad/s, rad (sensor_delay_steps old)
        self.x_c = x_c  # references (alpha_c, q_c, theta_c)
        self.dS = dS  # area change, m^2
        self.elevator_prev = elevator_prev  # the last command after the limits, rad
        self.elevator = elevator  # measured deflection, rad (v0: the last command)


class Controller:
    """Base class: validation, decoding, state bookkeeping; subclasses implement the law.

    Subclasses set ``label`` (the registry name, `` (repair)`` appended where it applies) and
    ``state_labels`` (one name per state column; empty for a memoryless controller), and
    implement ``_fresh(sig, xp) -> list`` (the state columns of a fresh start) and
    ``_step(sig, columns, xp) -> (delta_e, new_columns)``.
    """

    label: ClassVar[str] = ""
    state_labels: tuple[str, ...] = ()

    def __init__(self, design: DesignModel) -> None:
        if not isinstance(design, DesignModel):
            raise TypeError(f"design must be a hfv_gym.DesignModel, got {type(design).__name__}")
        self.design = design
        self.model = NominalModel(design)
        self.dt = float(design.dt)
        self.elevator_limit = float(design.elevator_limit)
        self._dS_max = float(design.params.dS_max)
        rate = design.elevator_rate_limit
        self._rate_step = None if rate is None else float(rate) * self.dt
        #: The design has a servo or a measurement delay: the controllers built for them use it;
        #: without either every controller is the one designed for the paper's instant elevator.
        self.actuated = not design.actuator.ideal or design.sensor_delay_steps > 0

    @property
    def state_size(self) -> int:
        return len(self.state_labels)

    # -- the protocol ------------------------------------------------------------------------

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Elevator command for ``observation``; see the module docstring. ``deterministic`` is
        accepted for the protocol and ignored (every controller here is deterministic)."""
        obs = np.asarray(observation, dtype=float)
        if obs.ndim == 1 and obs.shape[0] in OBS_WIDTHS:
            return self._predict_one(obs, state, episode_start)
        m = self.design.decode(obs)  # raises ValueError for a bad shape or a non-finite entry
        n = m.x.shape[0]
        sig = Signals(
            (m.x[:, 0], m.x[:, 1], m.x[:, 2]), (m.x_c[:, 0], m.x_c[:, 1], m.x_c[:, 2]),
            m.dS, m.elevator_prev, m.elevator,
        )  # fmt: skip
        k = self.state_size
        if k:
            if state is None:
                columns = self._fresh(sig, Vector)
            else:
                state = self._check_state(state, n)
                columns = [state[:, j] for j in range(k)]
                if episode_start is not None:
                    start = np.asarray(episode_start, dtype=bool).reshape(-1)
                    if start.shape[0] not in (1, n):
                        raise ValueError(
                            f"{self.label}: episode_start must have {n} entries, "
                            f"got {start.shape[0]}"
                        )
                    if start.any():
                        fresh = self._fresh(sig, Vector)
                        pairs = zip(fresh, columns, strict=True)
                        columns = [np.where(start, f, c) for f, c in pairs]
        else:
            columns = []
        delta_e, columns = self._step(sig, columns, Vector)
        action = self.design.action_from_elevator(delta_e).astype(np.float32)[:, None]
        if not k:
            return action, None
        new_state = np.empty((n, k))
        for j, c in enumerate(columns):
            new_state[:, j] = c
        return action, new_state

    def _predict_one(self, obs: np.ndarray, state, episode_start):
        v = obs.tolist()
        if not math.isfinite(sum(map(abs, v))):
            self.design.decode(obs)  # raises, naming the entry
        d = DEG_TO_RAD
        sig = Signals(
            (v[0] * d, v[1] * d, v[2] * d), (v[3] * d, v[4] * d, v[5] * d),
            v[12] * self._dS_max, v[13] * self.elevator_limit,
            (v[17] if len(v) == N_OBS else v[13]) * self.elevator_limit,
        )  # fmt: skip
        k = self.state_size
        if k:
            start = episode_start is not None and bool(np.asarray(episode_start).any())
            if state is None or start:
                columns = self._fresh(sig, Scalar)
            else:
                columns = self._check_state(state, 1)[0].tolist()
        else:
            columns = []
        delta_e, columns = self._step(sig, columns, Scalar)
        a = delta_e / self.elevator_limit
        a = -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)  # design.action_from_elevator, on a float
        action = np.array([a], dtype=np.float32)
        return (action, np.array([columns], dtype=float)) if k else (action, None)

    def initial_state(self, observation: np.ndarray) -> np.ndarray | None:
        """The fresh state ``(n, k)`` for first observations ``(18,)`` or ``(n, 18)`` (v0: 17)."""
        if not self.state_size:
            return None
        m = self.design.decode(np.atleast_2d(np.asarray(observation, dtype=float)))
        sig = Signals(
            tuple(m.x[:, i] for i in range(3)), tuple(m.x_c[:, i] for i in range(3)),
            m.dS, m.elevator_prev, m.elevator,
        )  # fmt: skip
        out = np.empty((m.x.shape[0], self.state_size))
        for j, c in enumerate(self._fresh(sig, Vector)):
            out[:, j] = c
        return out

    def diagnostics(self, state: np.ndarray | None) -> dict[str, np.ndarray]:
        """Internal signals for logging, each ``(n, ...)``; empty for a memoryless controller."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(label={self.label!r})"

    # -- helpers for subclasses --------------------------------------------------------------

    def _check_state(self, state, n: int) -> np.ndarray:
        state = np.asarray(state, dtype=float)
        if state.ndim == 1:
            state = state[None]
        if state.shape != (n, self.state_size):
            raise ValueError(
                f"{self.label}: state must have shape ({n}, {self.state_size}), got {state.shape}"
            )
        return state

    def _columns_of(self, state: np.ndarray | None, names: tuple[str, ...]) -> np.ndarray:
        """Named state columns ``(n, len(names))`` of a state array (for diagnostics)."""
        state = np.atleast_2d(np.asarray(state, dtype=float))
        idx = [self.state_labels.index(name) for name in names]
        return state[:, idx]

    def applied_deflection(self, delta_e, sig: Signals, xp):
        """The deflection the actuator will apply for the command ``delta_e`` (rad): the design
        model's rate limit (from the previous deflection) and position limit. Observers and
        reference models are driven by it, so saturation is not mistaken for a disturbance."""
        if self._rate_step is not None:
            du = self._rate_step
            delta_e = xp.clip(delta_e, sig.elevator_prev - du, sig.elevator_prev + du)
        lim = self.elevator_limit
        return xp.clip(delta_e, -lim, lim)

    def _fresh(self, sig: Signals, xp) -> list:  # pragma: no cover - abstract
        raise NotImplementedError

    def _step(self, sig: Signals, columns: list, xp):  # pragma: no cover - abstract
        raise NotImplementedError
