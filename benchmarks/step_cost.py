"""Where a step of the compiled vector environment goes: ``hfv-bench cost``.

``hfv-bench perf`` says how fast the vector environment is; this says why, in nanoseconds per
environment and step, each part beside CartPole-v1's whole step at the same N (``ratio`` is the
part's share of it), random actions on ``paper-hybrid`` as in ``perf`` (or another scenario:
``--scenario pitch-actuated`` splits the step with the servo and the delay):

- how often episodes end (random actions crash the plant), against CartPole's rate;
- the whole step, split into the compiled pass, starting episodes (building prefetched episodes,
  :meth:`HFVVectorEnv._refill`) and the rest (Python: the call, the output arrays, ``info``);
- the compiled pass alone, and with one of its parts removed (the reward's ``exp``, the ``info``
  writes, the observation writes): variants compiled from the pass's own source with those
  lines cut, timed alike. They are diagnostics, not environments: their outputs are wrong;
- a pass that only moves the bytes the step must move (each record's hot fields read, the state
  read and written back, a fresh observation, ``info``, reward and flags written) with no
  arithmetic to speak of: what the memory alone costs at this N.

Every figure is the best of ``rounds`` alternating rounds, like ``perf``'s, each on its own
(so the parts of the whole step need not add up to its best exactly).
"""

from __future__ import annotations

import inspect
import time
import warnings

import gymnasium as gym
import numpy as np

from hfv_gym.numba_tools import use_threads
from hfv_gym.perf_record import perf_record
from hfv_gym.vector_env import HFVVectorEnv

SCENARIO = "paper-hybrid"
EPISODES = "episodes ended"  # per 1000 environment-steps: how often a new one must be built

#: Lines cut from the pass's source for each ablation: (what is left out, substring of a line).
ABLATIONS = (
    ("the reward's exp", "math.exp(e * sharp)"),
    ("the info writes", "info[i,"),
    ("the observation writes", "obs[i,"),
)


def _ablated_source(source: str, cut: str) -> str:
    """``source`` with every statement containing ``cut`` replaced by ``pass`` (an ``exp`` term
    by ``0.0``); raises if ``cut`` is not there (the step changed: update ``ABLATIONS``)."""
    if cut not in source:
        raise ValueError(f"ablation {cut!r} not found in the compiled step: update ABLATIONS")
    if cut.startswith("math.exp"):
        return source.replace(cut, "0.0")
    lines = []
    for line in source.split("\n"):
        if line.strip().startswith(cut):
            line = line[: len(line) - len(line.lstrip())] + "pass"
        lines.append(line)
    return "\n".join(lines)


def _compile_variants(threads: int) -> dict:
    """The pass as shipped and its ablations, compiled alike (serial or parallel): each
    ablation is the step module's own source with one cut, run as a module of its own and
    compiled without the on-disk cache."""
    import types

    from hfv_gym import step

    source = (
        inspect.getsource(step)
        .replace("cache=True", "cache=False")
        .replace(
            "import Batched, compiled", "import uncached_batched as Batched, uncached as compiled"
        )
    )
    variants = {"the compiled pass": step.advance_envs_threaded if threads > 1 else
                step.advance_envs}  # fmt: skip
    for k, (left_out, cut) in enumerate(ABLATIONS):
        module = types.ModuleType(f"hfv_gym._step_without_{k}")
        exec(_ablated_source(source, cut), module.__dict__)  # noqa: S102 - our source, one cut
        kernel = module.advance_envs_threaded if threads > 1 else module.advance_envs
        variants[f"the compiled pass without {left_out}"] = kernel
    variants["a pass that only moves the step's bytes"] = _moving_pass(threads)
    return variants


def _moving_pass(threads: int):
    """A pass over the same arrays that reads each record's hot fields (the rows of ``E``), reads
    and writes the state and step counter, and writes every output, with no arithmetic to
    speak of; called like :func:`hfv_gym.step.advance_envs`. The sizes are compile-time
    constants, as the real pass's are, so its loops unroll alike."""
    import numba as nb

    from hfv_gym.layouts import EPISODE_HOT, INFO, OBSERVATION, STATE

    hot, n_s, n_obs, n_info = EPISODE_HOT, STATE.size, OBSERVATION.size, INFO.size
    quads = hot // 4

    def moving(mode, a, mask, E, pool, S, K, flags, nkey, cfg, obs, reward, term, trunc, info,
               counts):  # fmt: skip
        for i in nb.prange(S.shape[1]):
            s0 = s1 = s2 = s3 = 0.0
            for q in range(quads):
                s0 += E[4 * q, i]
                s1 += E[4 * q + 1, i]
                s2 += E[4 * q + 2, i]
                s3 += E[4 * q + 3, i]
            for f in range(4 * quads, hot):
                s0 += E[f, i]
            s = (s0 + s1) + (s2 + s3) + a[i]
            for r in range(n_s):
                S[r, i] = S[r, i] * 0.5 + s
            K[0, i] += 1
            for c in range(n_obs):
                obs[i, c] = S[c if c < n_s else c - n_s, i]
            for c in range(n_info):
                info[i, c] = S[c, i]
            reward[i] = s
            term[i] = s > 1e300
            trunc[i] = False
        counts[:] = 0
        return 0

    return nb.njit(error_model="numpy", parallel=threads > 1, _nrt=False)(moving)


def _kernel_ns(venv: HFVVectorEnv, kernel, actions: np.ndarray) -> float:
    """ns per environment of ``kernel`` stepping ``venv``'s arrays through ``actions`` (the pool
    is not refilled: an environment that runs out replays its prefetched episodes)."""
    from hfv_gym import step

    venv.reset(seed=0)
    out = venv._outputs()
    counts = venv._counts_threaded if venv._threads > 1 else venv._counts
    args = (venv._no_mask, venv._E, venv._pool, venv._S, venv._K, venv._flags, venv._nkey,
            venv._cfg, *out, counts)  # fmt: skip
    kernel(step.MODE_STEP, actions[0], *args)  # compile outside the clock
    venv.reset(seed=0)
    tic = time.perf_counter()
    for a in actions:
        kernel(step.MODE_STEP, a, *args)
        if counts[:, 0].any():  # steps across the morph: integrate them
            venv._morph()
            kernel(step.MODE_FINISH, a, *args)
    return (time.perf_counter() - tic) / actions.size * 1e9


def _split_ns(venv: HFVVectorEnv, actions: np.ndarray) -> dict[str, float]:
    """ns per environment-step of the whole step and its parts, by timing the env's own
    ``_advance`` and ``_refill`` (wrapped on this instance only)."""
    spent = {"pass": 0.0, "refill": 0.0}
    clock = time.perf_counter

    def timed(method, part):
        def run(*args, **kwargs):
            tic = clock()
            result = method(*args, **kwargs)
            spent[part] += clock() - tic
            return result

        return run

    venv._advance = timed(venv._advance, "pass")
    venv._refill = timed(venv._refill, "refill")
    ended = 0
    try:
        venv.reset(seed=0)
        spent["pass"] = spent["refill"] = 0.0  # the reset's own share left out
        tic = clock()
        for a in actions:
            _, _, terminated, truncated, _ = venv.step(a)
            ended += int(np.count_nonzero(terminated | truncated))
        whole = clock() - tic
    finally:
        del venv._advance, venv._refill  # the class's methods again
    scale = 1e9 / actions.shape[0] / venv.num_envs
    return {
        EPISODES: ended / actions.shape[0] / venv.num_envs * 1000.0,
        "the whole step": whole * scale,
        "of which the compiled pass": spent["pass"] * scale,
        "of which starting episodes": spent["refill"] * scale,
        "of which the rest (Python)": (whole - spent["pass"] - spent["refill"]) * scale,
    }


def _cartpole(n: int, steps: int) -> tuple[float, float]:
    """CartPole-v1's native vector env, random actions: (ns per environment-step, episodes
    ended per 1000 environment-steps)."""
    venv = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
    actions = np.random.default_rng(0).integers(0, 2, (steps, n))
    venv.reset(seed=0)
    ended = 0
    tic = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = venv.step(a)
        ended += int(np.count_nonzero(terminated | truncated))
    spent = time.perf_counter() - tic
    return spent / steps / n * 1e9, ended / steps / n * 1000.0


def cost_figures(ns=(1024, 8192), threads=(1, 2), rounds: int = 5, steps: int = 300,
                 scenario: str = SCENARIO) -> list:  # fmt: skip
    """The records of the module docstring for every ``N`` in ``ns`` and thread count, on
    ``scenario``."""
    warnings.filterwarnings("ignore", module="gymnasium")
    records = []
    for n in ns:
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, (steps, n, 1)).astype(np.float32)
        for t in threads:
            venv = HFVVectorEnv(num_envs=n, scenario=scenario, num_threads=t)
            variants = _compile_variants(t)
            best: dict[str, float] = {}
            cartpole = np.inf
            for _ in range(rounds):
                split = _split_ns(venv, actions)
                episodes = split.pop(EPISODES)  # the same in every round (same seeds)
                for part, ns_ in split.items():
                    best[part] = min(best.get(part, np.inf), ns_)
                for name, kernel in variants.items():
                    if t > 1:
                        use_threads(t)
                    ns_ = _kernel_ns(venv, kernel, actions[:, :, 0])
                    best[name] = min(best.get(name, np.inf), ns_)
                cartpole_ns, cartpole_episodes = _cartpole(n, steps)
                cartpole = min(cartpole, cartpole_ns)
            setup = f"N = {n}, {t} thread{'s' if t > 1 else ''} ({scenario})"
            records.append(perf_record(
                f"{EPISODES}, {setup}", "per 1000 env-steps", episodes,
                f"CartPole-v1 native vector env, random actions, N = {n}", cartpole_episodes,
                "report",
            ))  # fmt: skip
            anchor = f"CartPole-v1 native vector env, whole step, N = {n}"
            for part, value in best.items():
                records.append(perf_record(f"{part}, {setup}", "ns/env-step", value, anchor,
                                           cartpole, "report"))  # fmt: skip
    return records
