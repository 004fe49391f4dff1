"""Pose -> force latency: wall time from publishing state t to the first force stamped t."""

from __future__ import annotations

from collections import deque

import numpy as np

KEEP_STEPS = 200  # publication times kept, in steps


class LatencyMeter:
    """Publication times of recent steps and the latency of each sender's first answer (ms).

    Times are integers in ns from any monotonic clock the caller reads."""

    def __init__(self, period_ns: int, samples: int = 5000) -> None:
        self.period_ns = period_ns
        self.published_at: dict[int, int] = {}
        self.answered: set[tuple[int, int]] = set()
        self.latencies: deque[float] = deque(maxlen=samples)

    def published(self, t: int, k: int, now_ns: int) -> None:
        """Step k (stamp t) went out at ``now_ns`` (a re-send keeps the first time)."""
        if t in self.published_at:
            return
        self.published_at[t] = now_ns
        old = t - KEEP_STEPS * self.period_ns
        self.published_at.pop(old, None)
        if k % 50 == 0:
            self.answered = {key for key in self.answered if key[1] > old}

    def answered_by(self, sender: int, t: int, now_ns: int) -> None:
        """A force stamped t from ``sender`` arrived at ``now_ns``; only the first counts."""
        sent = self.published_at.get(t)
        if sent is not None and (sender, t) not in self.answered:
            self.answered.add((sender, t))
            self.latencies.append((now_ns - sent) / 1e6)

    def percentiles(self) -> list[float]:
        """[median, p99] in ms, NaN before any answer."""
        if not self.latencies:
            return [float('nan'), float('nan')]
        return np.percentile(np.array(self.latencies), [50, 99]).tolist()
