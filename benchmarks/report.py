"""Tables, figures and ``report.md`` from a results folder, without re-running anything.

A results folder (``hfv-bench run --out DIR``) holds ``metrics.parquet`` / ``metrics.csv`` (tidy:
scenario, policy, seed, channel, metric, value), ``traces.npz`` (the first seed's time series of
the traced scenarios), ``metadata.json`` (provenance and the suite's layout) and the per-unit
store, and ``margins.csv`` (:mod:`benchmarks.margins`). :func:`render` writes ``summary.csv``,
``paired.csv``, ``report.md``, ``report.html`` (the same, one self-contained page) and
``figures/*.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from baselines.tuning import TUNED_SUFFIX, UNTUNED
from benchmarks.policies import REFERENCE_POLICY
from benchmarks.sign_asymmetry import sign_asymmetry_section
from benchmarks.suite import THETA_STEP_BASE, WINGED_CONE_PREFIX
from hfv_gym.metrics import DEG, HIGHER_IS_BETTER
from hfv_gym.stats import paired_difference, summarize

HEADLINE_SCENARIO = "pitch-hybrid"
#: The headline's second table: the same flight with the realistic servo and a step of delay.
ACTUATED_SCENARIO = "pitch-actuated"

#: Table 4 of the paper (IV-B, the conditions of paper-hybrid). None: "—" in the paper.
PAPER_TABLE4 = {
    "state-of-art scheme [26]": {
        "t_s,max": None,
        "t_s,min": 6.96,
        "e_ss,max": math.inf,
        "e_ss,min": 0.0003,
        "O_v,max": None,
        "O_v,min": 16.65,
    },
    "nominal VS-NDI": {
        "t_s,max": 7.95,
        "t_s,min": 5.01,
        "e_ss,max": 2.6,
        "e_ss,min": 0.0003,
        "O_v,max": 30.39,
        "O_v,min": 17.91,
    },
    "adaptive sliding-mode VS-NDI": {
        "t_s,max": 5.28,
        "t_s,min": 1.61,
        "e_ss,max": 0.0004,
        "e_ss,min": 0.0001,
        "O_v,max": 7.50,
        "O_v,min": 0.03,
    },
}
#: Our controllers that implement the paper's columns (the [26] scheme is not implemented).
TABLE4_POLICIES = {"nominal VS-NDI": "ndi-nominal", "adaptive sliding-mode VS-NDI": "ndi-hybrid"}
TABLE4_ROWS = ("t_s,max", "t_s,min", "e_ss,max", "e_ss,min", "O_v,max", "O_v,min")


# -- loading ---------------------------------------------------------------------------------


def load_metrics(folder: Path) -> pd.DataFrame:
    folder = Path(folder)
    if (folder / "metrics.parquet").exists():
        return pd.read_parquet(folder / "metrics.parquet")
    if (folder / "metrics.csv").exists():
        return pd.read_csv(folder / "metrics.csv")
    raise ValueError(
        f"{folder} holds no metrics.parquet or metrics.csv: "
        f"run `hfv-bench run --out {folder}` first"
    )


def save_traces(path: Path, traces: dict[tuple[str, str], dict[str, np.ndarray]]) -> None:
    arrays, index = {}, []
    for n, ((scenario, policy), trace) in enumerate(sorted(traces.items())):
        index.append(json.dumps([scenario, policy]))
        for name, value in trace.items():
            arrays[f"t{n}__{name}"] = value
    arrays["index"] = np.array(index, dtype=str)
    np.savez_compressed(path, **arrays)


def load_traces(path: Path) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    if not Path(path).exists():
        return {}
    out: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    with np.load(path, allow_pickle=False) as z:
        keys = [tuple(json.loads(s)) for s in z["index"]]
        for n, key in enumerate(keys):
            prefix = f"t{n}__"
            out[key] = {k[len(prefix) :]: z[k] for k in z.files if k.startswith(prefix)}
    return out


# -- tables ----------------------------------------------------------------------------------


def summary_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per (scenario, policy, channel, metric): n, mean, median, IQM and their 95 % intervals."""
    rows = []
    for (scenario, policy, channel, metric), g in df.groupby(
        ["scenario", "policy", "channel", "metric"], sort=False
    ):
        rows.append(
            {
                "scenario": scenario,
                "policy": policy,
                "channel": channel,
                "metric": metric,
                **summarize(g["value"].to_numpy()),
            }
        )
    return pd.DataFrame(rows)


def paired_table(df: pd.DataFrame, reference: str = REFERENCE_POLICY) -> pd.DataFrame:
    """Per (scenario, policy, channel, metric): paired ``policy - reference`` over shared seeds."""
    if reference not in set(df["policy"]):
        return pd.DataFrame()
    wide = df.pivot_table(
        index=["scenario", "channel", "metric", "seed"],
        columns="policy",
        values="value",
        aggfunc="first",
    )
    rows = []
    for (scenario, channel, metric), g in wide.groupby(level=[0, 1, 2], sort=False):
        y = g[reference].to_numpy()
        for policy in g.columns:
            if policy == reference:
                continue
            x = g[policy].to_numpy()
            if np.all(np.isnan(x)) or np.all(np.isnan(y)):
                continue
            s = paired_difference(x, y, lower_is_better=metric not in HIGHER_IS_BETTER)
            rows.append(
                {
                    "scenario": scenario,
                    "policy": policy,
                    "reference": reference,
                    "channel": channel,
                    "metric": metric,
                    **s,
                }
            )
    return pd.DataFrame(rows)


def _cell(summary: pd.DataFrame, scenario, policy, channel, metric) -> pd.Series | None:
    m = summary[
        (summary.scenario == scenario)
        & (summary.policy == policy)
        & (summary.channel == channel)
        & (summary.metric == metric)
    ]
    return None if m.empty else m.iloc[0]


def _row(cells) -> str:
    """One markdown table row."""
    return "| " + " | ".join(cells) + " |"


def fmt(v: float, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


def policy_order(summary: pd.DataFrame, scenario: str = HEADLINE_SCENARIO) -> list[str]:
    """Policies by median theta IAE on ``scenario`` (best first), then any others."""
    policies = list(dict.fromkeys(summary["policy"]))
    s = summary[
        (summary.scenario == scenario) & (summary.channel == "theta") & (summary.metric == "iae")
    ]
    key = dict(zip(s.policy, s["median"]))
    return sorted(policies, key=lambda p: (key.get(p, math.inf), p))


def headline_table(
    summary: pd.DataFrame, paired: pd.DataFrame, scenario: str = HEADLINE_SCENARIO
) -> str:
    """The README's table: the headline scenario per policy, Markdown."""
    lines = [
        f"**{scenario}** (median over seeds; [95 % bootstrap CI]; paired differences against "
        f"`{REFERENCE_POLICY}` on the same seeds)",
        "",
        "| policy | theta IAE (rad s) | overshoot (%) | settling 2 % (s) | settling 5 % (s) | "
        "loss of control | dIAE vs repair (rad s) | P(improvement), unpaired (rliable) | "
        "paired win rate |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    if paired.empty:
        lines.insert(1, f"(`{REFERENCE_POLICY}` was not run: no paired differences)")
    for policy in policy_order(summary, scenario):
        iae = _cell(summary, scenario, policy, "theta", "iae")
        if iae is None:
            continue
        os_ = _cell(summary, scenario, policy, "theta", "overshoot")
        s2 = _cell(summary, scenario, policy, "theta", "settling_time_2pct")
        s5 = _cell(summary, scenario, policy, "theta", "settling_time_5pct")
        loc = _cell(summary, scenario, policy, "episode", "loss_of_control")
        d = None
        if not paired.empty:
            m = paired[
                (paired.scenario == scenario)
                & (paired.policy == policy)
                & (paired.channel == "theta")
                & (paired.metric == "iae")
            ]
            d = None if m.empty else m.iloc[0]
        diff = (
            "(reference)"
            if policy == REFERENCE_POLICY
            else (
                "n/a"
                if d is None
                else f"{fmt(d['median'])} [{fmt(d['median_lo'])}, {fmt(d['median_hi'])}]"
            )
        )
        if policy == REFERENCE_POLICY:
            p_imp = win = ""
        elif d is None:
            p_imp = win = "n/a"
        else:
            p_imp, win = f"{d['p_improvement']:.2f}", f"{d['win_rate']:.2f}"
        lines.append(
            f"| {policy} | {fmt(iae['median'])} "
            f"[{fmt(iae['median_lo'])}, {fmt(iae['median_hi'])}] | "
            f"{fmt(os_['median'])} | {fmt(s2['median'])} | {fmt(s5['median'])} | "
            f"{loc['mean']:.0%} | {diff} | {p_imp} | {win} |"
        )
    return "\n".join(lines)


def actuator_effect(summary: pd.DataFrame, ideal: str = HEADLINE_SCENARIO,
                    actuated: str = ACTUATED_SCENARIO) -> str:  # fmt: skip
    """What the servo does to the ranking: each policy's rank, median theta IAE and loss rate
    on ``ideal`` and ``actuated``, then the sentences the numbers say."""

    def by_policy(scenario, channel, metric, column):
        s = summary[(summary.scenario == scenario) & (summary.channel == channel)
                    & (summary.metric == metric)]  # fmt: skip
        return dict(zip(s.policy, s[column]))

    iae = {sc: by_policy(sc, "theta", "iae", "median") for sc in (ideal, actuated)}
    lost = {sc: by_policy(sc, "episode", "loss_of_control", "mean") for sc in (ideal, actuated)}
    both = [p for p in policy_order(summary, actuated) if p in iae[ideal] and p in iae[actuated]]
    if not both:
        return ""
    rank = {sc: {p: i + 1 for i, p in enumerate(sorted(both, key=lambda p: (
        lost[sc].get(p, 0.0), iae[sc][p])))} for sc in (ideal, actuated)}  # fmt: skip
    lines = [
        f"**What the servo does to the ranking** ({ideal} -> {actuated}; ranked by loss of "
        "control, then median theta IAE)",
        "",
        f"| policy | rank {ideal} | rank {actuated} | theta IAE {ideal} | theta IAE {actuated} "
        f"| loss {ideal} | loss {actuated} |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in sorted(both, key=lambda p: rank[actuated][p]):
        lines.append(
            f"| {p} | {rank[ideal][p]} | {rank[actuated][p]} | {fmt(iae[ideal][p])} | "
            f"{fmt(iae[actuated][p])} | {lost[ideal].get(p, 0.0):.0%} | "
            f"{lost[actuated].get(p, 0.0):.0%} |"
        )
    losing = [p for p in both if lost[actuated].get(p, 0.0) > 0]
    moved = [p for p in both if rank[ideal][p] != rank[actuated][p]]
    best_ideal = min(both, key=lambda p: rank[ideal][p])
    best_actuated = min(both, key=lambda p: rank[actuated][p])
    lines += ["", (
        f"The best on {ideal} is `{best_ideal}`, on {actuated} `{best_actuated}`. "
        f"{len(moved)} of {len(both)} policies change rank; {len(losing)} "
        f"{'loses' if len(losing) == 1 else 'lose'} control in some episode of {actuated}" + (f" ({', '.join(f'`{p}`' for p in losing)})." if losing
                                    else ".")
    )]  # fmt: skip
    only_ideal = sorted(set(iae[ideal]) - set(iae[actuated]))
    if only_ideal:
        lines += ["", f"Not run on {actuated}: {', '.join(f'`{p}`' for p in only_ideal)} (trained "
                      "on HFV-v0, whose observation has no deflection sensor)."]  # fmt: skip
    return "\n".join(lines)


def scenario_lines(summary: pd.DataFrame, skip: str = HEADLINE_SCENARIO) -> str:
    """One line per other scenario: median theta IAE per policy (and loss-of-control rate)."""
    policies = policy_order(summary)
    scenarios = [s for s in dict.fromkeys(summary["scenario"]) if s != skip]
    if not scenarios:
        return "(no other scenario was run)"
    lines = [
        "Median theta IAE (rad s) per scenario; `(k/n lost)` where episodes lost control:",
        "",
        _row(["scenario", *policies]),
        "|---" * (len(policies) + 1) + "|",
    ]
    for scenario in scenarios:
        cells = []
        for policy in policies:
            iae = _cell(summary, scenario, policy, "theta", "iae")
            loc = _cell(summary, scenario, policy, "episode", "loss_of_control")
            if iae is None:
                cells.append("")
                continue
            lost = int(round(loc["mean"] * loc["n"])) if loc is not None else 0
            cells.append(fmt(iae["median"]) + (f" ({lost}/{loc['n']} lost)" if lost else ""))
        lines.append(_row([scenario, *cells]))
    return "\n".join(lines)


def alias_note(meta: dict) -> str:
    """Sweep points identical to the base scenario were not run twice: say which."""
    same = [
        f"`{s['key']}` (as `{s['source']}`)"
        for sweep in meta.get("sweeps", [])
        for s in sweep["scenarios"]
        if s.get("source", s["key"]) != s["key"]
    ]
    if not same:
        return ""
    return (
        f"{', '.join(same)}: identical to the scenario named, so the envelopes use its results "
        "at those points."
    )


def tuned_note(summary: pd.DataFrame) -> str:
    """Which policies are a controller's tuned twin, and why ``ndi-nonlinear`` has none; empty
    when the run has no ``@tuned`` policy."""
    policies = list(dict.fromkeys(summary["policy"]))
    tuned = [p for p in policies if p.endswith(TUNED_SUFFIX)]
    if not tuned:
        return ""
    text = (
        f"{', '.join(f'`{p}`' for p in tuned)}: the controller with the gains `hfv-tune` tuned on "
        "`train` (instant elevator) or `train-actuated` (servo, delay), the agents' training "
        "scenarios and objective, beside the same controller as designed (`docs/tuning.md`); "
        "the paper's four keep their structure, only their gains are tuned."
    )
    for name, why in UNTUNED.items():
        if name in policies:
            text += f" `{name}` has no tuned twin: {why}."
    return text


# -- the winged cone: the linear model against its nonlinear truth ------------------------------

#: A linear design "holds" at a point of the theta-step envelope when no nonlinear episode lost
#: control and the nonlinear median theta IAE is within this fraction of the linear one's.
HOLD_TOLERANCE = 0.25


def winged_cone_pairs(summary: pd.DataFrame) -> list[tuple[str, str, str]]:
    """``(name, linear key, nonlinear key)`` of every winged-cone scenario run on both plants
    (``wc-linear/<name>`` and ``wc/<name>``, :data:`benchmarks.suite.WINGED_CONE_PREFIX`)."""
    lin, nonlin = WINGED_CONE_PREFIX["linear"] + "/", WINGED_CONE_PREFIX["winged-cone"] + "/"
    ran = set(summary["scenario"])
    return [(k[len(nonlin):], lin + k[len(nonlin):], k) for k in dict.fromkeys(summary["scenario"])
            if k.startswith(nonlin) and lin + k[len(nonlin):] in ran]  # fmt: skip


def _iae_and_lost(summary, scenario, policy):
    """(median theta IAE, episodes lost, episodes) of ``policy`` on ``scenario``, or None."""
    iae = _cell(summary, scenario, policy, "theta", "iae")
    if iae is None:
        return None
    loc = _cell(summary, scenario, policy, "episode", "loss_of_control")
    n = int(loc["n"]) if loc is not None else int(iae["n"])
    lost = int(round(loc["mean"] * loc["n"])) if loc is not None else 0
    return float(iae["median"]), lost, n


def _ratio(nonlinear: float, linear: float) -> str:
    if not (math.isfinite(nonlinear) and math.isfinite(linear)) or linear <= 0:
        return "n/a"
    return f"{nonlinear / linear:.3g}"


def _step_of(name: str) -> float | None:
    """The theta step (deg) of an envelope point's name (``pitch-nominal/theta_step=3``)."""
    marker = "/theta_step="
    return float(name.split(marker)[1]) if marker in name else None


def winged_cone_table(summary: pd.DataFrame) -> str:
    """Per policy and scenario of the group (the envelope's points excluded): theta IAE and
    loss of control on the linear model and on the nonlinear winged cone, side by side."""
    pairs = [p for p in winged_cone_pairs(summary) if _step_of(p[0]) is None]
    if not pairs:
        return ""
    lines = [
        "| policy | scenario | theta IAE, linear (rad s) | theta IAE, nonlinear (rad s) | "
        "nonlinear / linear | lost, linear | lost, nonlinear |",
        "|---|---|---|---|---|---|---|",
    ]
    for policy in policy_order(summary, pairs[0][2]):
        for name, lin, nonlin in pairs:
            a, b = _iae_and_lost(summary, lin, policy), _iae_and_lost(summary, nonlin, policy)
            if a is None or b is None:
                continue
            lines.append(_row([policy, name, fmt(a[0]), fmt(b[0]), _ratio(b[0], a[0]),
                               f"{a[1]}/{a[2]}", f"{b[1]}/{b[2]}"]))  # fmt: skip
    return "\n".join(lines)


def theta_step_envelope(summary: pd.DataFrame) -> dict[str, list[tuple]]:
    """Per policy, ``(step deg, linear (iae, lost, n), nonlinear (iae, lost, n))`` over the
    theta-step envelope, by step."""
    points = sorted((_step_of(name), lin, nonlin) for name, lin, nonlin in
                    winged_cone_pairs(summary) if _step_of(name) is not None)  # fmt: skip
    out: dict[str, list[tuple]] = {}
    for policy in policy_order(summary, points[0][2] if points else HEADLINE_SCENARIO):
        rows = [(step, _iae_and_lost(summary, lin, policy), _iae_and_lost(summary, nonlin, policy))
                for step, lin, nonlin in points]  # fmt: skip
        rows = [r for r in rows if r[1] is not None and r[2] is not None]
        if rows:
            out[policy] = rows
    return out


def holds_up_to(rows: list[tuple], tolerance: float = HOLD_TOLERANCE) -> float | None:
    """The largest step up to which every point of ``rows`` (:func:`theta_step_envelope`'s)
    holds on the nonlinear plant, None if the smallest does not."""
    held = None
    for step, (lin_iae, _, _), (nl_iae, nl_lost, _) in rows:
        finite = math.isfinite(nl_iae) and math.isfinite(lin_iae)
        if nl_lost or not finite or nl_iae > (1.0 + tolerance) * lin_iae:
            break
        held = step
    return held


def theta_step_table(summary: pd.DataFrame) -> str:
    """The theta-step envelope as a table: per policy and step, the median theta IAE on the
    linear and the nonlinear plant (with the episodes lost), and how far each design holds."""
    envelope = theta_step_envelope(summary)
    if not envelope:
        return ""
    steps = sorted({r[0] for rows in envelope.values() for r in rows})
    lines = [
        _row(["policy", *[f"{s:g} deg: linear / nonlinear" for s in steps], "holds up to"]),
        "|---" * (len(steps) + 2) + "|",
    ]
    for policy, rows in envelope.items():
        by_step = {r[0]: r for r in rows}
        cells = []
        for step in steps:
            if step not in by_step:
                cells.append("")
                continue
            _, (a, a_lost, n), (b, b_lost, _) = by_step[step]
            lost = f" ({a_lost}/{n}, {b_lost}/{n} lost)" if a_lost or b_lost else ""
            cells.append(f"{fmt(a)} / {fmt(b)}{lost}")
        held = holds_up_to(rows)
        cells.append("below the smallest step" if held is None else f"{held:g} deg")
        lines.append(_row([policy, *cells]))
    return "\n".join(lines)


def winged_cone_section(summary: pd.DataFrame, meta: dict | None = None) -> list[str]:
    """The report's section "Linear model against its nonlinear truth", empty without the
    winged-cone group's cells; with the policies whose design failed there (``meta["not_run"]``,
    :func:`benchmarks.runner.winged_cone_not_buildable`)."""
    table, envelope = winged_cone_table(summary), theta_step_table(summary)
    if not table and not envelope:
        return []
    not_run = (meta or {}).get("not_run") or {}
    failed = [f"`{p}` ({e['reason']})" for p, e in not_run.items()]
    parts = [
        "## Linear model against its nonlinear truth",
        "",
        "Every policy flies the same scenarios, seeds and draws twice: on the nonlinear winged "
        "cone at its Mach 15 trim (`wc/...`, `hfv_gym/HFVWingedCone-v0`) and on its "
        "linearization there (`wc-linear/...`, HFV-v1 on the `wc-m15` preset), each built on "
        "the same design model, that linearization (`docs/winged-cone.md`). Median theta IAE "
        "over seeds; lost: episodes that lost control, of those run.",
        "",
    ]
    if table:
        parts += [table, ""]
    if envelope:
        parts += [
            f"**The theta-step envelope** (`{THETA_STEP_BASE}` with a theta step of 1-10 deg): "
            "median theta IAE on the linear / the nonlinear plant. A design *holds* at a step "
            "when no nonlinear episode lost control and its nonlinear median IAE is within "
            f"{HOLD_TOLERANCE:.0%} of the linear one; \"holds up to\" is the largest step of "
            "the sweep up to which it holds at every step.",
            "",
            envelope,
            "",
        ]
    if failed:
        parts += ["Not run on the group, their design failing on the `wc-m15` linearization: "
                  + "; ".join(failed) + ".", ""]  # fmt: skip
    return parts


def table4(df: pd.DataFrame, scenario: str = "paper-hybrid") -> dict[str, dict[str, float]]:
    """The paper's Table 4 layout from our episodes: per policy, max and min over channels of the
    per-channel median (over seeds) of settling time (2 % band, s), steady-state error (deg, or
    deg/s for q) and overshoot (%). Channels without a step (q_c = 0) have no step metrics and do
    not enter the max and min."""
    out = {}
    d = df[df.scenario == scenario]
    names = {"t_s": "settling_time_2pct", "e_ss": "steady_state_error", "O_v": "overshoot"}
    for policy, g in d.groupby("policy", sort=False):
        row = {}
        for short, metric in names.items():
            per_channel = g[g.metric == metric].groupby("channel")["value"].median().dropna()
            if short == "e_ss":
                per_channel = per_channel / DEG
            row[f"{short},max"] = float(per_channel.max()) if len(per_channel) else math.nan
            row[f"{short},min"] = float(per_channel.min()) if len(per_channel) else math.nan
        out[policy] = row
    return out


def table4_markdown(df: pd.DataFrame) -> str:
    ours = table4(df)
    cols = list(PAPER_TABLE4)
    ours_cols = [p for p in ("ndi-nominal", "ndi-hybrid", REFERENCE_POLICY) if p in ours]
    header = ["indicator"] + [f"paper: {c}" for c in cols] + [f"ours: {p}" for p in ours_cols]
    lines = [_row(header), "|---" * len(header) + "|"]
    for r in TABLE4_ROWS:
        cells = [r]
        for c in cols:
            v = PAPER_TABLE4[c][r]
            cells.append(
                "—"
                if v is None
                else ("∞" if math.isinf(v) else f"{v:g}" + (" %" if r.startswith("O") else ""))
            )
        for p in ours_cols:
            v = ours[p][r]
            cells.append(fmt(v, 3) + (" %" if r.startswith("O") and not math.isnan(v) else ""))
        lines.append(_row(cells))
    return "\n".join(lines)


def key_metrics_table(summary: pd.DataFrame, scenario: str) -> str:
    """All policies on one scenario: median [CI] of the main metrics of every tracked channel."""
    s = summary[summary.scenario == scenario]
    channels = [c for c in ("alpha", "q", "theta") if c in set(s.channel)]
    columns = [
        (c, m)
        for c in channels
        for m in ("iae", "overshoot", "settling_time_2pct", "steady_state_error")
    ]
    columns += [
        ("elevator", "control_effort"),
        ("elevator", "control_tv"),
        ("elevator", "saturation_time"),
        ("constraint", "alpha_excess_time"),
        ("constraint", "q_excess_time"),
        ("constraint", "peak_load_factor"),
        ("episode", "loss_of_control"),
    ]
    header = ["policy"] + [f"{c} {m}" for c, m in columns]
    lines = [_row(header), "|---" * len(header) + "|"]
    for policy in policy_order(summary):
        cells = [policy]
        present = False
        for c, m in columns:
            x = _cell(summary, scenario, policy, c, m)
            if x is None:
                cells.append("")
                continue
            present = True
            if m == "loss_of_control":
                cells.append(f"{x['mean']:.0%}")
            else:
                cells.append(
                    f"{fmt(x['median'])} [{fmt(x['median_lo'], 2)}, {fmt(x['median_hi'], 2)}]"
                )
        if present:
            lines.append(_row(cells))
    return "\n".join(lines)


def paired_markdown(paired: pd.DataFrame, scenario: str = HEADLINE_SCENARIO) -> str:
    if paired.empty:
        return f"(no paired comparison: `{REFERENCE_POLICY}` was not run)"
    p = paired[paired.scenario == scenario]
    metrics = [
        ("theta", "iae"),
        ("theta", "itae"),
        ("theta", "overshoot"),
        ("theta", "settling_time_2pct"),
        ("theta", "steady_state_error"),
        ("elevator", "control_effort"),
        ("elevator", "control_tv"),
    ]
    header = ["policy"] + [f"{c} {m}" for c, m in metrics]
    lines = [_row(header), "|---" * len(header) + "|"]
    for policy in dict.fromkeys(p.policy):
        cells = [policy]
        for c, m in metrics:
            x = p[(p.policy == policy) & (p.channel == c) & (p.metric == m)]
            if x.empty:
                cells.append("")
                continue
            x = x.iloc[0]
            cells.append(
                f"{fmt(x['median'])} [{fmt(x['median_lo'], 2)}, {fmt(x['median_hi'], 2)}], "
                f"P={x['p_improvement']:.2f}, W={x['win_rate']:.2f}"
            )
        lines.append(_row(cells))
    return "\n".join(lines)


#: The constraint table's columns: (channel, metric, header, factor from SI to the header's unit).
CONSTRAINT_COLUMNS = (
    ("constraint", "alpha_excess_time", "time beyond alpha limit (s)", 1.0),
    ("constraint", "q_excess_time", "time beyond q limit (s)", 1.0),
    ("constraint", "peak_q", "peak abs q (deg/s)", 1.0 / DEG),
    ("constraint", "peak_load_factor", "peak load factor (g)", 1.0),
    ("elevator", "saturation_time", "time at position limit (s)", 1.0),
    ("elevator", "rate_limit_time", "time at rate limit (s)", 1.0),
    ("elevator", "peak_rate", "peak elevator rate (deg/s)", 1.0 / DEG),
)


def constraint_table(summary: pd.DataFrame, scenario: str = HEADLINE_SCENARIO) -> str:
    """Median [95 % CI] of the constraint metrics per policy on ``scenario``, Markdown."""
    header = ["policy"] + [c[2] for c in CONSTRAINT_COLUMNS]
    lines = [_row(header), "|---" * len(header) + "|"]
    for policy in policy_order(summary, scenario):
        cells, present = [policy], False
        for channel, metric, _, factor in CONSTRAINT_COLUMNS:
            x = _cell(summary, scenario, policy, channel, metric)
            if x is None:
                cells.append("")
                continue
            present = True
            if math.isnan(x["median"]):  # no rate limit to be at
                cells.append("n/a")
                continue
            cells.append(f"{fmt(x['median'] * factor)} [{fmt(x['median_lo'] * factor, 2)}, "
                         f"{fmt(x['median_hi'] * factor, 2)}]")  # fmt: skip
        if present:
            lines.append(_row(cells))
    return "\n".join(lines)


def constraint_note(meta: dict, scenario: str = HEADLINE_SCENARIO) -> str:
    limits = meta.get("scenarios", {}).get(scenario, {}).get("constraints")
    if not limits:
        return "The scenario's limits are those of `hfv_gym.constraints.Constraints`."
    return (
        f"Limits named by `{scenario}`: |alpha| <= {limits['alpha_deg']:g} deg, |q| <= "
        f"{limits['q_deg_s']:g} deg/s (deviations from trim; `hfv_gym/constraints.py` says why). "
        "Time at an actuator limit: within 0.1 % of it; n/a for the rate limit when the actuator "
        "has none. Definitions: `hfv_gym/metrics.py`."
    )


def load_margins(folder: Path) -> pd.DataFrame | None:
    path = Path(folder) / "margins.csv"
    return pd.read_csv(path) if path.exists() else None


def margins_table(margins: pd.DataFrame | None, order: list[str]) -> str:
    """The stability margins per policy and dS, Markdown (``margins.csv``)."""
    if margins is None or margins.empty:
        return "(no margins.csv in this folder: `hfv-bench run` computes it)"
    header = ["policy", "dS (m^2)", "GM (dB)", "lower GM (dB)", "PM (deg)", "w_c (rad/s)",
              "delay margin (ms)", "(samples)", "closed loop", "states"]  # fmt: skip
    lines = [_row(header), "|---" * len(header) + "|"]
    policies = [p for p in order if p in set(margins.policy)]
    policies += [p for p in dict.fromkeys(margins.policy) if p not in policies]
    for policy in policies:
        for _, r in margins[margins.policy == policy].iterrows():
            if "error" in r and isinstance(r["error"], str):
                lines.append(_row([policy, "", f"not computed: {r['error']}"] + [""] * 7))
                continue
            rho = r["spectral_radius"]
            stable = "stable" if bool(r["stable"]) else f"not stable (rho = {rho:.4f})"
            lines.append(_row([
                policy, f"{r['dS']:+.2f}", fmt(r["gain_margin_db"]),
                fmt(r["lower_gain_margin_db"]), fmt(r["phase_margin_deg"]), fmt(r["crossover"]),
                fmt(r["delay_margin"] * 1e3), fmt(r["delay_margin_samples"]), stable,
                str(int(r["controller_states"])),
            ]))  # fmt: skip
    return "\n".join(lines)


MARGINS_NOTE = """\
Loop broken at the elevator (the actuator's input), on the nominal design model at trim, discrete
at dt (`benchmarks/margins.py`): the zero-order-hold plant, the memory the observation keeps
(previous state for the rate estimates, previous deflection), and the policy linearized by finite
differences of its own `predict` (`benchmarks/linearize.py`; the same for classical and learned
policies, checked against LQR's closed form; a policy's state, recurrent or not, at its fixed
point at trim). The plant is open-loop unstable, so a loop has a lower gain margin (the gain
reduction that destabilises it) besides the upper one. Delay margin: PM / w_c, in ms and in
samples of dt. `states`: the controller's own states. A closed loop that is not asymptotically
stable (the paper's NDI: theta is never fed back, an eigenvalue at z = 1) has margins that mean
little."""


# -- the report ------------------------------------------------------------------------------

WHY_TABLE4_DIFFERS = """\
Our figures are not expected to match Table 4, and nothing was tuned toward it. The reasons are in
`docs/model.md`, section 4:

- The paper's references (alpha_c = 4 deg, q_c = 0, theta_c = 3.27 deg) are jointly infeasible with
  one elevator: any equilibrium has q = 0, which forces alpha = 0 (or an uncontrollable plant). One
  elevator holds alpha or theta, not both; with alpha held, theta ramps. So the paper-* scenarios
  report per-channel errors honestly: large theta errors, a theta step that never settles.
- The paper inverts a 3x1 B; only the pseudo-inverse B+ makes sense, and its third entry is zero,
  so the theta error never reaches the elevator: the literal nominal NDI is a pitch-rate damper.
- P = diag(15, 2, 0) (eq 48) is not positive definite and eq 49 cannot hold; the adaptive laws use
  a P from a Lyapunov equation instead (a named deviation in `baselines`).
- Tables 1 (aerodynamic coefficients) and 3 (gains) are missing from the paper: our coefficients
  (NASA winged-cone fits) and every gain are assumptions, so no number here can be the paper's.
- The paper does not state its settling band, its steady-state window, its e_ss unit, over which
  channels the max and min are taken, or the value of d_mu*; ours are stated in
  `hfv_gym/metrics.py` (2 % band, last 2 s, e_ss in deg, channels with a step) and
  `hfv_gym/scenarios.py` (d_mu* = 1 deg). The scheme of [26] is not implemented.
- Table 4 comes from one simulation; ours are medians over seeds of the eq-81 inertia draw.
"""


def render(
    folder: Path, log=print, rendered_by: str | None = None, rendered_commit: str | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Write summary.csv, paired.csv, figures/*.png and report.md for ``folder``; return the
    summary and paired tables. ``rendered_by``: the command redrawing an existing run (``hfv-bench
    report``), stated in the report and on every figure beside the command that made the data."""
    from benchmarks import figures

    folder = Path(folder)
    df = load_metrics(folder)
    meta = (
        json.loads((folder / "metadata.json").read_text())
        if (folder / "metadata.json").exists()
        else {}
    )
    if rendered_by and rendered_by != meta.get("command"):
        meta = dict(meta, rendered_by=rendered_by, rendered_commit=rendered_commit or "?")
    summary = summary_table(df)
    paired = paired_table(df)
    summary.to_csv(folder / "summary.csv", index=False)
    paired.to_csv(folder / "paired.csv", index=False)
    traces = load_traces(folder / "traces.npz")
    made = figures.make_all(folder / "figures", df, traces, meta)
    text = report_markdown(df, summary, paired, meta, made, load_margins(folder))
    (folder / "report.md").write_text(text)
    from benchmarks.html_report import write_html

    write_html(folder / "report.html", text, folder)
    log(f"wrote {folder / 'report.md'}, {folder / 'report.html'} and {len(made)} figures in "
        f"{folder / 'figures'}")  # fmt: skip
    return summary, paired


def provenance_lines(meta: dict) -> list[str]:
    if not meta:
        return ["(no metadata.json: provenance unknown)"]
    return [
        f"- command: `{meta.get('command', '?')}`",
        f"- suite: `{meta.get('suite', '?')}`, config hash `{meta.get('config_hash', '?')[:16]}`",
        f"- commit: `{meta.get('commit', '?')}`",
        f"- seeds: {meta.get('seeds_summary', '?')}",
        f"- policies: {', '.join(meta.get('policies', []))}",
        f"- wall time of the units (report excluded): {meta.get('wall_seconds', math.nan):.1f} s "
        f"with {meta.get('workers', '?')} worker(s); finished {meta.get('finished_utc', '?')}"
        + (
            f" ({meta['units_reused']} units reused from an interrupted run)"
            if meta.get("units_reused")
            else ""
        ),  # fmt: skip
        "- versions: " + ", ".join(f"{k} {v}" for k, v in meta.get("versions", {}).items()),
    ] + (
        [f"- redrawn from the stored results by `{meta['rendered_by']}` at commit "
         f"`{meta['rendered_commit']}`"]
        if meta.get("rendered_by") else []
    )  # fmt: skip


def training_seed_section(df: pd.DataFrame) -> list[str]:
    """Two-level intervals for agents trained with several seeds (``<stem>_s<seed>``)."""
    from benchmarks import seed_stats

    groups = seed_stats.by_training_seed(df, HEADLINE_SCENARIO, "theta", "iae")
    if not groups:
        return []
    return [
        f"## Learned agents across training seeds ({HEADLINE_SCENARIO})",
        "",
        "The spread between training seeds is part of the result: per recipe, the IQM of the "
        "per-seed medians with the range of those medians (a 95 % bootstrap interval across "
        f"training seeds from {seed_stats.MIN_SEEDS_FOR_INTERVAL} seeds on), beside the "
        "pooled episodes with an interval across episodes stratified by seed "
        "(`benchmarks/seed_stats.py`, rliable's runs-by-tasks layout).",
        "",
        seed_stats.markdown(seed_stats.two_level_intervals(groups)),
        "",
    ]


def report_markdown(df, summary, paired, meta, figures_made: dict[str, str], margins=None) -> str:
    scenarios = list(dict.fromkeys(df["scenario"]))
    # a scenario file's run has no pitch-hybrid: its own scenario heads the tables then
    head = HEADLINE_SCENARIO if HEADLINE_SCENARIO in scenarios else scenarios[0]
    parts = [
        "# hfv-gym benchmark report",
        "",
        *provenance_lines(meta),
        "",
        "Every policy met the same seeds, so the same inertia, d_mu*, disturbance, noise and "
        "command draws (common random numbers). Metric definitions (bands, windows, units) are "
        "in `hfv_gym/metrics.py`; statistics in `hfv_gym/stats.py`. Per-episode values "
        "are in `metrics.parquet` / `metrics.csv`, summaries in `summary.csv`, paired "
        "differences in `paired.csv`.",
        "",
        "## Headline",
        "",
        headline_table(summary, paired),
        "",
        headline_table(summary, paired, ACTUATED_SCENARIO),
        "",
        actuator_effect(summary),
        "",
        scenario_lines(summary),
        "",
        alias_note(meta),
        "",
        tuned_note(summary),
        "",
        *winged_cone_section(summary, meta),
        *sign_asymmetry_section(summary, fmt),
        f"## Constraints ({head})",
        "",
        "Median [95 % CI] over seeds. " + constraint_note(meta, head),
        "",
        constraint_table(summary, head),
        "",
        "## Stability margins",
        "",
        MARGINS_NOTE,
        "",
        margins_table(margins, policy_order(summary)),
        "",
        f"## Paired differences against `{REFERENCE_POLICY}` on {HEADLINE_SCENARIO}",
        "",
        "Median of `policy - reference` over the shared seeds [95 % CI]; P = rliable's "
        "unpaired probability of improvement (P(X < Y) over all pairs of seeds, for a cost); "
        "W = the paired win rate (the fraction of seeds on which the policy beats the reference "
        "on that same seed, ties counting one half). SI units (rad, rad s, rad^2 s).",
        "",
        paired_markdown(paired),
        "",
        *training_seed_section(df),
        "## The paper's Table 4 beside our measurements (paper-hybrid)",
        "",
        "Ours: per-channel medians over seeds, then max and min over the channels with a step "
        "(alpha and theta; q_c = 0 has none). t_s: 2 % band, s; e_ss: mean |e| over the last "
        "2 s, deg; O_v: %. `ndi-nominal` and `ndi-hybrid` implement the paper's two columns as "
        f"literally as its equations allow; `{REFERENCE_POLICY}` is our repair.",
        "",
        table4_markdown(df),
        "",
        "Per channel (the table below for paper-hybrid has them all): with one elevator no "
        "controller holds both alpha_c = 4 deg and theta_c = 3.27 deg, so e_ss,max is alpha's "
        "error of about 4 deg for every controller and t_s,max is alpha's, which never settles; "
        "t_s,min and e_ss,min are theta's, the channel the repair and the textbook controllers "
        "hold, and O_v,min is alpha's 0 % (alpha never passes 4 deg).",
        "",
        "### Why they differ",
        "",
        WHY_TABLE4_DIFFERS,
    ]
    if figures_made:
        parts += ["## Figures", ""]
        for name, caption in figures_made.items():
            parts += [f"![{caption}](figures/{name})", "", f"*{caption}*", ""]
    parts += ["## All scenarios", ""]
    for scenario in scenarios:
        parts += [
            f"### {scenario}",
            "",
            "Median [95 % CI] over seeds; SI units.",
            "",
            key_metrics_table(summary, scenario),
            "",
        ]
    return "\n".join(parts)
