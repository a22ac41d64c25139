"""The episode table: the constants of ``n`` episodes as the columns of one ``(F, n)`` array.

Each column is an episode record (:data:`hfv_gym.layouts.EPISODE`, then the command times and
values): the exact one-step map, the morph window, the draw. Starting an episode is copying a
column, whatever the number of fields; the compiled step (:mod:`hfv_gym.step`) reads them.
"""

from __future__ import annotations

import numpy as np

from hfv_gym.core import EnvConfig, episode_map, initial_plant_states
from hfv_gym.integration import MORPH_SETTLED
from hfv_gym.layouts import EPISODE, EPISODE_HOT
from hfv_gym.scenarios import DrawBatch


class EpisodeTable:
    """The record layout for episodes of ``max_commands`` command slots."""

    HOT = EPISODE_HOT  # rows [0, HOT): what every step reads

    def __init__(self, max_commands: int):
        self.M = max_commands
        self.CMD_T = slice(EPISODE.size, EPISODE.size + self.M)
        self.CMD_V = slice(EPISODE.size + self.M, EPISODE.size + 4 * self.M)
        self.n_rows = EPISODE.size + 4 * self.M

    def rows(self, field: str) -> slice:
        """The rows of a field of :data:`~hfv_gym.layouts.EPISODE`."""
        return EPISODE.slice(field)

    def build(self, config: EnvConfig, draws: DrawBatch, threads: int = 1) -> np.ndarray:
        """Columns for ``draws``: the exact one-step maps at dS = 0 (post-morph maps come later),
        computed on ``threads`` threads. A C-ordered ``(F, n)``: every field one row."""
        n, at = len(draws), EPISODE.at
        E = np.empty((self.n_rows, n))
        maps = E[EPISODE.slice("phi")].reshape(5, 6, n).transpose(2, 0, 1)  # a view: (n, 5, 6)
        episode_map(config, draws, 0.0, out=maps, threads=threads)
        E[EPISODE.slice("z0")] = initial_plant_states(draws).T
        E[at.morph_start] = draws.morph_time
        E[at.morph_end] = draws.morph_time + MORPH_SETTLED / config.morph_rate
        E[at.dS0] = np.where(draws.morph_time <= 0.0, draws.morph_amplitude, 0.0)
        E[EPISODE.slice("amplitude")] = draws.disturbance_amplitude.T
        E[at.inertia] = draws.inertia
        E[at.d_mu] = draws.d_mu
        E[at.frequency] = draws.disturbance_frequency
        E[at.phase] = draws.disturbance_phase
        E[at.morph_amplitude] = draws.morph_amplitude
        E[EPISODE.slice("noise")] = draws.sensor_noise.T
        E[at.morph_time] = draws.morph_time
        E[self.CMD_T] = draws.command_times.T
        E[self.CMD_V] = draws.command_values.reshape(n, 3 * self.M).T
        return E

    def draws(self, E: np.ndarray) -> DrawBatch:
        """The draws behind columns ``E``."""
        n, at = E.shape[1], EPISODE.at
        return DrawBatch(
            inertia=E[at.inertia].copy(),
            d_mu=E[at.d_mu].copy(),
            disturbance_amplitude=E[EPISODE.slice("amplitude")].T.copy(),
            disturbance_frequency=E[at.frequency].copy(),
            disturbance_phase=E[at.phase].copy(),
            morph_time=E[at.morph_time].copy(),
            morph_amplitude=E[at.morph_amplitude].copy(),
            command_times=E[self.CMD_T].T.copy(),
            command_values=E[self.CMD_V].T.reshape(n, self.M, 3).copy(),
            sensor_noise=E[EPISODE.slice("noise")].T.copy(),
            x0=E[EPISODE.slice("z0")][:3].T.copy(),
        )

    def empty(self, n: int) -> np.ndarray:
        """Columns of no episode: no morph, no command."""
        E = np.zeros((self.n_rows, n))
        E[[EPISODE.at.morph_start, EPISODE.at.morph_end, EPISODE.at.morph_time]] = np.inf
        E[self.CMD_T] = np.inf
        return E
