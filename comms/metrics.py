"""Communication metrics: counters always; distributions only when asked for (``track``)."""

from __future__ import annotations

import numpy as np

from .links import links_in_range

DISTANCE_BIN_M = 10.0
MAX_DISTANCE_M = 2000.0
AGE_BIN_S = 0.01
MAX_AGE_S = 30.0
ERROR_BIN_M = 0.1
MAX_ERROR_M = 200.0


class Metrics:
    """Messages sent (links attempted), delivered and dropped; with ``track``, delivery by
    distance, the position error of every table entry at every step, and the age of
    information (AoI) of every neighbour within ``aoi_range_m`` at every step, as
    histograms (so memory stays bounded over long runs).

    AoI of receiver r about sender s at time t is t minus the send time of the freshest
    message r has received from s, whether or not its table entry has since expired; a
    neighbour never heard has the age of the episode (t minus the first step recorded).
    So AoI does not improve when stale entries expire and leave the table."""

    def __init__(self, track: bool = False, aoi_range_m: float = np.inf):
        self.track, self.aoi_range_m = track, aoi_range_m
        # Freshest send time heard, per (receiver, sender) pair as key r * n + s, sorted by key.
        self._heard_key, self._heard_t = np.zeros(0, np.int64), np.zeros(0)
        self._t0: float | None = None
        self.sent = self.delivered = 0
        # Histograms only when tracked: an env allocates a Metrics every episode.
        bins = int(MAX_DISTANCE_M / DISTANCE_BIN_M) if track else 0
        self.attempts_by_distance = np.zeros(bins, dtype=np.int64)
        self.deliveries_by_distance = np.zeros(bins, dtype=np.int64)
        self.age_hist = np.zeros(int(MAX_AGE_S / AGE_BIN_S) + 1 if track else 0, dtype=np.int64)
        self.error_hist = np.zeros(int(MAX_ERROR_M / ERROR_BIN_M) + 1 if track else 0, dtype=np.int64)
        self.age_sum_s = self.error_sum_m = 0.0
        self.entries = self.errors = 0  # neighbour-steps in AoI range; table entries seen for position error

    @property
    def dropped(self) -> int:
        return self.sent - self.delivered

    def record(self, distance_m, delivered, table, now_s: float, true_x_m, listening,
               heard: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        """``listening``: receivers still on the network; tables of the others are left out.
        ``heard``: (sender, receiver, send time) of the messages delivered in this step."""
        self.sent += distance_m.size
        self.delivered += int(np.count_nonzero(delivered))
        if not self.track:
            return
        self._record_aoi(now_s, true_x_m, listening, heard)
        b = np.minimum((distance_m / DISTANCE_BIN_M).astype(np.int64), self.attempts_by_distance.size - 1)
        self.attempts_by_distance += np.bincount(b, minlength=self.attempts_by_distance.size)
        self.deliveries_by_distance += np.bincount(b[delivered], minlength=self.attempts_by_distance.size)
        used = (np.arange(table.capacity) < table.count[:, None]) & listening[:, None]
        sender = table.sender[used]
        # Summed by receiver, then sender, not as entries sit in their rows: every delivery
        # path, however it fills a row, adds up the same errors in the same order.
        by_pair = np.argsort(np.nonzero(used)[0] * table.n + sender, kind="stable")
        error = np.abs(table.x_m[used] - true_x_m[sender])[by_pair]
        self.error_sum_m += float(error.sum())
        self.errors += error.size
        self.error_hist += np.bincount(np.minimum((error / ERROR_BIN_M).astype(np.int64), self.error_hist.size - 1),
                                       minlength=self.error_hist.size)

    def _record_aoi(self, now_s: float, x_m, listening, heard) -> None:
        n = x_m.size
        if self._t0 is None:
            self._t0 = now_s
        if heard is not None and heard[0].size:
            keys = np.concatenate([self._heard_key, heard[1] * n + heard[0]])
            times = np.concatenate([self._heard_t, heard[2]])
            order = np.lexsort((times, keys))  # by pair, then time: the last of each pair is the freshest
            keys, times = keys[order], times[order]
            last = np.r_[keys[1:] != keys[:-1], True]
            self._heard_key, self._heard_t = keys[last], times[last]
        s, r, _ = links_in_range(x_m, listening, listening, self.aoi_range_m)
        keys = r * n + s
        heard_t = np.full(keys.size, self._t0)  # never heard: the episode's age
        if self._heard_key.size:
            pos = np.minimum(np.searchsorted(self._heard_key, keys), self._heard_key.size - 1)
            found = self._heard_key[pos] == keys
            heard_t[found] = self._heard_t[pos[found]]
        age = now_s - heard_t
        self.age_sum_s += float(age.sum())
        self.entries += age.size
        self.age_hist += np.bincount(np.minimum(np.rint(age / AGE_BIN_S).astype(np.int64), self.age_hist.size - 1),
                                     minlength=self.age_hist.size)

    def summary(self) -> dict[str, float]:
        out = {"sent": self.sent, "delivered": self.delivered, "dropped": self.dropped,
               "delivery_ratio": self.delivered / self.sent if self.sent else float("nan")}
        if self.track and self.entries:
            cdf = np.cumsum(self.age_hist) / self.entries
            out.update(aoi_mean_s=self.age_sum_s / self.entries,
                       aoi_p95_s=float(np.searchsorted(cdf, 0.95) * AGE_BIN_S))
        if self.track and self.errors:
            out["position_error_mean_m"] = self.error_sum_m / self.errors
        return out

    def delivery_by_distance(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bin centres [m], attempts and delivery ratio per bin (NaN where nothing was sent)."""
        centres = (np.arange(self.attempts_by_distance.size) + 0.5) * DISTANCE_BIN_M
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = self.deliveries_by_distance / self.attempts_by_distance
        return centres, self.attempts_by_distance, ratio
