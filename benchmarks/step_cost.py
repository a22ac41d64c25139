"""Where a step of the compiled vector environment goes: ``hfv-bench cost``.

``hfv-bench perf`` says how fast the vector environment is; this says why, in nanoseconds per
environment and step, each part beside CartPole-v1's whole step at the same N (``ratio`` is the
part's share of it), random actions on ``paper-hybrid`` as in ``perf``:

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
(so the parts of the whole step need not add up to its best exactly). Needs numba.
"""

from __future__ import annotations

import inspect
import time
import warnings

import gymnasium as gym
import numpy as np

from hfv_gym.perf_record import perf_record
from hfv_gym.vector_env import HFVVectorEnv

SCENARIO = "paper-hybrid"
EPISODES = "episodes ended"  # per 1000 environment-steps: how often a new one must be built

#: Lines cut from the pass's source for each ablation: (what is left out, substring of a line).
ABLATIONS = (
    ("the reward's exp", "math.exp(err * sharp)"),
    ("the info writes", "info[i,"),
    ("the observation writes", "obs[i,"),
)


def _ablated_source(source: str, cut: str) -> str:
    """``source`` with every statement containing ``cut`` replaced by ``pass`` (an ``exp`` term
    by ``0.0``); raises if ``cut`` is not there (the pass changed: update ``ABLATIONS``)."""
    if cut not in source:
        raise ValueError(f"ablation {cut!r} not found in the compiled pass: update ABLATIONS")
    if cut.startswith("math.exp"):
        return source.replace(cut, "0.0")
    lines = []
    for line in source.split("\n"):
        if line.strip().startswith(cut):
            line = line[: len(line) - len(line.lstrip())] + "pass"
        lines.append(line)
    return "\n".join(lines)


def _compile_variants(threads: int) -> dict:
    """The pass as shipped and its ablations, compiled alike (serial or parallel)."""
    import numba as nb

    from hfv_gym import compiled as kc

    source = inspect.getsource(kc._advance_envs)
    variants = {"the compiled pass": kc.advance_envs_threaded if threads > 1 else kc.advance_envs}
    for left_out, cut in ABLATIONS:
        namespace = dict(vars(kc))
        exec(_ablated_source(source, cut), namespace)  # noqa: S102 - our own source, one cut
        variants[f"the compiled pass without {left_out}"] = nb.njit(
            error_model="numpy", parallel=threads > 1
        )(namespace["_advance_envs"])
    variants["a pass that only moves the step's bytes"] = _moving_pass(threads)
    return variants


def _moving_pass(threads: int):
    """A pass over the same arrays that reads each record's hot fields (the rows of ``E``), reads
    and writes the state and step counter, and writes every output, with no arithmetic to
    speak of; called like :func:`hfv_gym.compiled.advance_envs`. The sizes are compile-time
    constants, as the real pass's are, so its loops unroll alike."""
    import numba as nb

    from hfv_gym.compiled import N_INFO, N_S
    from hfv_gym.observation import N_OBS
    from hfv_gym.vector_env import EpisodeTable

    hot = EpisodeTable.HOT  # the fields every step reads (the environment's E)
    quads = hot // 4

    def moving(mode, a, mask, E, pool, S, K, flags, nkey, cfg, lay, obs, reward, term, trunc,
               info):  # fmt: skip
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
            for r in range(N_S):
                S[r, i] = S[r, i] * 0.5 + s
            K[0, i] += 1
            for c in range(N_OBS):
                obs[i, c] = S[c if c < N_S else c - N_S, i]
            for c in range(N_INFO):
                info[i, c] = S[c, i]
            reward[i] = s
            term[i] = s > 1e300
            trunc[i] = False
        return 0, 0, 0, 0

    return nb.njit(error_model="numpy", parallel=threads > 1)(moving)


def _kernel_ns(venv: HFVVectorEnv, kernel, actions: np.ndarray) -> float:
    """ns per environment of ``kernel`` stepping ``venv``'s arrays through ``actions`` (the pool
    is not refilled: an environment that runs out replays its prefetched episodes)."""
    kc = venv._kernels
    venv.reset(seed=0)
    out = venv._outputs()
    args = (venv._no_mask, venv._E, venv._pool, venv._S, venv._K, venv._flags, venv._nkey,
            venv._cfg, venv._lay, *out)  # fmt: skip
    kernel(kc.MODE_STEP, actions[0], *args)  # compile outside the clock
    venv.reset(seed=0)
    tic = time.perf_counter()
    for a in actions:
        if kernel(kc.MODE_STEP, a, *args)[1]:  # steps across the morph: integrate them
            venv._morph_compiled()
            kernel(kc.MODE_FINISH, a, *args)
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


def cost_figures(ns=(1024, 8192), threads=(1, 2), rounds: int = 5, steps: int = 300) -> list:
    """The records of the module docstring for every ``N`` in ``ns`` and thread count."""
    warnings.filterwarnings("ignore", module="gymnasium")
    records = []
    for n in ns:
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, (steps, n, 1)).astype(np.float32)
        for t in threads:
            venv = HFVVectorEnv(num_envs=n, scenario=SCENARIO, num_threads=t)
            if venv.backend != "numba":
                raise ValueError("hfv-bench cost measures the compiled step: install numba")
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
                        venv._kernels.use_threads(t)
                    ns_ = _kernel_ns(venv, kernel, actions[:, :, 0])
                    best[name] = min(best.get(name, np.inf), ns_)
                cartpole_ns, cartpole_episodes = _cartpole(n, steps)
                cartpole = min(cartpole, cartpole_ns)
            setup = f"N = {n}, {t} thread{'s' if t > 1 else ''} ({SCENARIO})"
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
