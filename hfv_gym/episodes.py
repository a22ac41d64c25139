"""The episode table: the constants of ``n`` episodes as the columns of one ``(F, n)`` array.

Each column is an episode record (:data:`hfv_gym.layouts.EPISODE`, then the command times and
values): the exact one-step map, the morph window, the draw. Starting an episode is copying a
column, whatever the number of fields; the compiled step (:mod:`hfv_gym.step`) reads them.
"""

from __future__ import annotations

import math

import numpy as np

from hfv_gym.core import EnvConfig, episode_map, initial_plant_states
from hfv_gym.integration import MORPH_SETTLED, servo_maps, zoh_transition
from hfv_gym.layouts import EPISODE, EPISODE_HOT, EPISODE_HOT_SERVO
from hfv_gym.plant import linear_model
from hfv_gym.scenarios import DrawBatch

#: Pieces of a step in which the servo changes mode (each in the mode at its start), and of a
#: piece in which it does: 1 ms and 0.1 ms at the default dt, against the servo's time
#: constants of 8-50 ms.
SERVO_SUBSTEPS = 10
#: The rows that depend on the area change dS: recomputed once the morph has settled.
MAP_FIELDS = ("phi", "servo_free", "servo_saturated", "phi_sub", "servo_free_sub",
              "servo_saturated_sub", "phi_fine", "servo_free_fine", "servo_saturated_fine")
#: The servo's maps per level (a step, a piece, a finer piece), each the two modes' fields.
SERVO_LEVELS = (("servo_free", "servo_saturated"), ("servo_free_sub", "servo_saturated_sub"),
                ("servo_free_fine", "servo_saturated_fine"))
#: The plant's maps over a piece and a finer piece.
PLANT_PIECES = (("phi_sub",), ("phi_fine",))


def level_view(E: np.ndarray, levels: tuple[tuple[str, ...], ...], shape: tuple[int, ...]):
    """The rows of ``levels`` (per level, adjacent fields of :data:`EPISODE`) of columns ``E``
    (C-ordered ``(F, n)``) as one ``(len(levels), n, *shape)`` view, so that a compiled map
    writes its levels straight into the table. The levels must be equally spaced."""
    blocks = []
    for fields in levels:
        rows = [EPISODE.slice(f) for f in fields]
        if any(b.start != a.stop for a, b in zip(rows, rows[1:])):
            raise ValueError(f"the fields {fields} are not adjacent in the episode layout")
        blocks.append((rows[0].start, rows[-1].stop))
    size = math.prod(shape)
    spacings = {b[0] - a[0] for a, b in zip(blocks, blocks[1:])}
    if any(stop - start != size for start, stop in blocks) or len(spacings) > 1:
        raise ValueError(f"the levels {levels} are not equally spaced blocks of {size} rows")
    row, column = E.strides
    inner = [row * math.prod(shape[k + 1 :]) for k in range(len(shape))]
    spacing = spacings.pop() if spacings else size
    return np.lib.stride_tricks.as_strided(
        E[blocks[0][0] :], (len(levels), E.shape[1], *shape), (spacing * row, column, *inner)
    )


def hot_rows(config: EnvConfig) -> int:
    """The record rows every step reads: the servo's and the delay's too where they act."""
    scenario = config.scenario
    return EPISODE_HOT_SERVO if scenario.actuated or scenario.max_delay > 0 else EPISODE_HOT


class EpisodeTable:
    """The record layout for episodes of ``max_commands`` command slots."""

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
        self.write_maps(config, draws, 0.0, E, threads)
        E[at.delay] = draws.sensor_delay
        E[at.servo_rate] = draws.actuator_rate_limit
        E[at.servo_frequency] = draws.actuator_frequency
        servo = config.actuator
        E[at.servo_gain] = 0.0 if servo.ideal else draws.actuator_frequency / (2 * servo.damping)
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

    def write_maps(self, config: EnvConfig, draws: DrawBatch, dS, E: np.ndarray,
                   threads: int = 1) -> None:  # fmt: skip
        """The rows of :data:`MAP_FIELDS` of columns ``E`` at area change ``dS``: the exact
        one-step map and, with a servo, the servo's mode maps over a step and a substep."""
        n = len(draws)

        def rows(field):  # a view of the field's rows, (n, rows)
            return E[EPISODE.slice(field)].T

        phi = E[EPISODE.slice("phi")].reshape(5, 6, n).transpose(2, 0, 1)  # a view: (n, 5, 6)
        servo = config.actuator
        if servo.ideal:
            episode_map(config, draws, dS, out=phi, threads=threads)
            for field in MAP_FIELDS[1:]:
                rows(field)[:] = 0.0
            return
        # One linear model for every map (episode_map's own, so phi is its map bit for bit); the
        # plant's map over a piece is the tenth power of that over a finer piece, the servo's
        # maps likewise (servo_maps): a new episode's maps are most of its cost.
        A, B = linear_model(config.params, dS, draws.inertia, draws.d_mu)
        amplitude, omega = draws.disturbance_amplitude, draws.disturbance_frequency
        zoh_transition(A, B, amplitude, omega, config.dt, phi, threads)
        zoh_transition(A, B, amplitude, omega, config.dt / SERVO_SUBSTEPS,
                       level_view(E, PLANT_PIECES, (5, 6)), threads, SERVO_SUBSTEPS, 2)
        servo_maps(A, B, draws.actuator_frequency, servo.damping, config.dt, SERVO_SUBSTEPS, 3,
                   threads, level_view(E, SERVO_LEVELS, (2, 15)))  # fmt: skip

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
            actuator_frequency=E[at.servo_frequency].copy(),
            actuator_rate_limit=E[at.servo_rate].copy(),
            sensor_delay=E[at.delay].copy(),
        )

    def empty(self, n: int) -> np.ndarray:
        """Columns of no episode: no morph, no command."""
        E = np.zeros((self.n_rows, n))
        E[[EPISODE.at.morph_start, EPISODE.at.morph_end, EPISODE.at.morph_time]] = np.inf
        E[self.CMD_T] = np.inf
        return E
