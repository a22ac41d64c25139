"""Two levels of uncertainty for learned policies: across training seeds, and across episodes.

A learned controller is a random outcome of its training seed. When several agents are trained
from one recipe (a sweep names them ``<stem>_s<seed>``: ``ppo_train_s0``, ``ppo_train_s1``, ...),
the benchmark's episodes of all of them give two different intervals:

- **across training seeds** (what another training run would give): per training seed, the
  median over its evaluation episodes; then the interquartile mean (IQM) of those per-seed
  medians and its 95 % percentile-bootstrap interval, resampling training seeds
  (``scipy.stats.bootstrap``). This is rliable's runs x tasks layout with one task per call.
  With fewer than :data:`MIN_SEEDS_FOR_INTERVAL` training seeds, resampling them can only return
  values between their smallest and largest median, so the table gives that range and calls it
  the range (``seeds_interval = "range"``), not a confidence interval.
- **across evaluation episodes** (what other episodes would give, for these trained agents): the
  IQM of all episodes pooled and its interval from a bootstrap stratified by training seed (each
  seed's episodes resampled among themselves, ``scipy.stats.bootstrap`` with one sample per seed).

When seeds differ more than episodes do, the first interval is much wider: quoting only the
second would overstate how reproducible the recipe is. One training seed gives no interval
across seeds (NaN). The resampling seed is fixed, so the same data gives the same table.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd

from hfv_gym.stats import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    N_RESAMPLES,
    bootstrap_ci,
    iqm,
    stratified_iqm_ci,
)

#: ``<stem>_s<seed>``: the run (and shipped agent) names of :mod:`agents.sweep`.
SEED_NAME = re.compile(r"^(?P<stem>.+)_s(?P<seed>\d+)$")
#: Fewest training seeds whose bootstrap interval is more than their range.
MIN_SEEDS_FOR_INTERVAL = 5
COLUMNS = (
    "algorithm",
    "n_seeds",
    "n_episodes",
    "seed_medians",
    "iqm_over_seeds",
    "seeds_interval",
    "seeds_lo",
    "seeds_hi",
    "iqm_pooled",
    "episodes_lo",
    "episodes_hi",
)


def two_level_intervals(
    rows_by_training_seed: dict,
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> pd.DataFrame:
    """One row per algorithm: the IQM and interval across training seeds and across episodes.

    ``rows_by_training_seed``: ``{algorithm: {training_seed: values of the evaluation episodes}}``
    (a cost or a score; NaN entries dropped, ``inf`` kept). Columns: :data:`COLUMNS`;
    ``seed_medians`` is the tuple of per-seed medians in training-seed order; ``seeds_lo`` and
    ``seeds_hi`` bound the interval across seeds that ``seeds_interval`` names (``"95 % CI"``,
    ``"range"`` of the per-seed medians, or ``"none"`` for one seed).
    """
    if not rows_by_training_seed:
        raise ValueError("rows_by_training_seed is empty: no algorithm to summarise")
    out = []
    for algorithm, by_seed in rows_by_training_seed.items():
        if not by_seed:
            raise ValueError(f"algorithm {algorithm!r} has no training seeds")
        samples = {}
        for s in sorted(by_seed):
            x = np.asarray(by_seed[s], dtype=float).ravel()
            x = x[~np.isnan(x)]
            if x.size == 0:
                raise ValueError(f"algorithm {algorithm!r}, training seed {s!r}: no episodes")
            samples[s] = x
        medians = np.array([np.median(x) for x in samples.values()])
        if medians.size >= MIN_SEEDS_FOR_INTERVAL:
            seeds_interval = f"{confidence * 100:g} % CI"
            seeds_lo, seeds_hi = bootstrap_ci(medians, iqm, confidence, n_resamples, seed)
        elif medians.size >= 2:
            seeds_interval = "range"
            seeds_lo, seeds_hi = float(medians.min()), float(medians.max())
        else:
            seeds_interval = "none"
            seeds_lo = seeds_hi = math.nan
        pooled = np.concatenate(list(samples.values()))
        episodes_lo, episodes_hi = stratified_iqm_ci(
            list(samples.values()), confidence, n_resamples, seed
        )
        out.append(
            {
                "algorithm": algorithm,
                "n_seeds": int(medians.size),
                "n_episodes": int(pooled.size),
                "seed_medians": tuple(float(m) for m in medians),
                "iqm_over_seeds": float(iqm(medians)),
                "seeds_interval": seeds_interval,
                "seeds_lo": seeds_lo,
                "seeds_hi": seeds_hi,
                "iqm_pooled": float(iqm(pooled)),
                "episodes_lo": episodes_lo,
                "episodes_hi": episodes_hi,
            }
        )
    return pd.DataFrame(out, columns=list(COLUMNS))


def by_training_seed(
    df: pd.DataFrame, scenario: str, channel: str = "theta", metric: str = "iae"
) -> dict[str, dict[int, np.ndarray]]:
    """From the benchmark's tidy table: ``{stem: {training seed: episode values}}``.

    Policies named ``<stem>_s<seed>`` (or paths ending so) are grouped by stem; stems with
    fewer than two training seeds, and policies not named so (classical controllers), are left
    out. The episodes are the rows of ``scenario``, ``channel``, ``metric``.
    """
    sel = df[(df["scenario"] == scenario) & (df["channel"] == channel) & (df["metric"] == metric)]
    groups: dict[str, dict[int, np.ndarray]] = {}
    for policy, rows in sel.groupby("policy", sort=True):
        m = SEED_NAME.match(str(policy).rstrip("/").rsplit("/", 1)[-1])
        if m:
            values = rows.sort_values("seed")["value"].to_numpy(dtype=float)
            groups.setdefault(m.group("stem"), {})[int(m.group("seed"))] = values
    return {stem: seeds for stem, seeds in groups.items() if len(seeds) >= 2}


def markdown(table: pd.DataFrame, label: str = "theta IAE (rad s)", digits: int = 4) -> str:
    """The table as markdown: IQM [interval] across training seeds and across episodes.

    The interval across training seeds is labelled in its cell: the 95 % CI, or the range of the
    per-seed medians when there are too few seeds for a bootstrap to say more.
    """

    def f(v):
        return "—" if not np.isfinite(v) else f"{v:.{digits}g}"

    lines = [
        f"| agent recipe | training seeds | episodes | {label}: IQM over seeds [interval over "
        "training seeds] | IQM of all episodes [95 % CI over episodes] |",
        "|---|---:|---:|---|---|",
    ]
    for r in table.itertuples():
        lines.append(
            f"| {r.algorithm} | {r.n_seeds} | {r.n_episodes} | {f(r.iqm_over_seeds)} "
            f"[{r.seeds_interval} {f(r.seeds_lo)}, {f(r.seeds_hi)}] | {f(r.iqm_pooled)} "
            f"[{f(r.episodes_lo)}, {f(r.episodes_hi)}] |"
        )
    return "\n".join(lines)
