"""What the two native vector envs share: seeding, forced draws, prefetching, the autoresets.

:class:`hfv_gym.vector_env.HFVVectorEnv` (the linear plant) and
:class:`hfv_gym.winged_cone.vector_env.WingedConeVectorEnv` (the nonlinear one) each own a
compiled pass over their sub-environments and its record layouts. Around the pass they behave
alike, so that behaviour is written once here: how seeds become per-environment stream keys,
how ``options["draws"]`` is checked, which prefetched episodes a refill builds, and Gymnasium's
two autoreset modes (``NEXT_STEP`` inside the pass; ``SAME_STEP`` as a restart of the
environments that ended, after the step's final observation and info are copied aside).

A subclass provides ``_reset_arrays(seed, options)``, ``_step_arrays(actions)`` (the step's
arrays, then the episodes that ended and the environments out of prefetched episodes),
``_restart(finished, outputs)`` (starts the next episode of ``finished`` in the step's output
arrays; returns the environments out of prefetched episodes), ``_refill(first, last)``, the
pool depth ``_Q`` and ``INFO_ROWS``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from hfv_gym.core import nominal_servo, validate_draws, validate_seed
from hfv_gym.scenarios import DrawBatch, EpisodeDraw

_ACTION_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))  # what the passes are compiled for


def info_rows(layout) -> tuple:
    """``(key, column or columns)`` of each ``info`` entry in an info buffer of ``layout``."""
    return tuple(
        (name, getattr(layout.at, name) if width == 1 else layout.slice(name))
        for name, width in layout.widths.items()
    )


def validate_actions(actions, n: int) -> np.ndarray:
    """``actions`` as a C-contiguous float vector of ``n`` entries, from shape ``(n, 1)`` or
    ``(n,)``; ValueError naming the shape or the entry otherwise (non-finite entries are caught
    by the pass itself)."""
    a = actions if isinstance(actions, np.ndarray) else None
    if a is None or a.dtype not in _ACTION_DTYPES:
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"actions must be numeric, got {actions!r}") from err
    if a.shape not in ((n, 1), (n,)):
        raise ValueError(f"actions must have shape ({n}, 1) or ({n},), got {a.shape}: {actions!r}")
    return np.ascontiguousarray(a.reshape(n))


def action_vector(actions, n: int) -> np.ndarray:
    """:func:`validate_actions`, skipped for the array a training loop passes (the hot path)."""
    a = actions
    if not (type(a) is np.ndarray and a.dtype in _ACTION_DTYPES and a.shape in ((n, 1), (n,))
            and a.flags.c_contiguous):  # fmt: skip
        a = validate_actions(actions, n)
    return a.reshape(n)


def validate_autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """Accept the enum, its value ("SameStep") or its name in any case ("same_step")."""
    if isinstance(mode, AutoresetMode):
        member = mode
    else:
        member = next(
            (m for m in AutoresetMode if mode in (m.value, m.name) or str(mode).upper() == m.name),
            None,
        )
    if member not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ValueError(
            f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {mode!r}; valid: "
            f"{[AutoresetMode.NEXT_STEP.value, AutoresetMode.SAME_STEP.value]}"
        )
    return member


def episodes_to_build(episodes: np.ndarray, built: np.ndarray, first: int, last: int):
    """``(envs, wanted)``: episode ``wanted[j]`` of sub-environment ``envs[j]`` for episodes
    ``episodes + first`` .. ``episodes + last`` of every sub-environment not yet built (each
    one's newest built episode is ``built``, updated here)."""
    lo = np.maximum(built + 1, episodes + first)
    hi = episodes + last
    count = np.maximum(hi - lo + 1, 0)
    total = int(count.sum())
    envs = np.repeat(np.arange(len(episodes)), count)
    offsets = np.cumsum(count) - count
    wanted = lo[envs] + (np.arange(total) - offsets[envs])
    np.maximum(built, hi, out=built)
    return envs, wanted


class BatchedVectorEnv(gym.vector.VectorEnv):
    """The shell both native vector envs share (see the module's docstring)."""

    INFO_ROWS: tuple = ()

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every sub-environment: sub-environment ``i`` gets ``seed + i`` (or ``seed[i]``).

        Seeds follow :func:`hfv_gym.core.validate_seed`. ``options={"draws": [EpisodeDraw,
        ...]}`` (or a ``DrawBatch``) forces the episodes' draws. Nothing changes if either is
        refused.
        """
        obs, info = self._reset_arrays(seed, options)
        return obs, self._info_from(info)

    def step(self, actions):
        """Advance every sub-environment by one step of ``dt``. NEXT_STEP: a sub-environment
        whose episode ended on the last step starts its next one instead (reward 0). SAME_STEP:
        one whose episode ends now returns its next episode's first observation and info, the
        last ones in ``info["final_obs"]`` and ``info["final_info"]`` (masks ``_final_obs``,
        ``_final_info``)."""
        obs, reward, terminated, truncated, info, done, starving = self._step_arrays(actions)
        result = self._info_from(info)  # views: a restart below rewrites what they show
        if done and self.autoreset_mode == AutoresetMode.SAME_STEP:
            finished = terminated | truncated
            result.update(final_obs=obs.copy(), final_info=self._info_from(info.copy()),
                          _final_obs=finished, _final_info=finished)  # fmt: skip
            starving += self._restart(finished, (obs, reward, terminated, truncated, info))
        if starving:
            self._refill(1, self._Q - 1)
        return obs, reward, terminated, truncated, result

    def _seeds(self, seed) -> list[int | None]:
        """One seed (or None) per sub-environment, validated before anything changes."""
        N = self.num_envs
        if seed is None:
            return [None] * N
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != N:
                raise ValueError(f"seed list must have num_envs = {N} entries, got {len(seed)}")
            return [validate_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        first = validate_seed(seed)
        validate_seed(first + N - 1, f"seed + num_envs - 1 (seed = {first})")
        return [first + i for i in range(N)]

    def _apply_seeds(self, seeds: list[int | None], keys: np.ndarray,
                     episodes: np.ndarray) -> np.ndarray:  # fmt: skip
        """Set each sub-environment's stream key and episode counter (views of the counters);
        True where the key changed. An unseeded first reset draws a key from the OS."""
        reseeded = np.zeros(self.num_envs, dtype=bool)
        for i, s in enumerate(seeds):
            if s is not None:
                keys[i], episodes[i] = s, 0
                reseeded[i] = True
            elif not self._seeded:
                keys[i] = int(seeding.np_random(None)[0].integers(2**62))
                episodes[i] = 0
                reseeded[i] = True
            else:
                episodes[i] += 1
        self._seeded = True
        return reseeded

    def _forced_draws(self, options: dict | None) -> DrawBatch | None:
        """The draws ``options`` forces (None: drawn), checked against this configuration."""
        if options is None:
            return None
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {options!r}")
        unknown = sorted(set(options) - {"draws"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid: ['draws']")
        forced = options.get("draws")
        if forced is None:
            return None
        M = self.config.scenario.max_commands
        if not isinstance(forced, DrawBatch):
            if not (isinstance(forced, (list, tuple)) and all(
                    isinstance(d, EpisodeDraw) for d in forced)):  # fmt: skip
                raise ValueError(
                    f"options['draws'] must be a DrawBatch or a list of EpisodeDraw, got {forced!r}"
                )
            forced = DrawBatch.from_draws(list(forced), M, nominal_servo(self.config))
        if len(forced) != self.num_envs or forced.command_times.shape[1] != M:
            raise ValueError(
                f"options['draws'] must have num_envs = {self.num_envs} entries of "
                f"{M} command slots, got {len(forced)} of {forced.command_times.shape[1]}"
            )
        validate_draws(self.config, forced)
        return forced

    def _require_reset(self, what: str) -> None:
        if not self._started:
            raise RuntimeError(f"{what} before reset(): call reset() first")

    def _info_from(self, buffer: np.ndarray) -> dict:
        """``info`` as views of one ``(N, INFO.size)`` buffer, a key per field of the layout."""
        return {name: buffer[:, rows] for name, rows in self.INFO_ROWS}
