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


# numpy's default bit generator, PCG64 (O'Neill 2014: a 128-bit LCG, output XSL-RR), stepped
# in compiled code: a stream that Python seeded (a ``Generator`` of a SeedSequence) goes on
# there, giving the doubles its ``random()`` would, in the same order.
_PCG_MULT_HI, _PCG_MULT_LO = np.uint64(0x2360ED051FC65DA4), np.uint64(0x4385DF649FCCF645)
_LOW32, _S32, _S58, _S63 = np.uint64(0xFFFFFFFF), np.uint64(32), np.uint64(58), np.uint64(63)
_ONE = np.uint64(1)
PCG_STATE_HI, PCG_STATE_LO, PCG_INC_HI, PCG_INC_LO = range(4)  # a stream's words (uint64)


def pcg64_words(generator: np.random.Generator) -> np.ndarray:
    """The state of a PCG64 ``generator`` as 4 uint64 words (``PCG_*``), for ``pcg64_random``."""
    st = generator.bit_generator.state
    if st["bit_generator"] != "PCG64":
        raise ValueError(f"generator: bit generator {st['bit_generator']}; only PCG64 (numpy's default) steps here")
    s, inc, low = st["state"]["state"], st["state"]["inc"], 2**64 - 1
    return np.array([s >> 64, s & low, inc >> 64, inc & low], dtype=np.uint64)


@njit(cache=True, inline="always")
def _mul_hi(a, b):
    """The high 64 bits of the 128-bit product a * b."""
    a_lo, a_hi, b_lo, b_hi = a & _LOW32, a >> _S32, b & _LOW32, b >> _S32
    lo_lo, hi_lo, lo_hi = a_lo * b_lo, a_hi * b_lo, a_lo * b_hi
    cross = (lo_lo >> _S32) + (hi_lo & _LOW32) + lo_hi
    return (hi_lo >> _S32) + (cross >> _S32) + a_hi * b_hi


@njit(cache=True, inline="always")
def pcg64_random(words):
    """The next double in [0, 1) of the stream ``words`` (advanced in place): state =
    state * mult + inc mod 2^128, then the top 53 bits of rotr(hi ^ lo, hi >> 58)."""
    s_hi, s_lo = words[PCG_STATE_HI], words[PCG_STATE_LO]
    hi = _mul_hi(s_lo, _PCG_MULT_LO) + s_lo * _PCG_MULT_HI + s_hi * _PCG_MULT_LO
    lo = s_lo * _PCG_MULT_LO
    new_lo = lo + words[PCG_INC_LO]
    hi += words[PCG_INC_HI] + (_ONE if new_lo < lo else np.uint64(0))
    words[PCG_STATE_HI], words[PCG_STATE_LO] = hi, new_lo
    x, rot = hi ^ new_lo, hi >> _S58
    out = (x >> rot) | (x << ((np.uint64(64) - rot) & _S63))
    return np.float64(out >> _S11) * _TO_UNIT
