"""The Fleet client without a fleet: its errors when nobody answers, the run clock, the
tap's states of one robot (per-robot and batch keys), and stream pacing."""

from __future__ import annotations

import time

import pytest

from conftest import free_port
from ppc_fleet import Fleet, FleetError, NoAnswer, codec
from ppc_fleet import messages as m
from ppc_fleet.live import RunClock, paced, tap_states


def state(robot: str, seq: int) -> m.State:
    return m.State(robot, 9, seq, seq * 0.002, [0.0, 1.0, 2.0], [0.0] * 3, [0.0] * 3, [0.0] * 3)


def test_a_client_with_no_fleet_at_its_endpoint_names_the_fleet_and_endpoint():
    ep = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(FleetError, match=rf"fleet 'nobody'.*client session to {ep}"):
        Fleet("nobody", connect=[ep], open_timeout=0.5)


def test_an_unanswered_query_names_the_fleet_key_and_endpoint():
    with Fleet("nobody", mode="peer", listen=[f"tcp/127.0.0.1:{free_port()}"]) as fleet:
        with pytest.raises(NoAnswer, match=r"fleet 'nobody': no answer on ppc/nobody/status within 0.3 s"):
            fleet.status(timeout=0.3)
        with pytest.raises(NoAnswer, match=r"ppc/nobody/control/stop.*operator"):
            fleet.stop(timeout=0.3)


def test_bad_names_and_tls_endpoints_are_refused():
    with pytest.raises(FleetError, match="not a key chunk"):
        Fleet("a/b")
    with pytest.raises(FleetError, match="tls/localhost:7447: tls/ links are refused"):
        Fleet("demo", connect=["tls/localhost:7447"])


def test_the_run_clock_is_zero_before_a_start_then_the_runs_time():
    clock = RunClock()
    assert clock.t() == 0.0 and clock.wait_start(0.01) is None
    t0 = 1_000_000_000_000
    clock.on_run(m.RunStart(7, m.Mode.REALTIME, t0, 100))
    assert clock.t(now_ns=t0 - 300_000_000) == 0.0, "before the first tick"
    assert clock.t(now_ns=t0 + 1_500_000_000) == 1.5
    assert not clock.is_stopped()
    clock.on_run(m.RunStop(6))
    assert not clock.is_stopped(), "another run's stop"
    clock.on_run(m.RunStop(7))
    assert clock.is_stopped() and clock.wait_start(0.01).run_id == 7


def test_tap_states_takes_the_robots_own_and_batched_states_in_order():
    own, batch = codec.encoding_of(m.State), codec.encoding_of(m.StateBatch)
    items = [
        m.TapItem("ppc/f/robot/a/state", own, codec.encode(state("a", 1))),
        m.TapItem("ppc/f/robot/b/state", own, codec.encode(state("b", 1))),
        m.TapItem("ppc/f/robot/a/cmd", codec.encoding_of(m.Cmd), codec.encode(m.Cmd("a", 9, 1, 0.0, [0.0]))),
        m.TapItem("ppc/f/batch/p/state", batch,
                  codec.encode(m.StateBatch("p", [state("b", 2), state("a", 2)]))),
        m.TapItem("ppc/g/robot/a/state", own, codec.encode(state("a", 3))),  # another fleet
    ]
    got = tap_states("f", "a", m.Tap("plant-1", items))
    assert [(s.robot, s.seq) for s in got] == [("a", 1), ("a", 2)]


class FakeClock:
    """A monotonic clock that moves only when slept on or told to (``advance``): what
    :func:`paced` does at each instant, independent of how the machine schedules it."""

    def __init__(self) -> None:
        self.now = 0.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        assert s > 0, f"paced slept {s} s"
        self.sleeps.append(s)
        self.now += s

    def advance(self, s: float) -> None:
        self.now += s


def paced_on(clock: FakeClock, rate: float, n: int, work=lambda k: None) -> list[tuple[int, float]]:
    """The first ``n`` (k, instant) that ``paced`` yields on ``clock``, ``work(k)`` run at
    each (it may advance the clock: the caller's time per sample, or a stall)."""
    got: list[tuple[int, float]] = []
    for k in paced(rate, lambda: len(got) >= n, clock=clock, sleep=clock.sleep):
        got.append((k, clock()))
        work(k)
    return got


def test_paced_yields_each_sample_at_its_instant_without_drift():
    clock = FakeClock()
    got = paced_on(clock, 100.0, 10)
    assert [k for k, _ in got] == list(range(10))
    assert [t for _, t in got] == pytest.approx([0.01 * k for k in range(10)])
    assert clock.sleeps == pytest.approx([0.01] * 10), "a period's sleep after each sample"
    # the caller's own time per sample comes off the sleep, so the instants do not drift
    clock = FakeClock()
    got = paced_on(clock, 100.0, 10, work=lambda k: clock.advance(0.004))
    assert [k for k, _ in got] == list(range(10))
    assert [t for _, t in got] == pytest.approx([0.01 * k for k in range(10)])
    assert clock.sleeps == pytest.approx([0.006] * 10)


def test_paced_skips_over_a_stall_and_catches_up_on_a_short_delay():
    # a stall of 5.5 periods after sample 0: one sample (the one due, 5), not a burst of
    # 1..5, then on at the rate from there
    clock = FakeClock()
    got = paced_on(clock, 100.0, 4, work=lambda k: clock.advance(0.055) if k == 0 else None)
    assert [k for k, _ in got] == [0, 5, 6, 7]
    assert [t for _, t in got] == pytest.approx([0.0, 0.055, 0.06, 0.07])
    # late by less than a period: nothing is skipped, the late sample goes at once and the
    # next at its own instant
    clock = FakeClock()
    got = paced_on(clock, 100.0, 4, work=lambda k: clock.advance(0.015) if k == 0 else None)
    assert [k for k, _ in got] == [0, 1, 2, 3]
    assert [t for _, t in got] == pytest.approx([0.0, 0.015, 0.02, 0.03])
    with pytest.raises(ValueError, match="rate 0"):
        next(paced(0, lambda: False))


def test_paced_on_the_real_clock_is_never_early():
    """On the real clock only what a loaded machine cannot break: sample k is yielded no
    earlier than k periods after the start (a late wake may skip samples, so the ks need
    only increase), and ten of them take at least nine periods."""
    began = time.monotonic()
    got: list[tuple[int, float]] = []
    for k in paced(100.0, lambda: len(got) >= 10):
        got.append((k, time.monotonic() - began))
    ks = [k for k, _ in got]
    assert ks[0] == 0 and all(a < b for a, b in zip(ks, ks[1:])), ks
    # 1 ms of slack for the clock's and sleep's granularity
    assert all(t >= 0.01 * k - 0.001 for k, t in got), got
    assert time.monotonic() - began >= 0.085


def test_stream_reference_puts_refsamples_with_their_encoding():
    """A second session receives what stream_reference puts: the encoding the Rust
    controller checks, seq counting, t = 0 while no Start was seen; bad samples refused."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    samples = [([0.1 * k, 0.0], [1.0, 0.0]) for k in range(5)]
    with Fleet("f", mode="peer", listen=[ep]) as rx, Fleet("f", connect=[ep], open_timeout=10) as tx:
        got = []
        sub = rx.session.declare_subscriber("ppc/f/ref/teleop", lambda s: got.append(
            (str(s.encoding), s.payload.to_bytes())))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:  # until the subscription is known
            tx.stream_reference("teleop", [([0.0, 0.0], [0.0, 0.0])], rate=20.0)
        got.clear()
        assert tx.stream_reference("teleop", samples, rate=200.0) == 5
        deadline = time.monotonic() + 10
        while len(got) < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        sub.undeclare()
        msgs = [codec.decode_as(m.RefSample, enc, b) for enc, b in got]
        assert {enc for enc, _ in got} == {"application/octet-stream;ppc.RefSample/v1"}
        assert [(s.name, s.seq, s.t, s.x) for s in msgs] == [("teleop", k, 0.0, x) for k, (x, _) in enumerate(samples)]
        with pytest.raises(ValueError, match=r"reference 'teleop' sample 0: non-finite"):
            tx.stream_reference("teleop", lambda t: ([float("nan")], [0.0]), rate=10.0)
        with pytest.raises(ValueError, match="x has 2 values, v 1"):
            tx.stream_reference("teleop", [([0.0, 0.0], [0.0])], rate=10.0)
