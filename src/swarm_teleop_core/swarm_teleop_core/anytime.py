"""The design search's clock, progress line and worker processes (``autodesign``).

- ``Budget``: wall seconds the search may take (``design --budget``); the search stops
  exploring when it runs out and returns the best design confirmed by then.
- ``SearchProgress``: candidates tried, Theorem 1 feasible, best follow speed so far, on a
  stream (stderr from the command-line tools), first after ``after`` seconds, then at most every
  ``every`` seconds.
- ``Workers``: candidate evaluations spread over processes (``concurrent.futures``); with one
  worker, or when processes cannot be started, everything runs in this process, with the same
  result.
"""

from __future__ import annotations

from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
import math
import multiprocessing
import os
import sys
import threading
import time
from typing import Any, Callable, IO, Iterable, Sequence

DEFAULT_BUDGET = 60.0  # seconds (design --budget); a cached design costs nothing on later runs
EXPLORE_SHARE = 0.6  # of the budget, for the samples and Nelder-Mead; the rest confirms


@dataclass
class Budget:
    """Wall seconds a search may take, from ``start`` (``time.monotonic``); inf: unbounded."""

    seconds: float = math.inf
    start: float = field(default_factory=time.monotonic)

    def __post_init__(self) -> None:
        if not self.seconds > 0:
            raise ValueError(f'budget: must be positive, got {self.seconds!r}')

    def used(self) -> float:
        """Seconds since the start."""
        return time.monotonic() - self.start

    def expired(self, share: float = 1.0) -> bool:
        """True once ``share`` of the budget is used."""
        return self.used() >= share * self.seconds


class SearchProgress:
    """One progress line per update on ``stream`` (None: silent), from ``after`` seconds on,
    at most every ``every`` seconds; ``done`` prints the last one if any was printed."""

    def __init__(self, stream: IO[str] | None, after: float = 2.0, every: float = 2.0,
                 label: str = 'design') -> None:
        self.stream, self.after, self.every, self.label = stream, after, every, label
        self.start = time.monotonic()
        self.printed = 0.0
        self.tried = 0
        self.feasible = 0
        self.best = math.nan  # best confirmed follow speed
        self.predicted = math.nan  # fastest predicted (steady state) among the candidates
        self.stage = 'sampling'
        self.lines = 0

    def update(self, stage: str | None = None, tried: int = 0, feasible: int = 0,
               best: float | None = None, predicted: float | None = None) -> None:
        """Add ``tried`` candidates (``feasible`` of them Theorem 1 feasible); record the best
        confirmed and predicted speeds; print when due."""
        if stage is not None:
            self.stage = stage
        self.tried += tried
        self.feasible += feasible
        if best is not None and math.isfinite(best) and not best <= self.best:
            self.best = best
        if predicted is not None and math.isfinite(predicted) and \
                not predicted <= self.predicted:
            self.predicted = predicted
        now = time.monotonic()
        if now - self.start >= self.after and now - self.printed >= self.every:
            self._print(now)

    def _print(self, now: float) -> None:
        if self.stream is None:
            return
        best = f'{self.best:.3g} m/s' if math.isfinite(self.best) else 'none confirmed yet'
        predicted = f', fastest predicted {self.predicted:.3g} m/s' \
            if math.isfinite(self.predicted) else ''
        self.stream.write(f'{self.label}: {now - self.start:5.1f} s, {self.stage}: '
                          f'{self.tried} candidates tried, {self.feasible} feasible, best '
                          f'follow speed {best}{predicted}\n')
        self.stream.flush()
        self.printed = now
        self.lines += 1

    def done(self, text: str) -> None:
        """The closing line (only when progress was shown)."""
        if self.stream is not None and self.lines:
            self.stream.write(f'{self.label}: {time.monotonic() - self.start:.1f} s, {text}\n')
            self.stream.flush()


def default_workers() -> int:
    """The cores this process may use (at most 2 by default: this project's machines)."""
    env = os.environ.get('SWARM_DESIGN_WORKERS')
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            pass
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(2, cores))


class Workers:
    """A process pool created on first use; ``map`` and ``submit`` run inline with one worker
    or when the pool cannot be started (``fallback`` says why)."""

    def __init__(self, count: int | None = None) -> None:
        self.count = default_workers() if count is None else max(1, int(count))
        self._pool: ProcessPoolExecutor | None = None
        self.fallback: str | None = None

    def _get(self) -> ProcessPoolExecutor | None:
        if self.count <= 1 or self.fallback is not None:
            return None
        if self._pool is None:
            # fork is cheap but unsafe in a process with other threads (a ROS node's, whose
            # DDS threads Python does not count): then the forkserver, whose server has none
            alone = threading.active_count() == 1 and 'rclpy' not in sys.modules
            method = 'fork' if alone else 'forkserver'
            try:
                context = multiprocessing.get_context(method)
                self._pool = ProcessPoolExecutor(self.count, mp_context=context,
                                                 initializer=_die_with_parent,
                                                 initargs=(os.getpid(), method))
            except (OSError, ValueError, ImportError) as exc:
                self.fallback = f'no worker processes ({exc}); ran in one process'
                return None
        return self._pool

    def map(self, fn: Callable[..., Any], tasks: Sequence[tuple]) -> list[Any]:
        """[fn(*task) for task in tasks], in order, spread over the workers."""
        pool = self._get() if len(tasks) > 1 else None
        if pool is not None:
            try:
                return list(pool.map(_call, [(fn, task) for task in tasks]))
            except (BrokenProcessPool, OSError) as exc:
                self._broken(exc)
        return [fn(*task) for task in tasks]

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """fn(*args) as a future (run at once, inline, without a pool)."""
        pool = self._get()
        if pool is not None:
            try:
                return pool.submit(fn, *args)
            except (BrokenProcessPool, OSError, RuntimeError) as exc:
                self._broken(exc)
        future: Future = Future()
        try:
            future.set_result(fn(*args))
        except Exception as exc:  # noqa: BLE001 - handed to the caller through the future
            future.set_exception(exc)
        return future

    def result(self, future: Future, fn: Callable[..., Any], *args: Any) -> Any:
        """The future's result; recomputed inline if its worker process died."""
        try:
            return future.result()
        except BrokenProcessPool as exc:
            self._broken(exc)
            return fn(*args)

    def _broken(self, exc: BaseException) -> None:
        self.fallback = f'the worker processes failed ({exc}); continued in one process'
        self.close()

    @property
    def parallel(self) -> int:
        """How many processes evaluate at once."""
        return 1 if self.count <= 1 or self.fallback is not None else self.count

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> 'Workers':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _die_with_parent(parent: int, method: str) -> None:
    """A worker ends when the process that started it does, even by SIGKILL (Linux:
    PR_SET_PDEATHSIG), so a design killed mid-search leaves no workers behind."""
    try:
        import ctypes
        import signal
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if method == 'fork' and os.getppid() != parent:
        os._exit(0)  # the parent died before the signal was armed


def _call(item: tuple[Callable[..., Any], tuple]) -> Any:
    fn, args = item
    return fn(*args)


def chunks(items: Sequence[Any], count: int) -> Iterable[Sequence[Any]]:
    """``items`` cut into ``count`` contiguous parts of nearly equal size (order kept)."""
    count = max(1, min(count, len(items)))
    size = math.ceil(len(items) / count)
    for k in range(0, len(items), size):
        yield items[k:k + size]
