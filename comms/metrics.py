"""Communication metrics: counters always; distributions only when asked for (``track``)."""

from __future__ import annotations

import numpy as np

DISTANCE_BIN_M = 10.0
MAX_DISTANCE_M = 2000.0
AGE_BIN_S = 0.01
MAX_AGE_S = 30.0
ERROR_BIN_M = 0.1
MAX_ERROR_M = 200.0


class Metrics:
    """Messages sent (links attempted), delivered and dropped; with ``track``, delivery by
    distance, and the age of information and position error of every table entry at
    every step, as histograms (so memory stays bounded over long runs)."""

    def __init__(self, track: bool = False):
        self.track = track
        self.sent = self.delivered = 0
        # Histograms only when tracked: an env allocates a Metrics every episode.
        bins = int(MAX_DISTANCE_M / DISTANCE_BIN_M) if track else 0
        self.attempts_by_distance = np.zeros(bins, dtype=np.int64)
        self.deliveries_by_distance = np.zeros(bins, dtype=np.int64)
        self.age_hist = np.zeros(int(MAX_AGE_S / AGE_BIN_S) + 1 if track else 0, dtype=np.int64)
        self.error_hist = np.zeros(int(MAX_ERROR_M / ERROR_BIN_M) + 1 if track else 0, dtype=np.int64)
        self.age_sum_s = self.error_sum_m = 0.0
        self.entries = 0

    @property
    def dropped(self) -> int:
        return self.sent - self.delivered

    def record(self, distance_m, delivered, table, now_s: float, true_x_m, listening) -> None:
        """``listening``: receivers still on the network; tables of the others are left out."""
        self.sent += distance_m.size
        self.delivered += int(np.count_nonzero(delivered))
        if not self.track:
            return
        b = np.minimum((distance_m / DISTANCE_BIN_M).astype(np.int64), self.attempts_by_distance.size - 1)
        self.attempts_by_distance += np.bincount(b, minlength=self.attempts_by_distance.size)
        self.deliveries_by_distance += np.bincount(b[delivered], minlength=self.attempts_by_distance.size)
        used = (np.arange(table.capacity) < table.count[:, None]) & listening[:, None]
        age = now_s - table.t_sent_s[used]
        error = np.abs(table.x_m[used] - true_x_m[table.sender[used]])
        self.age_sum_s += float(age.sum())
        self.error_sum_m += float(error.sum())
        self.entries += age.size
        self.age_hist += np.bincount(np.minimum(np.rint(age / AGE_BIN_S).astype(np.int64), self.age_hist.size - 1),
                                     minlength=self.age_hist.size)
        self.error_hist += np.bincount(np.minimum((error / ERROR_BIN_M).astype(np.int64), self.error_hist.size - 1),
                                       minlength=self.error_hist.size)

    def summary(self) -> dict[str, float]:
        out = {"sent": self.sent, "delivered": self.delivered, "dropped": self.dropped,
               "delivery_ratio": self.delivered / self.sent if self.sent else float("nan")}
        if self.track and self.entries:
            cdf = np.cumsum(self.age_hist) / self.entries
            out.update(aoi_mean_s=self.age_sum_s / self.entries,
                       aoi_p95_s=float(np.searchsorted(cdf, 0.95) * AGE_BIN_S),
                       position_error_mean_m=self.error_sum_m / self.entries)
        return out

    def delivery_by_distance(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bin centres [m], attempts and delivery ratio per bin (NaN where nothing was sent)."""
        centres = (np.arange(self.attempts_by_distance.size) + 0.5) * DISTANCE_BIN_M
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = self.deliveries_by_distance / self.attempts_by_distance
        return centres, self.attempts_by_distance, ratio
