"""Residual control: a learned correction added to a classical controller's action.

The applied action is ``clip(u_c + scale * a, -1, 1)``, with ``u_c`` the controller's action on
the latest (raw) observation and ``a`` the agent's. :class:`ResidualVecEnv` runs the controller
inside the training environment, so any stable-baselines3 algorithm learns ``a``;
:class:`ResidualPolicy` is the same composition for deployment, with the same ``predict``
protocol as every other policy, and gives the actions the wrapper applied (tested).
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper


def make_controller(name: str, design_model):
    """A classical controller of ``baselines`` by name (imported here: baselines is optional)."""
    import baselines

    return baselines.make_controller(name, design_model)


def combine(controller_action: np.ndarray, agent_action: np.ndarray, scale: float) -> np.ndarray:
    """``clip(u_c + scale * a, -1, 1)`` as float32, shape ``(n, 1)``."""
    u_c = np.asarray(controller_action, dtype=np.float64).reshape(-1, 1)
    a = np.asarray(agent_action, dtype=np.float64).reshape(-1, 1)
    return np.clip(u_c + scale * a, -1.0, 1.0).astype(np.float32)


class ResidualVecEnv(VecEnvWrapper):
    """Runs ``controller`` inside a VecEnv of raw observations; actions become residuals.

    Keeps the controller's per-environment state, flags ``episode_start`` where an episode begins
    (after ``reset`` and on every autoreset), and stores the last applied action in
    ``last_applied``. Wrap the raw environment (before ``VecNormalize``): the controller needs
    the observation in its own units.
    """

    def __init__(self, venv, controller, scale: float = 0.2):
        if not scale > 0:
            raise ValueError(f"scale must be > 0, got {scale!r}")
        super().__init__(venv)
        self.controller = controller
        self.scale = float(scale)
        self._obs: np.ndarray | None = None
        self._state = None
        self._episode_start = np.ones(self.num_envs, dtype=bool)
        self.last_applied: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        self._obs = self.venv.reset()
        self._state = None
        self._episode_start = np.ones(self.num_envs, dtype=bool)
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        if self._obs is None:
            raise RuntimeError("ResidualVecEnv.step_async called before reset")
        u_c, self._state = self.controller.predict(
            self._obs, state=self._state, episode_start=self._episode_start, deterministic=True
        )
        self.last_applied = combine(u_c, actions, self.scale)
        self.venv.step_async(self.last_applied)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs  # after an autoreset: the first observation of the next episode
        self._episode_start = np.asarray(dones, dtype=bool).copy()
        return obs, rewards, dones, infos


class ResidualPolicy:
    """``ResidualPolicy(model, controller)``: the deployable twin of :class:`ResidualVecEnv`.

    ``model`` is anything with stable-baselines3's ``predict`` that takes the observation the
    agent was trained on (a :class:`~agents.policy.LearnedPolicy` applies the saved
    normalization). ``state`` is ``(controller_state, model_state)``.
    """

    def __init__(self, model, controller, scale: float = 0.2, label: str | None = None):
        if not scale > 0:
            raise ValueError(f"scale must be > 0, got {scale!r}")
        self.model = model
        self.controller = controller
        self.scale = float(scale)
        self.label = label or f"residual({getattr(controller, 'label', type(controller).__name__)})"
        #: The environment version the learned part observes (HFV-v1 for a plain model).
        self.observation_version = getattr(model, "observation_version", 1)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        batched = obs.ndim == 2
        obs = obs.reshape(-1, obs.shape[-1])
        if episode_start is None:
            episode_start = (
                np.zeros(len(obs), dtype=bool)
                if state is not None
                else np.ones(len(obs), dtype=bool)
            )
        c_state, m_state = state if state is not None else (None, None)
        u_c, c_state = self.controller.predict(
            obs, state=c_state, episode_start=episode_start, deterministic=True
        )
        a, m_state = self.model.predict(
            obs, state=m_state, episode_start=episode_start, deterministic=deterministic
        )
        action = combine(u_c, a, self.scale)
        return (action if batched else action[0]), (c_state, m_state)

    def diagnostics(self, state) -> dict:
        """The controller's diagnostics, if it has any (for the benchmark's traces)."""
        if state is None or not callable(getattr(self.controller, "diagnostics", None)):
            return {}
        return self.controller.diagnostics(state[0])
