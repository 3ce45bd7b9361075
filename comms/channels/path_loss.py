"""Radio models: received power by path loss, shadowing or fading, against the sensitivity.

Log-distance (ns-3's defaults), WINNER+ B1 line of sight (Sepulcre et al., IEEE TVT 2021)
and Nakagami-m fading (Killat & Hartenstein 2009; ns-3/Veins parameters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import vectorize
from scipy.special import gammaincc

from .base import Channel, model, param

SPEED_OF_LIGHT_MPS = 299_792_458.0


@vectorize(["float64(float64)"], cache=True)
def _erf(x):
    return math.erf(x)


def _sensed(margin_db: np.ndarray, shadowing_db: float) -> np.ndarray:
    """P(received power - sensitivity + shadowing > 0), shadowing ~ N(0, sigma^2):
    1/2 [1 + erf(margin / (sigma sqrt 2))]; a step function when sigma = 0."""
    if shadowing_db == 0:
        return (margin_db >= 0).astype(float)
    return 0.5 * (1.0 + _erf(margin_db / (shadowing_db * math.sqrt(2.0))))


@dataclass(frozen=True)
class _Radio(Channel):
    """What every radio model has (not a model itself): a transmit power, a sensitivity and
    a path loss ``path_loss_db(d)``, so a margin P_t - PL(d) - P_sens at each distance."""

    tx_power_dbm: float = param(23.0, -50.0, 60.0)
    sensitivity_dbm: float = param(-85.0, -150.0, 0.0)

    constant_reception = None  # it falls with distance

    def margin_db(self, d_m):
        return self.tx_power_dbm - self.path_loss_db(d_m) - self.sensitivity_dbm


@model("log_distance")
@dataclass(frozen=True)
class LogDistance(_Radio):
    """Log-distance path loss PL(d) = PL0 + 10 n log10(d / 1 m) with log-normal shadowing
    (ns-3 defaults: n = 3, PL0 = 46.68 dB at 1 m)."""

    shadowing_db: float = param(3.0, 0.0, 30.0)
    exponent: float = param(3.0, 1.0, 8.0)
    reference_loss_db: float = param(46.68, 0.0, 200.0)

    def path_loss_db(self, d_m):
        return self.reference_loss_db + 10.0 * self.exponent * np.log10(np.maximum(d_m, 1.0))

    def success(self, d_m):
        return _sensed(self.margin_db(d_m), self.shadowing_db)


@model("winner_b1")
@dataclass(frozen=True)
class WinnerB1(_Radio):
    """WINNER+ B1 line-of-sight path loss (Sepulcre et al., IEEE TVT 2021), with the
    breakpoint d_bp = 4 (h - h_e)^2 f_c / c; P(d) = 1/2 [1 + erf((P_t - PL(d) - P_sens) / (sigma sqrt 2))]."""

    shadowing_db: float = param(3.0, 0.0, 30.0)
    frequency_ghz: float = param(5.9, 0.1, 100.0)
    antenna_height_m: float = param(1.5, 0.0, 100.0)
    effective_height_m: float = param(0.5, 0.0, 100.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.effective_height_m >= self.antenna_height_m:
            raise ValueError(f"effective_height_m = {self.effective_height_m!r}: must be below antenna_height_m "
                             f"= {self.antenna_height_m!r}")

    @property
    def breakpoint_m(self) -> float:
        h = self.antenna_height_m - self.effective_height_m
        return 4.0 * h * h * self.frequency_ghz * 1e9 / SPEED_OF_LIGHT_MPS

    def path_loss_db(self, d_m):
        d = np.maximum(d_m, 1.0)
        f, h = self.frequency_ghz, self.antenna_height_m - self.effective_height_m
        near = 22.7 * np.log10(d) + 27.0 + 20.0 * np.log10(f)
        far = 40.0 * np.log10(d) + 7.56 - 17.3 * np.log10(h * h) + 2.7 * np.log10(f)
        return np.where(d < self.breakpoint_m, near, far)

    success = LogDistance.success


@model("nakagami")
@dataclass(frozen=True)
class Nakagami(_Radio):
    """Nakagami-m fading on top of log-distance mean power, no shadowing (ns-3/Veins:
    m = 1.5 below 80 m, 0.75 beyond). Received power ~ Gamma(m, mean / m); a message
    arrives when it reaches the sensitivity: P = Q(m, m * P_sens / mean)."""

    exponent: float = param(3.0, 1.0, 8.0)
    reference_loss_db: float = param(46.68, 0.0, 200.0)
    m_near: float = param(1.5, 0.5, 20.0)
    m_far: float = param(0.75, 0.5, 20.0)
    breakpoint_m: float = param(80.0, 0.0, 1e5)

    path_loss_db = LogDistance.path_loss_db

    def _mean_over_threshold(self, d_m):
        return 10.0 ** (self.margin_db(d_m) / 10.0)

    def success(self, d_m):
        d = np.asarray(d_m, dtype=float)
        ratio = self._mean_over_threshold(d)
        out = np.empty_like(d)
        near = d < self.breakpoint_m
        for mask, m in ((near, self.m_near), (~near, self.m_far)):
            out[mask] = gammaincc(m, m / ratio[mask])  # Q(m, m P_sens / mean)
        return out

    def receive(self, d_m, link_keys, rng):
        d = np.asarray(d_m, dtype=float)
        m = np.where(d < self.breakpoint_m, self.m_near, self.m_far)
        power = rng.gamma(m, 1.0 / m) * self._mean_over_threshold(d)  # in units of the sensitivity
        return (power >= 1.0) & (d <= self.range_m)
