"""The counter-based streams against the uniform distribution: a KS test, the moments, no
correlation between neighbouring counters, and streams that differ by one key part; the
compiled PCG64 against numpy's."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit
from scipy import stats

from comms.streams import pcg64_random, pcg64_words, stream_key, uniforms_of


def test_a_stream_is_uniform_and_its_neighbouring_counters_uncorrelated():
    n = 200_000
    u = uniforms_of(np.uint64(stream_key(7, 1, 3)), np.arange(n), np.empty(n))
    assert stats.kstest(u, "uniform").pvalue > 1e-4
    se = 1 / np.sqrt(12 * n)  # of the mean of n U(0, 1)
    assert abs(u.mean() - 0.5) < 5 * se and abs(u.var() - 1 / 12) < 5 * np.sqrt(1 / 180 / n)
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 5 / np.sqrt(n)


def test_streams_of_keys_one_part_apart_are_uncorrelated():
    n = 100_000
    counters = np.arange(n)
    base = uniforms_of(np.uint64(stream_key(7, 1, 3)), counters, np.empty(n))
    for key in (stream_key(8, 1, 3), stream_key(7, 2, 3), stream_key(7, 1, 4)):
        other = uniforms_of(np.uint64(key), counters, np.empty(n))
        assert abs(np.corrcoef(base, other)[0, 1]) < 5 / np.sqrt(n)
    again = uniforms_of(np.uint64(stream_key(7, 1, 3)), counters, np.empty(n))
    np.testing.assert_array_equal(base, again)  # a function of the key and the counter alone


@njit(cache=True)
def _draws(words, n):
    out = np.empty(n)
    for i in range(n):
        out[i] = pcg64_random(words)
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**128 - 1), skip=st.integers(0, 5))
def test_pcg64_in_compiled_code_goes_on_with_numpys_doubles(seed, skip):
    g = np.random.default_rng(seed)
    g.random(skip)  # (from wherever the Generator stands)
    words = pcg64_words(g)
    ours = _draws(words, 5000)
    np.testing.assert_array_equal(ours, g.random(5000))
    np.testing.assert_array_equal(_draws(words, 10), g.random(10))  # both have moved on alike


def test_pcg64_words_refuse_another_bit_generator():
    with pytest.raises(ValueError, match="bit generator MT19937; only PCG64"):
        pcg64_words(np.random.Generator(np.random.MT19937(0)))
