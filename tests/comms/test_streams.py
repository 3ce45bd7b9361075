"""The counter-based streams against the uniform distribution: a KS test, the moments, no
correlation between neighbouring counters, and streams that differ by one key part."""

import numpy as np
from scipy import stats

from comms.streams import stream_key, uniforms_of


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
