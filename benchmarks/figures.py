"""Figures in the manner of the paper's Figs 5-7, and the robustness envelopes (matplotlib, Agg).

Every figure is drawn from a results folder's recorded data (``traces.npz``: the first seed of
each traced scenario; ``metrics``: per-episode values) and stamped with the command and commit
that produced them.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hfv_gym.metrics import CHANNELS, DEG  # noqa: E402

UNITS = {"alpha": "deg", "q": "deg/s", "theta": "deg"}
_COLORS = plt.get_cmap("tab10").colors


def style(policy: str, policies: list[str]) -> dict:
    """The same colour and dash for a policy in every figure of a report (by its rank in
    ``policies``); past ten policies the colours repeat with dashed lines."""
    if policy not in policies:
        return {"color": "0.5", "linestyle": ":"}
    i = sorted(policies).index(policy)
    return {
        "color": _COLORS[i % len(_COLORS)],
        "linestyle": ("-", "--", "-.")[i // len(_COLORS) % 3],
    }


def _stamp(fig, meta: dict, extra: str = "") -> None:
    text = f"{meta.get('command', '?')} | commit {meta.get('commit', '?')[:20]}"
    if meta.get("rendered_by"):
        text += f" | drawn by {meta['rendered_by']} at {meta.get('rendered_commit', '?')[:20]}"
    if extra:
        text += f" | {extra}"
    fig.text(0.005, 0.003, text, fontsize=6, color="0.4", ha="left", va="bottom")


def _save(fig, path: Path, meta: dict, rect: tuple[float, float, float, float]) -> None:
    """Lay out within ``rect``, stamp the provenance, write ``path`` and free the figure."""
    fig.tight_layout(rect=rect)
    _stamp(fig, meta)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _policies_for(traces, scenario):
    return [p for (s, p) in traces if s == scenario]


def fig_states(
    path: Path,
    traces,
    scenario: str,
    policies: list[str],
    meta: dict,
    title: str,
    error_panel: bool = False,
) -> bool:
    """States against references, mu = theta - alpha (or, with ``error_panel``, ``|theta -
    theta_c|`` on a log scale, where good controllers differ), elevator and dS (Figs 5, 7)."""
    everyone = meta.get("policies", policies)
    policies = [p for p in policies if (scenario, p) in traces]
    if not policies:
        return False
    fig, axes = plt.subplots(3, 2, figsize=(11, 8.5), sharex=True)
    panels = [("alpha", 0), ("q", 1), ("theta", 2)]
    for p in policies:
        tr = traces[(scenario, p)]
        t, x = tr["t"], tr["state"]
        kw = dict(**style(p, everyone), label=p)
        for k, (_, c) in enumerate(panels):
            axes[k, 0].plot(t, x[:, c] / DEG, lw=1.1, **kw)
        if error_panel:
            e = np.abs(x[:, 2] - tr["reference"][:, 2]) / DEG
            axes[0, 1].semilogy(t, np.maximum(e, 1e-6), lw=0.9, **kw)
        else:
            axes[0, 1].plot(t, (x[:, 2] - x[:, 0]) / DEG, lw=1.1, **kw)
        axes[1, 1].plot(t, tr["elevator"] / DEG, lw=0.9, **kw)
    tr = traces[(scenario, policies[0])]
    for k, (name, c) in enumerate(panels):
        axes[k, 0].plot(tr["t"], tr["reference"][:, c] / DEG, "k--", lw=1, label="reference")
        axes[k, 0].set_ylabel(f"{name} ({UNITS[name]})")
    axes[0, 1].set_ylabel("|theta - theta_c| (deg)" if error_panel else "mu = theta - alpha (deg)")
    axes[1, 1].set_ylabel("elevator (deg)")
    axes[2, 1].plot(tr["t"], tr["dS"], "k", lw=1)
    axes[2, 1].set_ylabel("dS (m^2)")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="lower center",
        ncol=min(len(labels), 5),
        fontsize=8,
        frameon=False,
        bbox_to_anchor=(0.5, 0.015),
    )
    fig.suptitle(f"{title} — {scenario}, seed {int(tr['seed'])}")
    _save(fig, path, meta, rect=(0, 0.07, 1, 0.97))
    return True


def fig_disturbance(path: Path, traces, scenario: str, meta: dict) -> bool:
    """The disturbance d(t) and each controller's estimate (``disturbance_estimate``), Fig 6."""
    policies = [
        p
        for p in _policies_for(traces, scenario)
        if "diag_disturbance_estimate" in traces[(scenario, p)]
    ]
    if not policies:
        return False
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    tr0 = traces[(scenario, policies[0])]
    for c, name in enumerate(CHANNELS):
        axes[c].plot(tr0["t"], tr0["disturbance"][:, c], "k", lw=1.6, label="d(t) (eq 82)")
        for p in policies:
            tr = traces[(scenario, p)]
            est = np.atleast_2d(tr["diag_disturbance_estimate"].T).T
            if est.ndim == 2 and est.shape[1] > c:
                axes[c].plot(
                    tr["t"],
                    est[:, c],
                    lw=0.9,
                    **style(p, meta.get("policies", policies)),
                    label=f"estimate: {p}",
                )
        # the observers' start-up transient would hide the tracking: scale to the signals after 1 s
        later = tr0["t"] > 1.0
        spans = [np.abs(tr0["disturbance"][:, c]).max() * 1.5]
        for p in policies:
            est = np.atleast_2d(traces[(scenario, p)]["diag_disturbance_estimate"].T).T
            if est.ndim == 2 and est.shape[1] > c and later.any():
                spans.append(np.nanmax(np.abs(est[later[: len(est)], c])))
        lim = 1.1 * max(spans)
        if lim > 0 and np.isfinite(lim):
            axes[c].set_ylim(-lim, lim)
        axes[c].set_ylabel(f"d_{name}")
        axes[c].grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(
        f"Disturbance and its estimate — {scenario}, seed {int(tr0['seed'])} "
        "(estimates are lumped: they include model mismatch)"
    )
    _save(fig, path, meta, rect=(0, 0.02, 1, 0.97))
    return True


def fig_envelope(path: Path, df, sweep: dict, meta: dict) -> bool:
    """Median and interquartile range of theta IAE against the swept value, one line per policy."""
    keys = {s.get("source", s["key"]): s["value"] for s in sweep["scenarios"]}
    d = df[df.scenario.isin(keys) & (df.channel == "theta") & (df.metric == "iae")].copy()
    if d.empty:
        return False
    d["x"] = d.scenario.map(keys)
    fig, ax = plt.subplots(figsize=(8, 5))
    everyone = meta.get("policies", sorted(set(d.policy)))
    lost = []
    for policy, g in d.groupby("policy"):
        q = g.groupby("x")["value"].quantile([0.25, 0.5, 0.75]).unstack().sort_index()
        finite = np.isfinite(q[0.5])
        (line,) = ax.plot(
            q.index[finite],
            q[0.5][finite],
            marker="o",
            lw=1.3,
            ms=3,
            label=policy,
            **style(policy, everyone),
        )
        ax.fill_between(
            q.index,
            q[0.25].clip(upper=1e6),
            q[0.75].clip(upper=1e6),
            color=line.get_color(),
            alpha=0.15,
        )
        lost.append((q.index[~finite], line.get_color()))
    ax.set_yscale("log")
    top = ax.get_ylim()[1]
    for xs, c in lost:
        if len(xs):
            ax.plot(xs, np.full(len(xs), top), "x", color=c, ms=9, mew=2, clip_on=False)
    if sweep["name"] == "noise":
        ax.set_xscale("symlog", linthresh=1e-4)
        ax.set_xlim(left=0)
    ax.set_xlabel(f"{sweep['label']} ({sweep['unit']})")
    ax.set_ylabel("theta IAE (rad s), median and IQR over seeds")
    ax.set_title(
        f"{_sweep_base(sweep)}, {sweep['label']} swept (x at the top: median episode lost control)",
        fontsize=10,
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    _save(fig, path, meta, rect=(0, 0.03, 1, 1))
    return True


def make_all(folder: Path, df, traces, meta: dict) -> dict[str, str]:
    """Draw every figure the data allows; return ``{file name: caption}``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    made = {}
    all_policies = list(dict.fromkeys(df["policy"]))
    nominal = [p for p in ("ndi-nominal",) if p in all_policies] or all_policies[:1]
    if fig_states(
        folder / "fig5_paper_nominal.png",
        traces,
        "paper-nominal",
        nominal,
        meta,
        "Fig 5 analogue: nominal variable-structure NDI",
    ):
        made["fig5_paper_nominal.png"] = (
            "Fig 5 analogue: paper-nominal, the literal nominal NDI "
            "(theta ramps: the paper's references are infeasible)"
        )
    if fig_disturbance(folder / "fig6_disturbance.png", traces, "paper-hybrid", meta):
        made["fig6_disturbance.png"] = (
            "Fig 6 analogue: paper-hybrid, d(t) and the controllers' estimates"
        )
    if fig_states(
        folder / "fig7_paper_hybrid.png",
        traces,
        "paper-hybrid",
        all_policies,
        meta,
        "Fig 7 analogue: controllers compared",
    ):
        made["fig7_paper_hybrid.png"] = "Fig 7 analogue: paper-hybrid, every policy, first seed"
    if fig_states(
        folder / "pitch_hybrid.png",
        traces,
        "pitch-hybrid",
        all_policies,
        meta,
        "Feasible task: theta step",
        error_panel=True,
    ):
        made["pitch_hybrid.png"] = (
            "pitch-hybrid (the feasible theta task), every policy, first seed"
        )
    by_name: dict[str, dict[str, dict]] = {}
    for sweep in meta.get("sweeps", []):
        by_name.setdefault(sweep["name"], {})[sweep.get("plant", "linear")] = sweep
    for sweep_name, plants in by_name.items():
        name = f"envelope_{sweep_name}.png"
        if len(plants) > 1:  # the same sweep on the linear model and the winged cone
            if fig_plant_envelope(folder / name, df, plants, meta):
                sweep = next(iter(plants.values()))
                made[name] = (f"Linear model against its nonlinear truth: theta IAE and loss "
                              f"of control against the {sweep['label']}, both plants")  # fmt: skip
            continue
        sweep = next(iter(plants.values()))
        if fig_envelope(folder / name, df, sweep, meta):
            made[name] = (f"Robustness envelope: theta IAE against {sweep['label']} on "
                          f"{_sweep_base(sweep)}")
    return made


def fig_plant_envelope(path: Path, df, plants: dict[str, dict], meta: dict) -> bool:
    """One sweep on two plants: median theta IAE (left) and the fraction of episodes that lost
    control (right) against the swept value, per policy: solid on the nonlinear winged cone,
    dashed on its linearization, in the policy's colour."""
    series = {}
    for plant, sweep in plants.items():
        keys = {s.get("source", s["key"]): s["value"] for s in sweep["scenarios"]}
        d = df[df.scenario.isin(keys)].copy()
        d["x"] = d.scenario.map(keys)
        series[plant] = d
    if all(d.empty for d in series.values()):
        return False
    sweep = next(iter(plants.values()))
    everyone = meta.get("policies", sorted(set(df.policy)))
    fig, (ax_iae, ax_lost) = plt.subplots(1, 2, figsize=(12, 5))
    dashes = {"winged-cone": "-", "linear": "--"}
    for plant, d in series.items():
        iae = d[(d.channel == "theta") & (d.metric == "iae")]
        lost = d[(d.channel == "episode") & (d.metric == "loss_of_control")]
        for policy, g in iae.groupby("policy"):
            kw = dict(color=style(policy, everyone)["color"], linestyle=dashes.get(plant, ":"))
            median = g.groupby("x")["value"].median().sort_index()
            finite = np.isfinite(median)
            ax_iae.plot(median.index[finite], median[finite], marker="o", ms=3, lw=1.3,
                        label=f"{policy} ({plant})", **kw)  # fmt: skip
            rate = lost[lost.policy == policy].groupby("x")["value"].mean().sort_index()
            ax_lost.plot(rate.index, rate, marker="o", ms=3, lw=1.3, **kw)
    ax_iae.set_yscale("log")
    for ax in (ax_iae, ax_lost):
        ax.set_xlabel(f"{sweep['label']} ({sweep['unit']})")
        ax.grid(alpha=0.3, which="both")
    ax_iae.set_ylabel("theta IAE (rad s), median over seeds (lost episodes: inf, not drawn)")
    ax_lost.set_ylabel("fraction of episodes that lost control")
    ax_lost.set_ylim(-0.05, 1.05)
    ax_iae.legend(fontsize=7)
    base = _sweep_base(sweep).split("/")[-1]
    fig.suptitle(f"{base}, {sweep['label']} swept: nonlinear winged cone (solid) against its "
                 "linearization at trim (dashed)", fontsize=10)  # fmt: skip
    _save(fig, path, meta, rect=(0, 0.03, 1, 0.96))
    return True


def _sweep_base(sweep: dict) -> str:
    """The scenario a sweep varies: its scenarios' keys up to the last ``/``."""
    return sweep["scenarios"][0]["key"].rsplit("/", 1)[0]
