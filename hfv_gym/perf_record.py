"""The one format of every speed figure that ``hfv-bench perf`` prints, whichever layer made it."""

from __future__ import annotations


def perf_record(
    figure: str, unit: str, ours: float, anchor_name: str, anchor: float, goal: str
) -> dict:
    """The record ``{"figure", "unit", "ours", "anchor_name", "anchor", "ratio", "goal"}``.

    ``ratio = ours / anchor``; ``goal`` is a string such as ``"<= 1.0"`` (``"report"``: context).
    """
    return {
        "figure": figure,
        "unit": unit,
        "ours": float(ours),
        "anchor_name": anchor_name,
        "anchor": float(anchor),
        "ratio": float(ours) / float(anchor) if anchor else float("nan"),
        "goal": goal,
    }
