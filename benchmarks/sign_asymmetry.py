"""The report's mirrored tests: every policy on a task and on the task with one sign flipped.

``benchmarks.suite.SIGN_SWEEPS`` flies ``pitch-hybrid`` and ``pitch-actuated`` with the morph
reversed (the area shrinks by dS_max) and with the theta step reversed (down), on the same seeds.
Only that sign changes: the trim error ``d_mu*``, the disturbance and the inertia draw stay as
they are, so even a linear controller on the linear plant moves a little (its response to the
command flips, its response to the rest does not); the linear designs' ratios show how much.
A policy is *asymmetric* on a mirror when the mirrored median theta IAE is beyond
:data:`ASYMMETRY_FACTOR` times the original's, either way, or when it loses a different number
of episodes there.
"""

from __future__ import annotations

import math

import pandas as pd

from benchmarks.suite import SIGN_SWEEPS

#: A mirrored median theta IAE beyond this factor of the original's (or below its inverse) is
#: an asymmetry.
ASYMMETRY_FACTOR = 1.25


def _values(summary: pd.DataFrame, scenario: str, channel: str, metric: str, column: str):
    s = summary[(summary.scenario == scenario) & (summary.channel == channel)
                & (summary.metric == metric)]  # fmt: skip
    return dict(zip(s.policy, s[column]))


def mirror_rows(summary: pd.DataFrame) -> list[dict]:
    """Per mirror run and policy: the original's and the mirror's median theta IAE, their ratio,
    the episodes lost on each and whether that is an asymmetry."""
    rows = []
    for sweep, base in SIGN_SWEEPS.items():
        mirror = f"{base}/{sweep}=-1"
        if mirror not in set(summary.scenario):
            continue
        iae = {sc: _values(summary, sc, "theta", "iae", "median") for sc in (base, mirror)}
        lost = {sc: _values(summary, sc, "episode", "loss_of_control", "mean")
                for sc in (base, mirror)}  # fmt: skip
        count = _values(summary, base, "episode", "loss_of_control", "n")
        for policy in iae[mirror]:
            if policy not in iae[base]:
                continue
            a, b = float(iae[base][policy]), float(iae[mirror][policy])
            ratio = b / a if a > 0 and math.isfinite(a) and math.isfinite(b) else math.nan
            n = int(count.get(policy, 0))
            lost_a = round(float(lost[base].get(policy, 0.0)) * n)
            lost_b = round(float(lost[mirror].get(policy, 0.0)) * n)
            asymmetric = lost_a != lost_b or (
                math.isfinite(ratio) and not 1 / ASYMMETRY_FACTOR <= ratio <= ASYMMETRY_FACTOR
            )
            rows.append({
                "mirror": mirror, "base": base, "policy": policy, "iae": a, "iae_mirrored": b,
                "ratio": ratio, "lost": lost_a, "lost_mirrored": lost_b, "episodes": n,
                "asymmetric": asymmetric,
            })  # fmt: skip
    return rows


def sign_asymmetry_section(summary: pd.DataFrame, fmt) -> list[str]:
    """The report's section "Mirrored tests" (empty without mirror runs): a table per mirror
    and a sentence naming every asymmetry found. ``fmt`` formats a number as the report does."""
    rows = mirror_rows(summary)
    if not rows:
        return []
    parts = [
        "## Mirrored tests: sign asymmetries",
        "",
        f"Each task beside itself with one sign flipped, same seeds: the morph reversed "
        f"(`morph_sign=-1`: the area shrinks by dS_max) or the theta step reversed "
        f"(`command_sign=-1`). The trim error, the disturbance and the inertia stay, so a linear "
        f"design moves a little too. *Asymmetric*: the mirrored median theta IAE beyond "
        f"{ASYMMETRY_FACTOR:g}x the original's either way, or a different number of episodes "
        f"lost.",
        "",
        "| mirror | policy | theta IAE | mirrored | mirrored / original | lost | lost, mirrored "
        "| asymmetric |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["mirror"], -abs(math.log(r["ratio"]))
                                         if math.isfinite(r["ratio"]) and r["ratio"] > 0
                                         else -math.inf)):  # fmt: skip
        parts.append(
            f"| {r['mirror']} | {r['policy']} | {fmt(r['iae'])} | {fmt(r['iae_mirrored'])} | "
            f"{fmt(r['ratio'])} | {r['lost']}/{r['episodes']} | "
            f"{r['lost_mirrored']}/{r['episodes']} | {'yes' if r['asymmetric'] else ''} |"
        )
    found = [r for r in rows if r["asymmetric"]]
    parts += ["", "Asymmetries found: " + ("; ".join(
        f"`{r['policy']}` on `{r['mirror']}` ({fmt(r['iae'])} -> {fmt(r['iae_mirrored'])} rad s"
        + (f", lost {r['lost']} -> {r['lost_mirrored']} of {r['episodes']}"
           if r["lost"] != r["lost_mirrored"] else "") + ")"
        for r in found) + "." if found else "none."), ""]  # fmt: skip
    return parts
