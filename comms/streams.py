"""Counter-based random streams: the k-th uniform of a stream keyed by three integers (a
seed, an env and an episode, say) is a hash of the four, so draws come out the same in
any order, on any number of threads.

The hash is SplitMix64's finaliser (Steele, Lea & Flood 2014), chained over the key
parts; uniforms take its top 53 bits, as numpy's ``random()`` does with its generator's.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2^-53


@njit(cache=True, inline="always")
def _mix(z):
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True)
def stream_key(seed, a, b):
    """The stream (``seed``, ``a``, ``b``): of one episode ``b`` of env ``a`` of a batch
    seeded with ``seed``, or of one step ``b`` of a network's draws ``a``."""
    z = _mix(np.uint64(seed) + _GOLDEN)
    z = _mix(z ^ (np.uint64(a) + _GOLDEN))
    return _mix(z ^ (np.uint64(b) + _GOLDEN))


@njit(cache=True)
def uniforms_of(key, counters, out):
    """``uniform(key, c)`` of every counter, into ``out``; returns it."""
    for m in range(counters.size):
        out[m] = uniform(key, counters[m])
    return out


@njit(cache=True, inline="always")
def uniform(key, counter):
    """The ``counter``-th uniform in [0, 1) of stream ``key``."""
    return np.float64(_mix(key + np.uint64(counter) * _GOLDEN) >> _S11) * _TO_UNIT
