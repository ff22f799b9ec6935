"""The pieces of a live-fleet client that are not the Zenoh session itself:

- :class:`Subscription`: a subscriber's samples, decoded in Zenoh's callback, handed to an
  iterator through a bounded queue (with an idle timeout, so a loop over it ends);
- :class:`RunClock`: the run's clock from the ``Start`` and ``Stop`` seen on
  ``ppc/<fleet>/run``: what ``t`` a streamed reference sample is for;
- :func:`tap_states`: the states of one robot in a ``Tap`` (per-robot and batch keys);
- :func:`paced`: the instants of a stream at ``rate`` Hz, sleeping (never spinning) between.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from typing import Any, Callable, Iterator

from . import codec
from . import messages as m
from .errors import DecodeError

log = logging.getLogger("ppc_fleet")

_CLOSED = object()


class Subscription:
    """An iterator over decoded samples of one subscriber.

    ``decode(sample)`` runs in Zenoh's callback and returns a list of items (possibly
    empty); payloads it refuses are counted in :attr:`refused` and logged once. Iteration
    ends when no item came for ``idle_timeout`` s (``None``: never), or on :meth:`close`.
    At most ``capacity`` items wait; beyond, new ones are dropped and counted in
    :attr:`dropped`.
    """

    def __init__(
        self,
        declare: Callable[[Callable[[Any], None]], Any],
        decode: Callable[[Any], list],
        idle_timeout: float | None,
        capacity: int = 65536,
    ) -> None:
        self._q: queue.Queue = queue.Queue(maxsize=capacity)
        self._decode = decode
        self.idle_timeout = idle_timeout
        self.refused = 0
        self.dropped = 0
        self._closed = False
        self._sub = declare(self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        try:
            items = self._decode(sample)
        except DecodeError as e:
            self.refused += 1
            if self.refused == 1:
                log.warning("%s: refused payload: %s", sample.key_expr, e)
            return
        for it in items:
            try:
                self._q.put_nowait(it)
            except queue.Full:
                self.dropped += 1

    def __iter__(self) -> Iterator[Any]:
        return self

    def __next__(self) -> Any:
        if self._closed:
            raise StopIteration
        try:
            item = self._q.get(timeout=self.idle_timeout)
        except queue.Empty:
            raise StopIteration from None
        if item is _CLOSED:
            self._closed = True
            raise StopIteration
        return item

    def close(self) -> None:
        """Undeclares the subscriber; an iteration in progress ends."""
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None
        try:
            self._q.put_nowait(_CLOSED)
        except queue.Full:
            self._closed = True

    def __enter__(self) -> "Subscription":
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.close()


class RunClock:
    """The run's clock, from the ``Run`` messages on ``ppc/<fleet>/run``.

    ``t()`` is the run time a streamed sample is for:

    - once a ``Start`` is seen: ``(now − t0_unix_ns) / 1e9``, never below 0 (before the
      first tick it is 0). In realtime this is the run's time t = k·dt of the tick due
      now; in lockstep the run's time does not follow the wall clock and this is the
      wall time since the start;
    - before any ``Start`` is seen (the stream began before the run, or joined one in
      progress): 0, so a stream holds its t = 0 point, as the controller holds x0 until its
      first sample.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self.start: m.RunStart | None = None
        self.stopped: int | None = None

    def on_run(self, msg: m.RunStart | m.RunStop) -> None:
        """A ``Run`` message seen on the run key."""
        with self._cond:
            if isinstance(msg, m.RunStart):
                self.start, self.stopped = msg, None
            elif self.start is not None and msg.run_id == self.start.run_id:
                self.stopped = msg.run_id
            self._cond.notify_all()

    def t(self, now_ns: int | None = None) -> float:
        """The run time now (s), as the class says."""
        with self._lock:
            start = self.start
        if start is None:
            return 0.0
        now = time.time_ns() if now_ns is None else now_ns
        return max(0.0, (now - start.t0_unix_ns) / 1e9)

    def is_stopped(self) -> bool:
        """Whether the run whose Start was seen has been stopped."""
        with self._lock:
            return self.stopped is not None

    def wait_start(self, timeout: float) -> m.RunStart | None:
        """The run's Start, waiting up to ``timeout`` s for one."""
        with self._cond:
            self._cond.wait_for(lambda: self.start is not None, timeout)
            return self.start


def tap_states(fleet: str, robot: str, tap: m.Tap) -> list[m.State]:
    """The states of ``robot`` in ``tap``: items on ``ppc/<fleet>/robot/<robot>/state``, and
    those of ``robot`` in batches on ``ppc/<fleet>/batch/<node>/state``, in tap order."""
    own = f"ppc/{fleet}/robot/{robot}/state"
    batch_prefix = f"ppc/{fleet}/batch/"
    state_enc, batch_enc = codec.encoding_of(m.State), codec.encoding_of(m.StateBatch)
    out: list[m.State] = []
    for item in tap.items:
        if item.key == own and item.encoding == state_enc:
            out.append(codec.decode_as(m.State, state_enc, item.bytes))
        elif (
            item.encoding == batch_enc
            and item.key.startswith(batch_prefix)
            and item.key.endswith("/state")
            and item.key.count("/") == 4
        ):
            batch = codec.decode_as(m.StateBatch, batch_enc, item.bytes)
            out.extend(s for s in batch.states if s.robot == robot)
    return out


def paced(
    rate: float,
    stop: Callable[[], bool],
    *,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> Iterator[int]:
    """Yields 0, 1, 2, … at ``rate`` Hz until ``stop()``: sample ``k`` is due ``k / rate`` s
    after the first, and a sample that is late by more than a period is skipped over (the
    next one yielded is the one due now) rather than sent in a burst.

    ``clock`` (seconds, monotonic; default :func:`time.monotonic`) and ``sleep`` (default
    :func:`time.sleep`) are what it reads and waits with; tests pass a fake pair to check the
    pacing without depending on how the machine schedules them."""
    if not rate > 0:
        raise ValueError(f"rate {rate!r}: must be > 0 Hz")
    period = 1.0 / rate
    t0 = clock()
    k = 0
    while not stop():
        yield k
        k += 1
        due = t0 + k * period
        now = clock()
        if now > due + period:
            k = int((now - t0) / period)
            due = t0 + k * period
        if due > now:
            sleep(due - now)
