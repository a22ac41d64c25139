"""Episodes in rerun: what each controller did, side by side (``hfv-view``).

    hfv-view --scenario pitch-hybrid --seed 0 \\
        --policies repaired-hybrid-ndi,lqr-integral,ndi-nominal,ndi-hybrid \\
        [--out episode.rrd] [--spawn]
    hfv-view --scenario-file mine.yaml --seed 0     # a custom scenario (hfv_gym.scenario_file)

Every policy runs on the same scenario and seed through :func:`benchmarks.rollout.rollout` (so
all meet the same inertia, ``d_mu*``, disturbance and morph), and all go into one recording, one
entity subtree per policy, laid out by :func:`make_blueprint` so they overlay on shared plots.
The logging itself (:func:`log_trajectories`) reads recorded :class:`Trajectory` objects only:
it needs no controller and no environment.

Entity tree (time line ``t``, a duration in seconds; angles in degrees)::

    /reference/{alpha,q,theta}                  commands of the tracked channels
    /disturbance/{alpha,q,theta}                d(t) of eq 82 (deg/s, deg/s^2, deg/s)
    /policies/<name>/{alpha,q,theta}            true state (deg, deg/s, deg)
    /policies/<name>/{elevator,dS}              deflection (deg), area change (m^2)
    /policies/<name>/{reward,Nys,mu}            reward, normal overload (g, eq 78), mu (deg, eq 79)
    /policies/<name>/disturbance_estimate/...   the observer's estimate, units of d
    /policies/<name>/adaptive/{theta1,theta2}   adaptive parameters (controllers that adapt)
    /policies/<name>/diagnostics/<key>          any other controller diagnostic
    /policies/<name>/vehicle/...                the 3D view: body, morphing surface, velocity
    /provenance                                 command, scenario, seed, commit

rerun is imported here and nowhere else: ``hfv_gym`` and the rest of ``benchmarks`` never import
this module at top level, so rerun stays the optional ``viz`` extra.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from benchmarks.rollout import Trajectory, rollout
from hfv_gym.core import design_model, make_config
from hfv_gym.metrics import load_factor
from hfv_gym.params import PRESETS, VehicleParams
from hfv_gym.plant import flight_path_angle
from hfv_gym.scenario_file import load_scenario
from hfv_gym.scenarios import Scenario, get_scenario
from hfv_gym.util.provenance import commit

APP_ID = "hfv_gym"
TIMELINE = "t"
CHANNELS = ("alpha", "q", "theta")
DEFAULT_POLICIES = ("repaired-hybrid-ndi", "lqr-integral", "ndi-nominal", "ndi-hybrid")

_STATE_UNITS = ("deg", "deg/s", "deg")
_DISTURBANCE_UNITS = ("deg/s", "deg/s^2", "deg/s")
_PALETTE = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
_GREY = (200, 200, 200)
_MORPH_COLOR = (255, 215, 0)
_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")

# Picture geometry, metres. Only the wing planform is to scale: its area is S (both sides), and
# the morphing tip panels add exactly dS, so the drawn area is S + dS at every instant.
_HULL_LENGTH = 16.0
_WING_ROOT_Y, _WING_ROOT_CHORD, _WING_TIP_CHORD = 1.4, 6.0, 2.0
_WING_X0 = -7.5  # trailing edge, m
_VEHICLE_SPACING = 9.0  # m between the vehicles of two policies (stacked along z)


# -- what gets logged: one list of series, sent as columns or (for comparison) row by row ------


@dataclass(frozen=True)
class _Series:
    """One entity's time series: ``Scalars`` (``values["scalars"]``, shape ``(n, k)``) or
    ``Transform3D`` (``values`` keyed by Transform3D field, each ``(n, ...)``)."""

    path: str
    kind: str  # "scalars" or "transform"
    t: np.ndarray  # (n,) s
    values: dict[str, np.ndarray]


def log_trajectories(
    trajectories: list[Trajectory],
    recording: rr.RecordingStream,
    *,
    episode: int = 0,
    params: VehicleParams | None = None,
    command: str | None = None,
) -> None:
    """Log recorded episodes of several policies into ``recording``, whole columns at a time.

    Args:
        trajectories: one :class:`Trajectory` per policy, all of the same scenario and seed
            (entity subtrees are named after ``Trajectory.policy``, which must be distinct).
        recording: the rerun recording to log into (its sinks decide file, memory or viewer).
        episode: which column (seed) of each trajectory to log.
        params: vehicle parameters of the plant that ran (for Nys); default: the preset of the
            scenario named in the trajectory. Pass them if ``rollout`` was given other ``params``.
        command: the command line that produced the episodes, for the provenance note.
    """
    series, statics = _prepare(trajectories, episode, params, command)
    for path, archetype in statics:
        recording.log(path, archetype, static=True)
    for s in series:
        _send_columns(recording, s)


def _log_rows(trajectories, recording, *, episode: int = 0, params=None, command=None) -> None:
    """The same content as :func:`log_trajectories`, the naive way: ``set_time`` + ``log`` per row.

    Kept only as the anchor of the logging figure (:func:`logging_figures`)."""
    series, statics = _prepare(trajectories, episode, params, command)
    for path, archetype in statics:
        recording.log(path, archetype, static=True)
    for s in series:
        fields = list(s.values.items())
        for k, t in enumerate(_nanos(s.t)):
            recording.set_time(TIMELINE, duration=t)
            if s.kind == "scalars":
                recording.log(s.path, rr.Scalars(s.values["scalars"][k]))
            else:
                recording.log(s.path, rr.Transform3D(**{f: v[k] for f, v in fields}))
    recording.reset_time()


def _nanos(t: np.ndarray) -> np.ndarray:
    """Seconds -> ``timedelta64[ns]``, rounded (rerun's float path truncates, so 0.29 s would
    land on 289999999 ns)."""
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype("timedelta64[ns]")


def _send_columns(recording: rr.RecordingStream, s: _Series) -> None:
    index = [rr.TimeColumn(TIMELINE, duration=_nanos(s.t))]
    if s.kind == "scalars":
        v = s.values["scalars"]
        columns = rr.Scalars.columns(scalars=v)
        if v.shape[1] > 1:
            columns = columns.partition(np.full(len(v), v.shape[1]))
    else:
        columns = rr.Transform3D.columns(**s.values)
    recording.send_columns(s.path, indexes=index, columns=columns)


def _prepare(trajectories, episode, params, command) -> tuple[list[_Series], list[tuple]]:
    """Validate the episodes and turn them into series (temporal) and archetypes (static)."""
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("log_trajectories needs at least one Trajectory")
    names = [tr.policy for tr in trajectories]
    _check_names(names)
    first = trajectories[0]
    for tr in trajectories:
        if not (0 <= episode < len(tr.seeds)):
            raise ValueError(
                f"episode {episode} out of range for {tr.policy!r} ({len(tr.seeds)} seeds)"
            )
        if tr.scenario != first.scenario or tr.seeds[episode] != first.seeds[episode]:
            raise ValueError(
                f"policies must share scenario and seed: {tr.policy!r} ran {tr.scenario!r} "
                f"seed {tr.seeds[episode]}, {first.policy!r} ran {first.scenario!r} "
                f"seed {first.seeds[episode]}"
            )
    if params is None:
        try:
            params = PRESETS[get_scenario(first.scenario).preset]
        except ValueError as err:
            raise ValueError(f"{err}; pass params= for a scenario outside SCENARIOS") from None
    series: list[_Series] = []
    statics: list[tuple] = [("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP)]
    longest = max(trajectories, key=lambda tr: tr.alive[:, episode].sum())
    series += _shared_series(longest, episode, statics)
    for i, tr in enumerate(trajectories):
        color = _PALETTE[i % len(_PALETTE)]
        series += _policy_series(tr, episode, params, color, statics)
        offset = ((len(trajectories) - 1) / 2 - i) * _VEHICLE_SPACING
        series += _vehicle_series(tr, episode, params, color, offset, statics)
    statics.append(
        (
            "/provenance",
            rr.TextDocument(
                _provenance(trajectories, episode, command), media_type=rr.MediaType.MARKDOWN
            ),
        )
    )
    return series, statics


def _check_names(names: list[str]) -> None:
    for name in names:
        if not _NAME.match(name):
            raise ValueError(
                f"policy name {name!r} is not usable as an entity path part "
                "(letters, digits, '_', '-', '.' only)"
            )
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"policy names must be distinct, got {dupes} more than once")


def _rows(tr: Trajectory, episode: int) -> np.ndarray:
    """Row indices where the episode is alive (rows after its end repeat nothing meaningful)."""
    return np.flatnonzero(tr.alive[:, episode])


def _scalar(path: str, t: np.ndarray, v: np.ndarray) -> _Series:
    v = np.asarray(v, dtype=float)
    return _Series(path, "scalars", np.asarray(t, dtype=float), {"scalars": v.reshape(len(v), -1)})


def _style(path: str, names, color, width: float = 1.5) -> tuple:
    names = [names] if isinstance(names, str) else list(names)
    colors = [color] if len(names) == 1 else _shades(color, len(names))
    return path, rr.SeriesLines(names=names, colors=colors, widths=[width] * len(names))


def _shades(color, n: int) -> list[tuple[int, int, int]]:
    return [tuple(int(c * (0.55 + 0.45 * j / max(n - 1, 1))) for c in color) for j in range(n)]


def _shared_series(tr: Trajectory, episode: int, statics: list) -> list[_Series]:
    """References of the tracked channels and the true disturbance: the same for every policy."""
    rows = _rows(tr, episode)
    t = tr.t[rows]
    out = []
    for j, ch in enumerate(CHANNELS):
        if tr.tracked[j]:
            path = f"/reference/{ch}"
            out.append(_scalar(path, t, np.degrees(tr.reference[rows, episode, j])))
            statics.append(_style(path, f"{ch}_c [{_STATE_UNITS[j]}]", _GREY, 2.0))
        path = f"/disturbance/{ch}"
        out.append(_scalar(path, t, np.degrees(tr.disturbance[rows, episode, j])))
        statics.append(_style(path, f"d_{ch} [{_DISTURBANCE_UNITS[j]}]", _GREY, 2.0))
    return out


def _policy_series(tr: Trajectory, episode: int, params: VehicleParams, color, statics: list):
    rows = _rows(tr, episode)
    t, x = tr.t[rows], tr.state[rows, episode]
    root = f"/policies/{tr.policy}"
    out = []
    for j, ch in enumerate(CHANNELS):
        out.append(_scalar(f"{root}/{ch}", t, np.degrees(x[:, j])))
        statics.append(_style(f"{root}/{ch}", tr.policy, color))
    nys, mu = _overload_and_path_angle(tr, episode, params)
    step_rows = rows[rows >= 1]  # reward of step k -> k + 1 is logged at t[k + 1]
    for name, tt, v in (
        ("elevator", t, np.degrees(tr.elevator[rows, episode])),
        ("dS", t, tr.dS[rows, episode]),
        ("reward", tr.t[step_rows], tr.reward[step_rows - 1, episode]),
        ("Nys", t, nys),
        ("mu", t, np.degrees(mu)),
    ):
        out.append(_scalar(f"{root}/{name}", tt, v))
        statics.append(_style(f"{root}/{name}", tr.policy, color))
    for key, value in tr.diagnostics.items():
        value = np.asarray(value, dtype=float)[rows, episode].reshape(len(rows), -1)
        keep = np.isfinite(value).all(axis=1)
        if key == "disturbance_estimate" and value.shape[1] == 3:
            for j, ch in enumerate(CHANNELS):
                path = f"{root}/disturbance_estimate/{ch}"
                out.append(_scalar(path, t[keep], np.degrees(value[keep, j])))
                statics.append(_style(path, f"{tr.policy} d_hat_{ch}", color))
            continue
        path = (
            f"{root}/adaptive/{key}" if key in ("theta1", "theta2") else f"{root}/diagnostics/{key}"
        )
        labels = [key] if value.shape[1] == 1 else [f"{key}[{j}]" for j in range(value.shape[1])]
        out.append(_scalar(path, t[keep], value[keep]))
        statics.append(_style(path, [f"{tr.policy} {s}" for s in labels], color))
    return out


def _overload_and_path_angle(tr: Trajectory, episode: int, params: VehicleParams):
    """Nys (eq 78, g) and mu (eq 79, rad) of the alive rows of one episode.

    alphadot and qdot are the true state derivative at ``t_k`` (eq 57 with the episode's own
    inertia, ``d_mu*``, ``dS(t_k)`` and ``d(t_k)``), with the deflection held over the step that
    starts at ``t_k`` (``elevator[k + 1]``; the last row keeps the last deflection).
    """
    rows = _rows(tr, episode)
    x = tr.state[rows, episode]
    held = tr.elevator[np.minimum(rows + 1, tr.n_steps), episode]
    nys = load_factor(
        params, x, held, tr.dS[rows, episode], tr.draws.inertia[episode], tr.draws.d_mu[episode],
        tr.disturbance[rows, episode],
    )  # fmt: skip
    return nys, flight_path_angle(x)


# -- the 3D view --------------------------------------------------------------------------------


def _pitch_quaternions(angle: np.ndarray) -> np.ndarray:
    """``(n, 4)`` xyzw quaternions of a nose-up rotation by ``angle`` (rad) in x-forward, z-up axes
    (a rotation about -y)."""
    q = np.zeros((len(angle), 4))
    q[:, 1] = -np.sin(angle / 2)
    q[:, 3] = np.cos(angle / 2)
    return q


def _hull_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A wedge-shaped hypersonic body: sharp nose, flat-ish belly, blunt base."""
    h = _HULL_LENGTH / 2
    v = np.array([[h, 0, 0], [-h, 1.0, 0.9], [-h, -1.0, 0.9], [-h, 1.6, -0.5], [-h, -1.6, -0.5]])
    tri = np.array([[0, 1, 2], [0, 4, 3], [0, 3, 1], [0, 2, 4], [1, 3, 4], [1, 4, 2]])
    return v, tri


def _wing_mesh(S: float) -> tuple[np.ndarray, np.ndarray]:
    """The fixed wing, both sides, area ``S`` (m^2): trapezoids from the hull side to the tip."""
    semi = _wing_semispan(S)
    x0, cr, ct, y0 = _WING_X0, _WING_ROOT_CHORD, _WING_TIP_CHORD, _WING_ROOT_Y
    v, tri = [], []
    for side in (1.0, -1.0):
        b = len(v)
        v += [
            [x0, side * y0, -0.3],
            [x0 + cr, side * y0, -0.3],
            [x0 + ct, side * (y0 + semi), -0.3],
            [x0, side * (y0 + semi), -0.3],
        ]
        tri += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
    return np.array(v), np.array(tri)


def _wing_semispan(S: float) -> float:
    return S / 2 / ((_WING_ROOT_CHORD + _WING_TIP_CHORD) / 2)


def _morph_panel(side: float) -> tuple[np.ndarray, np.ndarray]:
    """A unit-span panel at the wing tip (tip chord); the per-time scale stretches it to dS/2."""
    x0, ct = _WING_X0, _WING_TIP_CHORD
    v = np.array([[x0, 0, -0.3], [x0 + ct, 0, -0.3], [x0 + ct, side, -0.3], [x0, side, -0.3]])
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def _mesh(vertices, triangles, color) -> rr.Mesh3D:
    return rr.Mesh3D(
        vertex_positions=vertices,
        triangle_indices=triangles,
        albedo_factor=color,
        face_rendering=rr.components.MeshFaceRendering.DoubleSided,
    )


def _vehicle_series(tr, episode, params, color, offset, statics) -> list[_Series]:
    """Body pitched by alpha0 + theta, velocity along mu = theta - alpha (trim flight-path angle
    0, so mu is also the absolute angle), and tip panels whose area is the episode's dS."""
    rows = _rows(tr, episode)
    t, x = tr.t[rows], tr.state[rows, episode]
    alpha0 = np.radians(params.alpha0_deg)
    root = f"/policies/{tr.policy}/vehicle"
    semi = _wing_semispan(params.S)
    statics += [
        (root, rr.Transform3D(translation=[0.0, 0.0, offset])),
        (
            root,
            rr.Points3D(
                [[0.0, 0.0, 4.0]], radii=0.05, colors=[color], labels=[tr.policy], show_labels=True
            ),
        ),
        (
            f"{root}/horizon",
            rr.LineStrips3D([[[-12.0, 0, 0], [14.0, 0, 0]]], radii=0.04, colors=[(110, 110, 110)]),
        ),
        (f"{root}/body", _mesh(*_hull_mesh(), color)),
        (f"{root}/body/wing", _mesh(*_wing_mesh(params.S), color)),
        (
            f"{root}/velocity",
            rr.Arrows3D(
                vectors=[[14.0, 0, 0]], radii=0.12, colors=[_GREY], labels=["V"], show_labels=False
            ),
        ),
    ]
    # Each tip panel has the tip chord; its span dS / (2 chord) adds dS / 2 per side (to scale).
    span = tr.dS[rows, episode] / (2 * _WING_TIP_CHORD)
    span = np.where(np.abs(span) < 1e-4, 1e-4, span)  # a zero scale would make the matrix singular
    out = [
        _Series(
            f"{root}/body", "transform", t, {"quaternion": _pitch_quaternions(alpha0 + x[:, 2])}
        ),
        _Series(
            f"{root}/velocity",
            "transform",
            t,
            {"quaternion": _pitch_quaternions(flight_path_angle(x))},
        ),
    ]
    for name, side in (("morph_left", 1.0), ("morph_right", -1.0)):
        path = f"{root}/body/{name}"
        statics.append((path, _mesh(*_morph_panel(side), _MORPH_COLOR)))
        n = len(rows)
        translation = np.tile([0.0, side * (_WING_ROOT_Y + semi), 0.0], (n, 1))
        scale = np.stack([np.ones(n), span, np.ones(n)], axis=1)
        out.append(_Series(path, "transform", t, {"translation": translation, "scale": scale}))
    return out


# -- layout -------------------------------------------------------------------------------------


def make_blueprint(trajectories: list[Trajectory]) -> rrb.Blueprint:
    """One time-series panel per channel with every policy overlaid, and a 3D view."""
    names = [tr.policy for tr in trajectories]
    tracked = trajectories[0].tracked if trajectories else (False, False, True)

    def panel(title: str, leaf: str, shared: str | None = None, legend: bool = False):
        # Colours are the same in every panel, so a legend only where a panel adds series.
        contents = [f"/policies/{n}/{leaf}" for n in names] + ([shared] if shared else [])
        return rrb.TimeSeriesView(
            origin="/", contents=contents, name=title, plot_legend=rrb.PlotLegend(visible=legend)
        )

    states = [
        panel(f"{ch} [{u}]", ch, f"/reference/{ch}" if tracked[j] else None, j == 0 or tracked[j])
        for j, (ch, u) in enumerate(zip(CHANNELS, _STATE_UNITS, strict=True))
    ]
    disturbances = [
        panel(
            f"d_{ch} and estimates [{u}]", f"disturbance_estimate/{ch}", f"/disturbance/{ch}", True
        )
        for ch, u in zip(CHANNELS, _DISTURBANCE_UNITS, strict=True)
    ]
    controls = [
        panel("elevator [deg]", "elevator"),
        panel("dS [m^2]", "dS"),
        panel("adaptive parameters", "adaptive/**", legend=True),
    ]
    outcome = [panel("reward", "reward"), panel("Nys [g]", "Nys"), panel("mu [deg]", "mu")]
    height = _VEHICLE_SPACING * max(len(names), 1)
    eye = rrb.EyeControls3D(
        position=[-10.0, -14.0 - 0.9 * height, 8.0 + 0.35 * height],
        look_target=[4.0, 0.0, 0.0],
        eye_up=[0.0, 0.0, 1.0],
    )
    scene = rrb.Spatial3DView(
        origin="/",
        contents=[f"/policies/{n}/vehicle/**" for n in names],
        name="vehicles (gold: dS)",
        eye_controls=eye,
    )
    about = rrb.TextDocumentView(origin="/provenance", name="provenance")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Grid(*states, *disturbances, *controls, *outcome, grid_columns=3),
            rrb.Tabs(scene, about, active_tab=0),
            column_shares=[2.2, 1.0],
        ),
        rrb.TimePanel(timeline=TIMELINE, play_state="following", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


# -- provenance ---------------------------------------------------------------------------------


def _provenance(trajectories, episode: int, command: str | None) -> str:
    first = trajectories[0]
    lines = [
        "# hfv-gym episode",
        f"- command: `{command or 'benchmarks.view.log_trajectories (Python)'}`",
        f"- scenario: `{first.scenario}`, seed `{int(first.seeds[episode])}`",
        f"- policies: {', '.join(f'`{tr.policy}`' for tr in trajectories)}",
        f"- commit: `{commit()}`, rerun-sdk {rr.__version__}",
        "- angles in degrees, deviations from trim; the 3D body adds the trim alpha0 to theta",
    ]
    return "\n".join(lines)


# -- policies and the command line --------------------------------------------------------------


def make_policy(name: str, design):
    """A policy by name: the benchmark lookup (``benchmarks.policies.make_policy``): classical
    controllers from ``baselines``, plugins (registered ``hfv_gym.policies`` entry points and
    ``module:factory`` specs), shipped agents from ``agents``; ValueError for unknown names."""
    from benchmarks.policies import make_policy as lookup

    return lookup(name, design)


def record_episodes(
    scenario: str | Scenario, seed: int, policies: list[str], max_steps: int | None = None
):
    """Run each named policy on ``scenario`` (a name or a record) with ``seed``, one rollout
    per policy, each built on the scenario's design model."""
    design = design_model(make_config(scenario))
    built = [(name, make_policy(name, design)) for name in policies]  # unknown names fail first
    return [
        rollout(p, scenario, [seed], policy_name=entity_name(name), max_steps=max_steps)
        for name, p in built
    ]


def entity_name(name: str) -> str:
    """A policy's name as an entity-path part: a ``module:factory`` spec's colon is not allowed
    in one, so ``my_pkg.mod:make`` is logged as ``my_pkg.mod.make``."""
    return name.replace(":", ".")


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="hfv-view", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", help="scenario name (default pitch-hybrid; or --scenario-file)")
    p.add_argument(
        "--scenario-file",
        metavar="PATH",
        help="the scenario of this YAML or JSON file (hfv_gym.scenario_file)",
    )
    p.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    p.add_argument(
        "--policies",
        default=",".join(DEFAULT_POLICIES),
        help=f"comma-separated policy names (default {','.join(DEFAULT_POLICIES)})",
    )
    p.add_argument(
        "--out",
        help="write the recording to this .rrd file (default without a display: "
        "hfv-<scenario>-seed<seed>.rrd)",
    )
    p.add_argument("--spawn", action="store_true", help="spawn the viewer even without DISPLAY")
    p.add_argument(
        "--max-steps", type=int, default=None, help="cut episodes short (for quick looks)"
    )
    args = p.parse_args(argv)
    names = [s.strip() for s in args.policies.split(",") if s.strip()]
    prog = "hfv-view" if Path(sys.argv[0]).name == "hfv-view" else "python -m benchmarks.view"
    command = " ".join([prog] + (sys.argv[1:] if argv is None else list(argv)))
    try:
        if not names:
            raise ValueError(f"--policies names no policy: {args.policies!r}")
        _check_names([entity_name(n) for n in names])
        if args.scenario_file is not None and args.scenario is not None:
            raise ValueError("give --scenario or --scenario-file, not both")
        if args.scenario_file is not None:
            scenario = load_scenario(args.scenario_file)
        else:
            scenario = get_scenario(args.scenario or "pitch-hybrid")
        if args.max_steps is not None and args.max_steps < 1:
            raise ValueError(f"--max-steps must be >= 1, got {args.max_steps}")
        trajectories = record_episodes(scenario, args.seed, names, args.max_steps)
    except ValueError as err:
        p.error(str(err))
    spawn = args.spawn or has_display()
    label = f"{scenario.name.replace('/', '_')}-seed{args.seed}"
    out = args.out or (None if spawn else f"hfv-{label}.rrd")
    recording = rr.RecordingStream(APP_ID, recording_id=label)
    blueprint = make_blueprint(trajectories)
    sinks = []
    if spawn:
        recording.spawn(connect=False)
        sinks.append(rr.GrpcSink())
    if out:
        sinks.append(rr.FileSink(str(out)))
    recording.set_sinks(*sinks, default_blueprint=blueprint)
    recording.send_recording_name(f"{scenario.name} seed {args.seed}: {', '.join(names)}")
    params = PRESETS[scenario.preset]  # the plant that ran: a file's scenario is not looked up
    log_trajectories(trajectories, recording, params=params, command=command)
    recording.flush()
    recording.disconnect()
    for tr in trajectories:
        end = "terminated" if tr.terminated[0] else "ran"
        print(f"{tr.policy}: {end} {tr.t[tr.episode_length()[0] - 1]:.2f} s", file=sys.stderr)
    if out:
        print(f"wrote {out} (open it with: rerun {out})", file=sys.stderr)
    return 0


# -- the logging figure -------------------------------------------------------------------------


def _timed(log, trajectories) -> float:
    """Seconds to log ``trajectories`` into a fresh in-memory recording and flush it."""
    recording = rr.RecordingStream(APP_ID)
    memory = recording.memory_recording()  # noqa: F841  (kept alive so the sink keeps the data)
    tic = time.perf_counter()
    log(trajectories, recording)
    recording.flush()
    spent = time.perf_counter() - tic
    recording.disconnect()
    return spent


def figure_trajectories(
    scenario: str = "pitch-hybrid", seed: int = 0
) -> tuple[list[Trajectory], str]:
    """Four recorded 20 s episodes for the logging figure: the default policies where they exist,
    else four proportional-derivative feedbacks (same number of rows, fewer diagnostics)."""
    try:
        return record_episodes(scenario, seed, list(DEFAULT_POLICIES)), ",".join(DEFAULT_POLICIES)
    except (ValueError, ImportError):
        policies = [_PitchFeedback(kp) for kp in (1.0, 2.0, 3.0, 4.0)]
        return [
            rollout(p, scenario, [seed], policy_name=f"pd-{p.kp:g}") for p in policies
        ], "pd feedback x4"


class _PitchFeedback:
    """``delta_e = kp (theta - theta_c) + 0.5 q`` in observation units (degrees), as an action."""

    def __init__(self, kp: float) -> None:
        self.kp = kp

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        action = np.clip(0.1 * (self.kp * obs[:, 8] + 0.5 * obs[:, 1]), -1, 1)[:, None]
        return action.astype(np.float32), None


def logging_figures(repeats: int = 3) -> list[dict]:
    """The logging figure of ``hfv-bench perf``: four recorded 20 s episodes (2001 rows each)
    logged with ``send_columns`` against a 1 s target, and, for context, the same content logged
    row by row (``set_time`` + ``log``) against the ``send_columns`` time. Simulation not counted;
    one untimed warm-up round first (rerun's first call in a process initialises its pipeline)."""
    from benchmarks.perf import record

    trajectories, which = figure_trajectories()
    rows = int(trajectories[0].alive[:, 0].sum())
    _timed(log_trajectories, trajectories[:1])
    columns = min(_timed(log_trajectories, trajectories) for _ in range(repeats))
    naive = min(_timed(_log_rows, trajectories) for _ in range(max(1, repeats - 1)))
    label = f"{len(trajectories)} policies x {rows} rows ({which}, memory sink)"
    return [
        record(f"rerun send_columns: {label}", "s", columns, "target", 1.0, "<= 1.0"),
        record(
            f"rerun set_time + log row by row: {label}",
            "s",
            naive,
            "send_columns (figure above)",
            columns,
            "report",
        ),
    ]


if __name__ == "__main__":
    sys.exit(main())
