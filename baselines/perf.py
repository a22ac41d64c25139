"""Cost of one control step: ``predict`` latency of every controller, single and batched.

:func:`controller_latency_figures` returns one record per figure, in the form the benchmark's
``hfv-bench perf`` report uses::

    {"figure": ..., "unit": "us" or "us/env", "ours": measured, "anchor_name": "target",
     "anchor": the target, "ratio": ours / anchor, "goal": "<= 1.0"}

Targets: 50 us for one observation and 5 us per environment for a batch of 1024 (set for the
hybrid NDIs, applied to every controller). Each controller is first run for a few steps of
``pitch-hybrid`` so that its state and the observation are those of a real episode (past the
fresh-start branch); the timed call is ``predict(obs, state, episode_start)`` as
``evaluate_policy`` makes it. A figure is the best over repeats of the mean time per call (as
``timeit`` advises: slower repeats measure other load on the machine, not the controller).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import hfv_gym
from hfv_gym.perf_record import perf_record

SINGLE_TARGET_US = 50.0
BATCHED_TARGET_US = 5.0
N_BATCH = 1024


def _time_per_call(fn, calls: int, repeats: int) -> float:
    fn()  # warm-up
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - t0) / calls)
    return float(np.min(samples))


def _record(figure: str, unit: str, ours: float, target: float) -> dict:
    return perf_record(figure, unit, ours, "target", target, "<= 1.0")


def controller_latency_figures(
    names: list[str] | None = None,
    n_batch: int = N_BATCH,
    calls: int = 2000,
    repeats: int = 5,
    warmup_steps: int = 100,
    scenario: str = "pitch-hybrid",
) -> list[dict]:
    """``predict`` latency of each registered controller (or of ``names``), in microseconds.

    Two records per controller: one observation (``us``) and a batch of ``n_batch``
    observations (``us/env``, the batch time divided by ``n_batch``).
    """
    from baselines import CONTROLLERS, NONLINEAR_ONLY, make_controller

    names = list(CONTROLLERS) if names is None else list(names)
    records = []
    for name in names:
        # a controller of the nonlinear winged cone is timed on the linearization it refuses
        # nothing on: HFV-v1 with the wc-m15 preset
        kwargs = {"preset": "wc-m15"} if name in NONLINEAR_ONLY else {}
        env = gym.make(hfv_gym.ENV_ID, scenario=scenario, **kwargs)
        controller = make_controller(name, env.unwrapped.design_model())
        obs, _ = env.reset(seed=0)
        state, start = None, np.array([True])
        for _ in range(warmup_steps):
            action, state = controller.predict(obs, state=state, episode_start=start)
            start = np.array([False])
            obs, *_ = env.step(action)
        single = _time_per_call(
            lambda c=controller, o=obs, s=state, e=start: c.predict(o, s, e), calls, repeats
        )
        obs_n = np.tile(obs, (n_batch, 1))
        state_n = None if state is None else np.tile(state, (n_batch, 1))
        start_n = np.zeros(n_batch, dtype=bool)
        batch_calls = max(1, calls // 100)
        batched = _time_per_call(
            lambda c=controller, o=obs_n, s=state_n, e=start_n: c.predict(o, s, e),
            batch_calls,
            repeats,
        )
        label = controller.label
        records.append(_record(f"predict latency, {label}, one observation", "us",
                               single * 1e6, SINGLE_TARGET_US))  # fmt: skip
        records.append(_record(f"predict latency, {label}, batch of {n_batch}, per environment",
                               "us/env", batched * 1e6 / n_batch, BATCHED_TARGET_US))  # fmt: skip
        env.close()
    return records
