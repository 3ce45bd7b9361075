"""Simulated delivery against each model's formula, within binomial confidence bounds."""

import math

import numpy as np
import pytest

from comms import Bernoulli, GilbertElliott, LogDistance, Nakagami, WinnerB1, make_channel
from scipy import special, stats

N = 20_000  # draws per distance: a 4.5-sigma binomial band is at most +-0.016


def within_binomial(hits, p, n=N, z=4.5):
    return abs(hits / n - p) <= z * math.sqrt(max(p * (1 - p), 1e-12) / n) + 1.0 / n


def draw(channel, d_m, seed=0):
    rng = np.random.default_rng(seed)
    d = np.full(N, float(d_m))
    return int(channel.receive(d, np.arange(N), rng).sum())


def test_winner_b1_matches_the_published_values():
    # Sepulcre et al. (IEEE TVT 2021), their figure for 23 dBm and 30 dBm, no interference
    assert WinnerB1().breakpoint_m == pytest.approx(78.7, abs=0.1)
    np.testing.assert_allclose(WinnerB1().reception_probability([200, 300, 400]), [0.98, 0.41, 0.03], atol=0.01)
    np.testing.assert_allclose(WinnerB1(tx_power_dbm=30.0).reception_probability([200, 300, 400, 500]),
                               [1.0, 0.98, 0.67, 0.19], atol=0.015)


@pytest.mark.parametrize("channel", [LogDistance(), WinnerB1(), Bernoulli(loss=0.3),
                                     Nakagami(), Bernoulli(range_m=150.0, loss=0.1)])
@pytest.mark.parametrize("d_m", [20.0, 100.0, 200.0, 300.0, 400.0])
def test_simulated_delivery_matches_the_analytic_curve(channel, d_m):
    p = float(channel.reception_probability(d_m))
    assert within_binomial(draw(channel, d_m), p), (channel, d_m, p)


def test_nakagami_m3_closed_form_killat_hartenstein():
    """m = 3, path-loss exponent 2: P(x) = exp(-3 (x/R)^2) (1 + 3 (x/R)^2 + 4.5 (x/R)^4)."""
    ch = Nakagami(exponent=2.0, m_near=3.0, m_far=3.0, breakpoint_m=0.0)
    # R: the distance where the mean received power equals the sensitivity
    r_m = 10 ** ((ch.tx_power_dbm - ch.sensitivity_dbm - ch.reference_loss_db) / 20.0)
    for x in (0.2, 0.5, 1.0, 1.5):
        q = x * x
        closed = math.exp(-3 * q) * (1 + 3 * q + 4.5 * q * q)
        assert float(ch.reception_probability(x * r_m)) == pytest.approx(closed, abs=1e-9)
        assert within_binomial(draw(ch, x * r_m), closed)


EVERY_METRE = np.arange(0.0, 5001.0)


def _mean_power_over_sensitivity(ch, d_m):
    """Mean received power over the sensitivity (linear), from log-distance path loss."""
    loss_db = ch.reference_loss_db + 10.0 * ch.exponent * np.log10(np.maximum(d_m, 1.0))
    return 10.0 ** ((ch.tx_power_dbm - loss_db - ch.sensitivity_dbm) / 10.0)


@pytest.mark.parametrize("channel", [Nakagami(), Nakagami(m_near=3.0, m_far=1.0, breakpoint_m=200.0),
                                     Nakagami(exponent=2.0)])
def test_nakagami_is_the_gamma_survival_function_everywhere_up_to_5_km(channel):
    """Received power ~ Gamma(m, mean / m): P = P(power >= P_sens), from scipy.stats' gamma,
    every metre from 0 to 5 km (the series once used here diverged past ~830 m)."""
    mean = _mean_power_over_sensitivity(channel, EVERY_METRE)
    m = np.where(EVERY_METRE < channel.breakpoint_m, channel.m_near, channel.m_far)
    expected = stats.gamma.sf(1.0, a=m, scale=mean / m)
    got = channel.reception_probability(EVERY_METRE)
    assert np.isfinite(got).all() and ((0 <= got) & (got <= 1)).all()
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    far = EVERY_METRE > channel.breakpoint_m
    assert (np.diff(got[far]) <= 1e-15).all() and got[-1] < 1e-3  # falls with distance, to nothing


@pytest.mark.parametrize("channel", [LogDistance(), LogDistance(shadowing_db=8.0, exponent=2.5), WinnerB1(),
                                     WinnerB1(tx_power_dbm=30.0)])
def test_shadowed_path_loss_is_the_normal_cdf_of_the_margin_up_to_5_km(channel):
    """P = Phi((P_t - PL(d) - P_sens) / sigma), from scipy.stats' normal, every metre to 5 km."""
    margin = channel.tx_power_dbm - channel.path_loss_db(EVERY_METRE) - channel.sensitivity_dbm
    expected = stats.norm.cdf(margin / channel.shadowing_db)
    got = channel.reception_probability(EVERY_METRE)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    assert np.isfinite(got).all() and got[-1] < got[100] and got[-1] < 1e-4


def test_the_upper_incomplete_gamma_is_scipys():
    assert special.gammaincc(2.0, 3.0) == pytest.approx(math.exp(-3.0) * 4.0, abs=1e-12)  # Q(2, x) = e^-x (1 + x)


def test_gilbert_elliott_mean_loss_and_burst_length():
    ge = GilbertElliott(loss=0.3, burst_length=4.0)
    rng = np.random.default_rng(1)
    links = np.arange(50)
    got = np.array([ge.receive(np.ones(50), links, rng) for _ in range(4000)])  # (messages, links)
    lost = ~got
    assert lost.mean() == pytest.approx(0.3, abs=0.015)
    bursts = []
    for link in lost.T:
        runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], link.astype(int), [0]]))))[::2]
        bursts.extend(runs)
    assert np.mean(bursts) == pytest.approx(4.0, rel=0.05)


def test_range_cut_off_and_bad_parameters():
    assert not make_channel("bernoulli", range_m=100.0).receive(np.array([100.5]), np.array([0]),
                                                                np.random.default_rng(0)).any()
    with pytest.raises(ValueError, match="model = 'carrier-pigeon'"):
        make_channel("carrier-pigeon")
    with pytest.raises(ValueError, match="unit_disk model needs a finite range"):
        make_channel("unit_disk")
    with pytest.raises(ValueError, match="burst_length = 0.5"):
        GilbertElliott(0.2, 0.5)
