"""Counter-based random streams: every random number of an episode is a pure function of
``(key, episode, counter)``.

A benchmark that gives every controller the same draws (common random numbers) needs episode
``k`` of seed ``s`` to be the same whatever ran before it, and a vectorized environment needs
thousands of such independent streams at once. numpy's ``Generator`` objects give one stream
each and cost microseconds per call and per object; here the streams are a vectorised SplitMix64
hash (Steele, Lea and Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014) of
the counters, so a batch of episodes draws in one array operation, and the single environment
calls the same function with a batch of one.
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = (np.uint64(v) for v in (30, 27, 31, 11))
_DOMAIN_NOISE = 0x6E6F697365  # separates measurement noise from the episode draw


def _mix(x: np.ndarray) -> np.ndarray:
    """The SplitMix64 finaliser: a bijection of uint64 with full avalanche."""
    x = x ^ (x >> _S30)
    x = x * _M1
    x = x ^ (x >> _S27)
    x = x * _M2
    return x ^ (x >> _S31)


def _hash(*counters) -> np.ndarray:
    with np.errstate(over="ignore"):
        h = np.uint64(0)
        for c in counters:
            h = _mix(h ^ (np.asarray(c).astype(np.uint64) + _GOLDEN))
        return h


def uniforms(keys, episodes, count: int) -> np.ndarray:
    """Uniform variates in [0, 1), shape ``(n, count)``, for ``n`` (key, episode) pairs."""
    keys = np.asarray(keys, dtype=np.int64).astype(np.uint64)[:, None]
    episodes = np.asarray(episodes, dtype=np.int64).astype(np.uint64)[:, None]
    h = _hash(keys, episodes, np.arange(count, dtype=np.uint64)[None, :])
    return (h >> _S11).astype(np.float64) * (1.0 / 2**53)


def noise_keys(keys, episodes) -> np.ndarray:
    """Per-episode key of the measurement-noise stream (hash once per reset, not per step)."""
    return _hash(np.asarray(keys).astype(np.uint64), np.asarray(episodes).astype(np.uint64),
                 np.uint64(_DOMAIN_NOISE))  # fmt: skip


def normals(noise_key, steps) -> np.ndarray:
    """Standard normal variates, shape ``(n, 3)``: measurement noise of step ``steps[i]``."""
    with np.errstate(over="ignore"):
        h = _mix(
            np.asarray(noise_key)[:, None]
            ^ (np.asarray(steps).astype(np.uint64)[:, None] + _GOLDEN)
        )
        h = _mix(h ^ (_CHANNELS + _GOLDEN))
    u = (h >> _S11).astype(np.float64) * (1.0 / 2**53)
    # Box-Muller on three pairs; 1 - u lies in (0, 1], so the logarithm is finite.
    radius = np.sqrt(-2.0 * np.log1p(-u[:, :3]))
    return radius * np.cos(2.0 * np.pi * u[:, 3:])


_CHANNELS = np.arange(6, dtype=np.uint64)[None, :]
