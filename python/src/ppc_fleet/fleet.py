"""``Fleet``: a Zenoh client of a running fleet (what ``ppc`` does, from Python).

One Zenoh session, multicast scouting off, per ``Fleet``::

    with Fleet("demo", connect=["tcp/127.0.0.1:7447"]) as fleet:
        print(fleet.status()["phase"])
        for state in fleet.states("omni-0", idle_timeout=2.0):
            print(state.seq, state.x)

- :meth:`Fleet.status`: the coordinator's answer on ``ppc/<fleet>/status`` (a dict);
- :meth:`Fleet.events`: the run's events on ``ppc/<fleet>/events``, as they come;
- :meth:`Fleet.states`: one robot's states, from the plants' taps ``ppc/<fleet>/tap/*``
  (never from the loop's keys: a subscriber there would cost the loop a second send);
- :meth:`Fleet.stream_reference`: ``RefSample``s on ``ppc/<fleet>/ref/<name>``;
- :meth:`Fleet.stop`: ends the run now (``ppc/<fleet>/control/stop``).

Under the shipped access control (deploy/security) the ``operator`` role (and the
coordinator's) may put ``ppc/*/ref/*`` and query ``control/stop``; a ``monitor`` may only
watch: pass the operator's certificates as ``tls`` (or its JSON5 as ``config``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence, Union

import zenoh

from . import codec
from . import messages as m
from .errors import DecodeError
from .live import RunClock, Subscription, paced, tap_states


class FleetError(RuntimeError):
    """The session could not be opened, or the fleet did not answer."""


class NoAnswer(FleetError):
    """Nobody answered a query on a key of the fleet within the timeout."""


@dataclass(frozen=True)
class Tls:
    """Mutual-TLS files for ``quic/`` endpoints (docs/multi-host.md): the CA and this
    role's certificate and key (their CN is the role the router's access control grants)."""

    root_ca: Union[str, Path]
    certificate: Union[str, Path]
    private_key: Union[str, Path]


Sample = tuple[Sequence[float], Sequence[float]]
"""One reference sample (x_ref, ẋ_ref)."""
Source = Union[Callable[[float], Sample], Iterable[Sample]]


def _config(mode: str, connect: Sequence[str], listen: Sequence[str], config: str | Path | None,
            tls: Tls | None, open_timeout: float) -> zenoh.Config:
    """The session's configuration: the file's (if any), then these settings."""
    for ep in [*connect, *listen]:
        if ep.startswith("tls/"):
            raise FleetError(f"{ep}: tls/ links are refused, as by the Rust nodes (zenoh 1.10's "
                             "TLS link is unsound, zenoh#2557); use quic/ with the same files")
    cfg = zenoh.Config.from_file(str(config)) if config is not None else zenoh.Config()
    settings: dict[str, Any] = {
        "mode": mode,
        "scouting/multicast/enabled": False,
        "connect/timeout_ms": int(open_timeout * 1000),
        "connect/retry": {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2},
    }
    if connect:
        settings["connect/endpoints"] = list(connect)
    if listen:
        settings["listen/endpoints"] = list(listen)
    if tls is not None:
        settings["transport/link/tls"] = {
            "root_ca_certificate": str(tls.root_ca),
            "connect_certificate": str(tls.certificate),
            "connect_private_key": str(tls.private_key),
            "enable_mtls": True,
            "verify_name_on_connect": True,
        }
    for key, value in settings.items():
        cfg.insert_json5(key, json.dumps(value))
    return cfg


class Fleet:
    """A client session with fleet ``name`` (the manifest's ``run.name``).

    ``connect``: the endpoints to reach (a coordinator's ``-l`` or a router), ``mode``:
    Zenoh's (``client`` by default; ``peer`` also works), ``listen``: endpoints of its own,
    ``config``: a Zenoh JSON5 file applied first (e.g. deploy/security/operator.json5),
    ``tls``: mutual-TLS files, ``open_timeout``: how long a client retries its endpoints.
    The session also follows ``ppc/<fleet>/run``, for :attr:`clock`.
    """

    def __init__(
        self,
        name: str,
        connect: Sequence[str] = (),
        *,
        mode: str = "client",
        listen: Sequence[str] = (),
        config: str | Path | None = None,
        tls: Tls | None = None,
        open_timeout: float = 10.0,
    ) -> None:
        if not name or any(c in name for c in "/*$?#"):
            raise FleetError(f"fleet name {name!r}: not a key chunk (no '/', '*', '$', '?', '#')")
        self.name = name
        self.endpoints = list(connect) or list(listen)
        cfg = _config(mode, connect, listen, config, tls, open_timeout)
        try:
            self.session = zenoh.open(cfg)
        except zenoh.ZError as e:
            raise FleetError(f"fleet {name!r}: opening a {mode} session to {self._where()}: {e}") from None
        self.clock = RunClock()
        self._run_sub = self.session.declare_subscriber(self.key("run"), self._on_run)

    def key(self, rest: str) -> str:
        """``ppc/<fleet>/<rest>``."""
        return f"ppc/{self.name}/{rest}"

    def _where(self) -> str:
        return ", ".join(self.endpoints) if self.endpoints else "the configured endpoints"

    def _on_run(self, sample: zenoh.Sample) -> None:
        try:
            msg = codec.decode_as(m.RunStart, str(sample.encoding), sample.payload.to_bytes())
        except DecodeError:
            return
        self.clock.on_run(msg)

    def close(self) -> None:
        """Closes the session (every subscription of it ends)."""
        if not self.session.is_closed():
            self.session.close()

    def __enter__(self) -> "Fleet":
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.close()

    def query(self, rest: str, timeout: float, hint: str) -> bytes:
        """The payload of the first reply on ``ppc/<fleet>/<rest>``, asking again every
        250 ms until ``timeout`` s (a session just opened may not know the queryable yet)."""
        key = self.key(rest)
        until = time.monotonic() + timeout
        errors = []
        while True:
            each = max(0.01, min(0.25, until - time.monotonic()))
            for reply in self.session.get(key, timeout=each):
                if reply.ok is not None:
                    return reply.ok.payload.to_bytes()
                errors.append(reply.err.payload.to_string())
            if time.monotonic() >= until:
                why = f" (replies were errors: {errors[-1]})" if errors else ""
                raise NoAnswer(f"fleet {self.name!r}: no answer on {key} within {timeout} s via "
                               f"{self._where()}: {hint}{why}")

    def _json(self, rest: str, timeout: float, hint: str) -> dict:
        raw = self.query(rest, timeout, hint)
        try:
            return json.loads(raw)
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise FleetError(f"{self.key(rest)}: the answer is not JSON: {e}") from None

    def status(self, timeout: float = 10.0) -> dict:
        """The coordinator's status: ``fleet``, ``phase`` (waiting, running, done), ``run_id``,
        ``progress`` (0 to 1), ``t``, ``dt``, ``duration``, ``robots`` (per-robot statistics so
        far) and ``events`` (the run's latest 256, as JSON objects)."""
        return self._json("status", timeout, "no coordinator of this fleet is reachable, "
                          "or the access control refused the query")

    def stop(self, timeout: float = 10.0) -> dict:
        """Asks the coordinator to end the run now, as if its duration were over; its answer
        (``accepted``, ``run_id``, ``t``, ``phase``, ``message``). Under the shipped access
        control only the ``operator`` and ``coordinator`` roles may."""
        return self._json("control/stop", timeout, "no coordinator of this fleet is reachable, "
                          "or the access control refused this role (only operator and coordinator "
                          "may stop a run)")

    def events(self, idle_timeout: float | None = None) -> Subscription:
        """The events published on ``ppc/<fleet>/events`` from now on (:class:`m.Event`), as
        an iterator that ends after ``idle_timeout`` s without one (``None``: at
        :meth:`Subscription.close`). The run's earlier events are in ``status()["events"]``."""
        def decode(s: zenoh.Sample) -> list:
            return [codec.decode_as(m.Event, str(s.encoding), s.payload.to_bytes())]

        return self._subscribe("events", decode, idle_timeout)

    def states(self, robot: str, idle_timeout: float | None = None) -> Subscription:
        """The states of ``robot`` (:class:`m.State`) from now on, in the order its plant
        published them, from the plants' taps (about every 5 ms), never the loop's keys."""
        def decode(s: zenoh.Sample) -> list:
            tap = codec.decode_as(m.Tap, str(s.encoding), s.payload.to_bytes())
            return tap_states(self.name, robot, tap)

        return self._subscribe("tap/*", decode, idle_timeout)

    def _subscribe(self, rest: str, decode: Callable, idle_timeout: float | None) -> Subscription:
        key = self.key(rest)
        return Subscription(lambda cb: self.session.declare_subscriber(key, cb), decode, idle_timeout)

    def stream_reference(
        self,
        name: str,
        source: Source,
        rate: float,
        *,
        duration: float | None = None,
        until_stop: bool = True,
    ) -> int:
        """Publishes ``RefSample``s of reference ``name`` at ``rate`` Hz on
        ``ppc/<fleet>/ref/<name>``, blocking, until ``source`` ends, ``duration`` s passed,
        or (``until_stop``) the run whose Start was seen is stopped; the samples sent.

        ``source`` is a function of the run time t (s) → (x, ẋ), or an iterable of (x, ẋ)
        pairs, one per sample. ``t`` (also the sample's ``t``) is :attr:`clock`'s: the run's
        time since its Start's ``t0_unix_ns``, 0 before a Start is seen (see
        :class:`RunClock`). The controller holds the latest sample until the next.
        """
        key = self.key(f"ref/{name}")
        enc = zenoh.Encoding(codec.encoding_of(m.RefSample))
        pub = self.session.declare_publisher(key, encoding=enc)
        samples = None if callable(source) else iter(source)
        began = time.monotonic()
        sent = 0

        def over() -> bool:
            late = duration is not None and time.monotonic() - began >= duration
            return late or (until_stop and self.clock.is_stopped()) or self.session.is_closed()

        try:
            for _ in paced(rate, over):
                t = self.clock.t()
                if samples is None:
                    x, v = source(t)  # type: ignore[operator]
                else:
                    try:
                        x, v = next(samples)
                    except StopIteration:
                        break
                pub.put(codec.encode(_sample(name, sent, t, x, v)))
                sent += 1
        finally:
            pub.undeclare()
        return sent


def _sample(name: str, seq: int, t: float, x: Sequence[float], v: Sequence[float]) -> m.RefSample:
    """Sample ``seq`` of reference ``name``, refusing what the controller would refuse."""
    xs, vs = [float(a) for a in x], [float(a) for a in v]
    if len(xs) != len(vs):
        raise ValueError(f"reference {name!r} sample {seq}: x has {len(xs)} values, v {len(vs)}")
    if not all(math.isfinite(a) for a in xs + vs):
        raise ValueError(f"reference {name!r} sample {seq}: non-finite value in x={xs} v={vs}")
    return m.RefSample(name=name, seq=seq, t=t, x=xs, v=vs)
