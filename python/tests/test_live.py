"""A live fleet driven from Python: a realtime run of the Rust coordinator whose omni robot
tracks a ``streamed`` reference, fed a circle by a separate Python process
(tests/stream_circle.py) through ``Fleet.stream_reference``; this process reads
``status()``, ``events()`` and ``states()`` during the run and ends it with ``stop()``.

Realtime on a debug build: dt = 0.002 s as the Rust streamed-reference test runs it; the
circle (radius 0.2 m, ω = 0.125 rad/s: 0.025 m/s per axis at most) is within the declared
v̄_r = 0.03 and the funnel's feasibility (coordinator check: every axis ok), and moves the
reference far more than the funnel's floor (0.05 m), so tracking is required.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import binary, free_port
from ppc_fleet import Fleet, NoAnswer
from ppc_fleet import messages as m

START_TIMEOUT = 60.0
ROBOT = "omni-0"
RADIUS, OMEGA, RATE = 0.2, 0.125, 50.0
DURATION = 30.0

MANIFEST = """[run]
name = "{fleet}"
duration = {duration}
dt = 0.002
mode = "realtime"

[references.circle]
type = "streamed"
dim = 3
timeout = 0.3

[[robots]]
id = "{robot}"
kind = "omni"
reference = "circle"
x0 = [0.0, 0.0, 0.0]
funnel_x = {{ p = 0.2, q = 0.05, mu = 0.2 }}
v_bar = [0.08, 0.08, 0.1]
bounds = {{ d_bar = 0.0, v_r_bar = [0.03, 0.03, 0.0] }}
"""


def wait_for(what: str, cond, timeout: float, poll: float = 0.2, why=lambda: ""):
    """``cond()``'s first truthy value, polled every ``poll`` s for up to ``timeout`` s."""
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        v = cond()
        if v:
            return v
        time.sleep(poll)
    pytest.fail(f"{what} not within {timeout} s {why()}")


def status_or_none(fleet: Fleet) -> dict | None:
    try:
        return fleet.status(timeout=2.0)
    except NoAnswer:
        return None


def start_coordinator(tmp_path: Path, fleet: str, port: int) -> subprocess.Popen:
    manifest = tmp_path / "fleet.toml"
    manifest.write_text(MANIFEST.format(fleet=fleet, duration=DURATION, robot=ROBOT))
    argv = [str(binary("coordinator")), "run", str(manifest), "--out", str(tmp_path / "out"),
            "-l", f"tcp/127.0.0.1:{port}", "--no-multicast-scouting",
            # the funnel is asserted from summary.json below; the verdict's deadline-miss
            # budget (1 %) is not this test's subject on a loaded 2-core debug build
            "--verdict", "report"]
    log = open(tmp_path / "coordinator.log", "w")
    return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path)


def start_streamer(tmp_path: Path, fleet: str, endpoint: str) -> subprocess.Popen:
    script = Path(__file__).with_name("stream_circle.py")
    argv = [sys.executable, str(script), fleet, endpoint, ROBOT, "circle", "0", "0",
            str(RADIUS), str(OMEGA), str(RATE)]
    out = open(tmp_path / "streamer.log", "w")
    return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=tmp_path)


def test_a_python_process_streams_a_circle_into_a_realtime_fleet(tmp_path):
    port = free_port()
    fleet_name, endpoint = f"py{port}", f"tcp/127.0.0.1:{port}"
    # the streamer first: its client retries until the coordinator listens, and so hears Start
    streamer = start_streamer(tmp_path, fleet_name, endpoint)
    coord = start_coordinator(tmp_path, fleet_name, port)
    logs = lambda: "\n" + "\n".join(  # noqa: E731
        f"--- {n}\n{(tmp_path / n).read_text()[-3000:]}" for n in ["coordinator.log", "streamer.log"]
    )
    try:
        with Fleet(fleet_name, connect=[endpoint], open_timeout=START_TIMEOUT) as fleet:
            events = fleet.events(idle_timeout=None)
            check_live_run(fleet, logs)
            answer = fleet.stop()
            assert answer["accepted"] is True, answer
            assert coord.wait(START_TIMEOUT) == 0, logs()
            assert streamer.wait(START_TIMEOUT) == 0, logs()
            events.close()
            kinds = [e.kind for e in events if isinstance(e, m.Event)]
    finally:
        for p in (streamer, coord):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert "reference-resumed" in kinds, f"{kinds}{logs()}"
    assert kinds.index("reference-stale") < kinds.index("reference-resumed"), kinds
    assert "sent" in (tmp_path / "streamer.log").read_text()
    check_summary(tmp_path / "out" / "summary.json", logs)


def check_live_run(fleet: Fleet, logs) -> None:
    """During the run: status answers, states come in order, the robot follows the circle."""
    st = wait_for("a running status with progress", lambda: (s := status_or_none(fleet))
                  and s["phase"] == "running" and s["progress"] > 0 and s, START_TIMEOUT, why=logs)
    assert st["fleet"] == fleet.name and st["run_id"] > 0 and 0 < st["progress"] < 1, st
    assert [r["robot"] for r in st["robots"]] == [ROBOT], st["robots"]
    with fleet.states(ROBOT, idle_timeout=10.0) as states:
        got = [s for _, s in zip(range(200), states)]
    assert len(got) == 200, f"only {len(got)} states{logs()}"
    seqs = [s.seq for s in got]
    assert all(b > a for a, b in zip(seqs, seqs[1:])), seqs
    assert all(s.robot == ROBOT and len(s.x) == 3 and s.run_id == st["run_id"] for s in got)
    # let the reference travel an arc of 1 rad (a chord of 0.19 m, ~4 times the funnel's floor)
    t_arc = 1.0 / OMEGA + 1.0
    wait_for(f"run time {t_arc} s", lambda: (s := status_or_none(fleet)) and s["t"] >= t_arc,
             START_TIMEOUT, why=logs)
    with fleet.states(ROBOT, idle_timeout=10.0) as states:
        last = next(states)
    want = (RADIUS * (math.cos(OMEGA * last.t) - 1), RADIUS * math.sin(OMEGA * last.t))
    moved = math.hypot(last.x[0], last.x[1])
    assert moved > 0.15, f"the robot did not follow the circle: x = {last.x} at t = {last.t}"
    err = math.hypot(last.x[0] - want[0], last.x[1] - want[1])
    # inside the funnel |e_i| < ρ_x,i(t) < 0.08 per axis (0.11 in the plane); at the origin 0.19
    assert err < 0.12, f"x = {last.x}, circle at {want}, t = {last.t}"


def check_summary(path: Path, logs) -> None:
    """After the stop: the run ended early and the robot stayed inside its funnel."""
    summary = json.loads(path.read_text())
    (r,) = [r for r in summary["robots"] if r["robot"] == ROBOT]
    assert r["ticks_seen"] > 1000, r
    assert r["last_seq"] * 0.002 < DURATION - 5, f"stop did not end the run early: {r['last_seq']}"
    assert r["ticks_outside_x"] == 0, f"{r}{logs()}"
    assert r["worst_ex_ratio"] < 1.0, r


BATCH_MANIFEST = """[run]
name = "{fleet}"
duration = 600.0
dt = 0.01
mode = "lockstep"
batch = true

[references.ring]
type = "circle"
center = [0.0, 0.0]
radius = 0.2
omega = 0.1
{robots}"""

BATCH_ROBOT = """
[[robots]]
id = "{id}"
kind = "omni"
reference = "ring"
phase = {phase}
funnel_x = {{ p = 0.2, q = 0.05, mu = 0.2 }}
v_bar = [0.08, 0.08, 0.1]
bounds = {{ d_bar = 0.0 }}
"""


def test_states_of_a_batched_lockstep_fleet_and_a_stop(tmp_path):
    """One plant hosting two robots sends StateBatches: states(robot) takes that robot's out
    of the tapped batches; the run clock follows the Start; stop() ends a 600 s run."""
    port = free_port()
    fleet_name, endpoint = f"pyb{port}", f"tcp/127.0.0.1:{port}"
    robots = "".join(BATCH_ROBOT.format(id=f"omni-{i}", phase=3.14159 * i) for i in range(2))
    manifest = tmp_path / "fleet.toml"
    manifest.write_text(BATCH_MANIFEST.format(fleet=fleet_name, robots=robots))
    argv = [str(binary("coordinator")), "run", str(manifest), "-l", endpoint, "--no-multicast-scouting"]
    log = open(tmp_path / "coordinator.log", "w")
    coord = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path)
    why = lambda: "\n" + (tmp_path / "coordinator.log").read_text()[-3000:]  # noqa: E731
    try:
        with Fleet(fleet_name, connect=[endpoint], open_timeout=START_TIMEOUT) as fleet:
            with fleet.states("omni-1", idle_timeout=START_TIMEOUT) as states:
                got = [s for _, s in zip(range(300), states)]
            assert len(got) == 300, f"{len(got)} states{why()}"
            assert all(s.robot == "omni-1" for s in got)
            seqs = [s.seq for s in got]
            assert all(b > a for a, b in zip(seqs, seqs[1:])), seqs
            start = fleet.clock.wait_start(1.0)
            assert start is not None and start.mode == m.Mode.LOCKSTEP and start.ticks == 60000
            assert got[0].run_id == start.run_id and fleet.clock.t() > 0
            answer = fleet.stop()
            assert answer["accepted"] is True and answer["run_id"] == start.run_id, answer
            assert coord.wait(START_TIMEOUT) == 0, why()
            wait_for("the run's Stop", fleet.clock.is_stopped, 10.0, why=why)
        assert "stop requested" in (tmp_path / "coordinator.log").read_text(), why()
    finally:
        if coord.poll() is None:
            coord.kill()
            coord.wait()
