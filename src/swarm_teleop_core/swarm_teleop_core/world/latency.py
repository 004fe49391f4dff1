"""Pose -> force latency: wall time from publishing state t to the first force stamped t;
and the world's own share of it, the wall time to publish a step's control topics."""

from __future__ import annotations

from collections import deque

import numpy as np

KEEP_STEPS = 200  # publication times kept, in steps


class LatencyMeter:
    """Publication times of recent steps, the latency of each sender's first answer (ms) and
    how long each step's control topics took to publish (ms).

    Times are integers in ns from any monotonic clock the caller reads."""

    def __init__(self, period_ns: int, samples: int = 5000) -> None:
        self.period_ns = period_ns
        self.published_at: dict[int, int] = {}
        self.answered: set[tuple[int, int]] = set()
        self.latencies: deque[float] = deque(maxlen=samples)
        self.publishing: deque[float] = deque(maxlen=samples)
        self._sent: set[int] = set()

    def published(self, t: int, k: int, now_ns: int) -> None:
        """Step k (stamp t) went out at ``now_ns`` (a re-send keeps the first time)."""
        if t in self.published_at:
            return
        self.published_at[t] = now_ns
        old = t - KEEP_STEPS * self.period_ns
        self.published_at.pop(old, None)
        if k % 50 == 0:
            self.answered = {key for key in self.answered if key[1] > old}

    def sent(self, t: int, now_ns: int) -> None:
        """Step t's control topics (its last state) were all out at ``now_ns``; a re-send is
        not counted."""
        started = self.published_at.get(t)
        if started is not None and t not in self._sent:
            self._sent.add(t)
            self._sent.discard(t - KEEP_STEPS * self.period_ns)
            self.publishing.append((now_ns - started) / 1e6)

    def answered_by(self, sender: int, t: int, now_ns: int) -> None:
        """A force stamped t from ``sender`` arrived at ``now_ns``; only the first counts."""
        sent = self.published_at.get(t)
        if sent is not None and (sender, t) not in self.answered:
            self.answered.add((sender, t))
            self.latencies.append((now_ns - sent) / 1e6)

    def percentiles(self) -> list[float]:
        """Latency [median, p99] in ms, NaN before any answer."""
        return _median_p99(self.latencies)

    def publishing_percentiles(self) -> list[float]:
        """Publishing time [median, p99] in ms, NaN before any step."""
        return _median_p99(self.publishing)


def _median_p99(samples: deque[float]) -> list[float]:
    if not samples:
        return [float('nan'), float('nan')]
    return np.percentile(np.array(samples), [50, 99]).tolist()
