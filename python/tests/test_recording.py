"""read_run against what the Rust reader reads (`coordinator export`) of runs recorded by the
real fleet: a per-robot run, a batched run, a split run and a truncated copy; and the
per-robot figures against `coordinator analyze --json`. Ticks recorded twice are reported
(`Run.duplicates`, a DuplicateTicksWarning) in hand-made files, which need no binaries."""

from __future__ import annotations

import json
import math
import shutil
import warnings
from pathlib import Path

import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

import fleet_runs
from ppc_fleet.analysis import figures
from ppc_fleet.recording import (
    CHANNELS,
    DuplicateTicksWarning,
    RecordingError,
    TruncatedRecordingWarning,
    read_run,
)

TICKS = 1001  # 1 s at dt = 1 ms, ticks 0..=1000


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """The module's recordings: per-robot (zstd chunks), batched (uncompressed chunks), and
    per-robot split in files of 100 kB (lz4 chunks)."""
    tmp = tmp_path_factory.mktemp("runs")
    return {
        "per_robot": fleet_runs.record(tmp, "pyrec"),
        "batched": fleet_runs.record(tmp, "pybatch", True, "--compression", "none"),
        "split": fleet_runs.record(tmp, "pysplit", False, "--split-size", "100000", "--compression", "lz4"),
    }


def same(a, b) -> bool:
    """Exact equality; NaN equals NaN, and a JSON null equals NaN or None."""
    if b is None:
        return a is None or (isinstance(a, float) and math.isnan(a))
    if isinstance(b, float) and math.isnan(b):
        return isinstance(a, float) and math.isnan(a)
    return a == b and isinstance(a, bool) == isinstance(b, bool)


def assert_frame_holds(df: pd.DataFrame, lines: list[dict], where: str) -> None:
    """`df` holds `lines` (JSON objects) value for value, row by row in order: a column per
    scalar, `<field>_<i>` per axis (NaN past a shorter vector), and the MCAP times."""
    assert len(df) == len(lines), f"{where}: {len(df)} rows, {len(lines)} lines"
    expected = {"log_time", "publish_time"}
    for obj in lines:
        for k, v in obj.items():
            expected |= {f"{k}_{i}" for i in range(len(v))} if isinstance(v, list) else {k}
    assert set(df.columns) == expected, f"{where}: columns {sorted(set(df.columns) ^ expected)}"
    cols = {c: df[c].tolist() for c in df.columns}
    for r, obj in enumerate(lines):
        for k, v in obj.items():
            pairs = [(f"{k}_{i}", x) for i, x in enumerate(v)] if isinstance(v, list) else [(k, v)]
            for col, want in pairs:
                got = cols[col][r]
                if isinstance(want, float) or (want is None and isinstance(v, list)):
                    got = float(got)
                assert same(got, want), f"{where}: row {r} {col}: {got!r} != {want!r}"


def assert_equals_export(run, out: Path) -> None:
    """`run` holds what `coordinator export` wrote into `out`: every robot's channels, the
    events, the metadata records and, when the export wrote `duplicates.json`, the ticks
    recorded more than once."""
    exported = sorted(p.name for p in out.iterdir() if p.is_dir() and p.name != "refs")
    assert sorted(run.robots) == exported
    for rid in exported:
        for ch in CHANNELS:
            lines = fleet_runs.jsonl(out / rid / f"{ch}.jsonl")
            assert_frame_holds(getattr(run.robots[rid], ch), lines, f"{rid} {ch}")
    assert_frame_holds(run.events, fleet_runs.jsonl(out / "events.jsonl"), "events")
    assert run.run_markers == fleet_runs.jsonl(out / "run.jsonl")
    if (out / "duplicates.json").exists():
        assert_duplicates(run, json.loads((out / "duplicates.json").read_text()))
    meta = json.loads((out / "metadata.json").read_text())
    assert run.metadata == meta
    assert run.fleet == meta["ppc.fleet"]["name"]
    assert run.run_id == int(meta["ppc.fleet"]["run_id"])
    assert run.mode == "lockstep" and run.manifest == meta["ppc.fleet"]["manifest"]
    assert set(run.configs) == set(meta["ppc.robots"]) == {"arm-0", "omni-0"}
    assert run.configs["arm-0"]["tau_bar"] == [10.0, 10.0]
    assert [f["robot"] for f in run.feasibility] == ["arm-0", "omni-0"]


DUPLICATE_FIELDS = ["robot", "kind", "seq", "copies"]


def assert_duplicates(run, want: list[dict]) -> None:
    """`run.duplicates` holds the (robot, kind, seq, copies) objects `want`, row for row in
    (robot, kind, seq) order, and nothing else."""
    df = run.duplicates
    assert list(df.columns) == DUPLICATE_FIELDS
    assert all(isinstance(d, dict) and sorted(d) == sorted(DUPLICATE_FIELDS) for d in want), want
    want = sorted(want, key=lambda d: (d["robot"], d["kind"], d["seq"]))
    got = df.to_dict("records")
    assert got == want, f"duplicates: {got} != {want}"
    assert all(type(d["seq"]) is int and type(d["copies"]) is int for d in got)


def channel_counts(file: Path) -> dict[str, int]:
    """Messages per topic from the file's own summary, read with mcap's seeking reader."""
    with file.open("rb") as f:
        s = make_reader(f).get_summary()
    return {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}


def assert_whole_ticks(run) -> None:
    """Every tick once per robot and channel, in order, each logged at its run time t (the
    recorder's log time; a batch element's, as the reader splits it)."""
    for rid, d in run.robots.items():
        for ch in CHANNELS:
            df = getattr(d, ch)
            assert df["seq"].tolist() == list(range(TICKS)), f"{rid} {ch}"
            ns = [math.floor(t * 1e9 + 0.5) for t in df["t"].tolist()]
            assert df["log_time"].tolist() == ns, f"{rid} {ch}: log time = t"


def test_a_per_robot_run_reads_as_the_rust_export(runs, tmp_path):
    file = runs["per_robot"] / "run.mcap"
    run = read_run(file)
    out, line = fleet_runs.export(file, tmp_path / "export")
    assert_equals_export(run, out)
    counts = channel_counts(file)
    for rid in run.robots:
        for ch in CHANNELS:
            assert counts[f"ppc/pyrec/robot/{rid}/{ch}"] == TICKS
            assert f"{rid} state {TICKS} cmd {TICKS} telemetry {TICKS}" in line
    viz = sum(n for t, n in counts.items() if "/viz/" in t)
    assert viz > 0 and run.skipped == viz, "the 3D view's protobuf channels are skipped"
    assert_whole_ticks(run)
    assert set(run.events["robot"]) == {"arm-0"} and run.events["t_end"].isna().any()
    j = run["arm-0"].joined
    assert j.index.name == "t" and len(j) == TICKS
    assert j["u_1"].tolist() == run["arm-0"].cmd["u_1"].tolist()
    assert j["e_v_0"].tolist() == run["arm-0"].telemetry["e_v_0"].tolist()
    assert "e_v_0" not in run["omni-0"].telemetry, "a single-stage law has no e_v columns"


def test_a_batched_run_is_split_per_robot_as_the_rust_export(runs, tmp_path):
    file = runs["batched"] / "run.mcap"
    counts = channel_counts(file)
    assert not any("/robot/" in t for t in counts), f"a batched run has no per-robot keys: {counts}"
    batches = sum(n for t, n in counts.items() if "/batch/" in t)
    run = read_run(runs["batched"])
    assert run.batches == batches > 0
    out, _ = fleet_runs.export(file, tmp_path / "export")
    assert_equals_export(run, out)
    assert_whole_ticks(run)


@pytest.mark.parametrize("kind", ["per_robot", "batched", "split"])
def test_the_figures_equal_analyze_json(runs, kind):
    """`analyze --json FIRST_FILE` (split files read after it) against analysis.figures."""
    run = read_run(runs[kind])
    mine = figures(run)
    theirs = {r["robot"]: r for r in fleet_runs.analyze(runs[kind] / "run.mcap")["robots"]}
    assert set(mine) == set(theirs)
    ints = ["ticks_seen", "first_seq", "last_seq", "cmds_seen", "last_cmd_seq", "telemetry_seen",
            "ticks_outside_x", "ticks_outside_v", "deadline_misses", "clamps"]
    floats = ["worst_u_ratio", "worst_ex_ratio", "worst_ev_ratio", "saturation_share",
              "time_outside_x", "time_outside_v"]
    for rid, f in mine.items():
        t = theirs[rid]
        assert f.ticks_seen == TICKS and f.ticks_with_telemetry == TICKS
        for k in ints:
            assert getattr(f, k) == t[k], f"{rid} {k}: {getattr(f, k)} != {t[k]}"
        pairs = [(k, getattr(f, k), t[k]) for k in floats]
        pairs += [(f"rms_e_x[{i}]", a, b) for i, (a, b) in enumerate(zip(f.rms_e_x, t["rms_e_x"], strict=True))]
        for k, a, b in pairs:
            assert abs(a - b) <= 1e-12 * abs(b), f"{rid} {k}: {a!r} vs {b!r}"
        assert f.worst_u_ratio > 0 and f.worst_ex_ratio > 0 and all(x > 0 for x in f.rms_e_x)


# the fields that differ between two lockstep runs of one manifest (ids, wall-clock times)
WALL = {"run_id", "rtt_ns", "late_rtt_ns", "tick_late_ns", "compute_ns", "publish_time"}


def test_a_split_run_reads_as_one(runs, tmp_path):
    split = read_run(runs["split"])
    assert len(split.files) > 2 and split.files[1].name == "run.1.mcap"
    out, _ = fleet_runs.export(runs["split"] / "run.mcap", tmp_path / "export")
    assert_equals_export(split, out)
    assert_whole_ticks(split)
    whole = read_run(runs["per_robot"])
    for rid in whole.robots:
        for ch in CHANNELS:
            a, b = getattr(split.robots[rid], ch), getattr(whole.robots[rid], ch)
            keep = [c for c in b.columns if c not in WALL]
            pd.testing.assert_frame_equal(a[keep], b[keep], check_exact=True, obj=f"{rid} {ch}")


@pytest.mark.parametrize("kind", ["per_robot", "batched", "split"])
def test_a_truncated_copy_warns_naming_it_and_reads_a_prefix(runs, tmp_path, kind):
    """A copy cut at 3/5 of its bytes (zstd, uncompressed and lz4 chunks; the split run's
    first file): a warning naming it, a prefix of every channel, and what the Rust reader
    reads of it."""
    src = runs[kind] / "run.mcap"
    cut = tmp_path / "cut.mcap"
    data = src.read_bytes()
    cut.write_bytes(data[: len(data) * 3 // 5])
    with pytest.warns(TruncatedRecordingWarning, match="cut.mcap"):
        part = read_run(cut)
    assert part.truncated is not None and "cut.mcap" in part.truncated
    whole = read_run(src)
    n = len(part["arm-0"].state)
    assert 0 < n < len(whole["arm-0"].state)
    for rid in whole.robots:
        for ch in CHANNELS:
            a, b = getattr(part.robots[rid], ch), getattr(whole.robots[rid], ch)
            pd.testing.assert_frame_equal(a, b.iloc[: len(a)], check_exact=True, obj=f"{rid} {ch}")
    with pytest.warns(TruncatedRecordingWarning):
        out, _ = fleet_runs.export(cut, tmp_path / "export")
        assert_equals_export(read_run(cut), out)


def test_a_missing_or_non_mcap_file_is_an_error_naming_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.mcap"):
        read_run(tmp_path / "nope.mcap")
    bad = tmp_path / "bad.mcap"
    bad.write_text("[run]\nname = 'not a recording'\n")
    with pytest.raises(RecordingError, match="bad.mcap.*not an MCAP file"):
        read_run(bad)
    shutil.copy(bad, tmp_path / "run.mcap")
    with pytest.raises(RecordingError, match="run.mcap"):
        read_run(tmp_path)


# ---- ticks recorded more than once, in hand-made files (no binaries) ----

SCHEMAS = {
    "state": "ppc.State/v2",
    "cmd": "ppc.Cmd/v1",
    "telemetry": "ppc.Telemetry/v1",
    "state_batch": "ppc.StateBatch/v2",
    "cmd_batch": "ppc.CmdBatch/v1",
    "telemetry_batch": "ppc.TelemetryBatch/v1",
}
RUN_ID = 7


def state(robot: str, seq: int, x: float = 0.0) -> dict:
    return {"robot": robot, "run_id": RUN_ID, "seq": seq, "t": seq * 0.001, "x": [x, 0.5],
            "v": [0.0, 0.0], "d": [0.0, 0.0], "u_applied": [0.0, 0.0], "deadline_misses": 0,
            "clamps": 0, "rtt_ns": 0, "late_rtt_ns": 0, "tick_late_ns": 0}


def cmd(robot: str, seq: int, u: float = 0.0) -> dict:
    return {"robot": robot, "run_id": RUN_ID, "seq": seq, "t": seq * 0.001, "u": [u, -u]}


def write_mcap(path: Path, messages: list[tuple[str, str, dict]], robots=("arm-0",)) -> Path:
    """An MCAP file as the recorder writes one (JSON channels, jsonschema schemas, the
    `ppc.fleet` and `ppc.robots` metadata) of fleet `hand` holding `messages`, each
    (topic, schema key of SCHEMAS, JSON object), in that order, logged at their t."""
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="test_recording")
        w.add_metadata("ppc.fleet", {"name": "hand", "run_id": str(RUN_ID), "mode": "lockstep"})
        w.add_metadata("ppc.robots", {r: json.dumps({"id": r}) for r in robots})
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for n, (topic, kind, obj) in enumerate(messages):
            if kind not in schemas:
                schemas[kind] = w.register_schema(SCHEMAS[kind], "jsonschema", b"{}")
            if topic not in channels:
                channels[topic] = w.register_channel(topic, "json", schemas[kind])
            items = obj.get("states") or obj.get("cmds") or obj.get("items") or [obj]
            w.add_message(channels[topic], log_time=round(items[0]["t"] * 1e9), data=json.dumps(obj).encode(),
                          publish_time=1_700_000_000_000_000_000 + n, sequence=n)
        w.finish()
    return path


def per_robot(robot: str, ticks: list[tuple[int, float]]) -> list[tuple[str, str, dict]]:
    """The state and command of each (seq, x) tick on `robot`'s per-robot channels."""
    out = []
    for seq, x in ticks:
        out.append((f"ppc/hand/robot/{robot}/state", "state", state(robot, seq, x)))
        out.append((f"ppc/hand/robot/{robot}/cmd", "cmd", cmd(robot, seq, x)))
    return out


def test_a_state_recorded_twice_is_reported_and_warned(tmp_path):
    """A per-robot file holding arm-0's state of tick 2 twice (the second copy differs, as
    only a hand-made file would): the warning names the file and the tick, `duplicates` has
    its row, the state frame keeps both copies and the joined frame the first."""
    msgs = per_robot("arm-0", [(0, 0.0), (1, 0.1), (2, 0.2), (3, 0.3)])
    msgs.insert(6, ("ppc/hand/robot/arm-0/state", "state", state("arm-0", 2, 9.9)))
    file = write_mcap(tmp_path / "run.mcap", msgs)
    with pytest.warns(DuplicateTicksWarning) as rec:
        run = read_run(file)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert msg == f"{file}: arm-0: state seq 2 recorded 2 times (1 tick recorded more than once)"
    assert "run.mcap: arm-0: state seq 2 recorded 2 times" in msg
    assert_duplicates(run, [{"robot": "arm-0", "kind": "state", "seq": 2, "copies": 2}])
    arm = run["arm-0"]
    assert arm.state["seq"].tolist() == [0, 1, 2, 2, 3], "the state frame keeps what the file holds"
    assert arm.state["x_0"].tolist() == [0.0, 0.1, 0.2, 9.9, 0.3]
    assert arm.cmd["seq"].tolist() == [0, 1, 2, 3]
    j = arm.joined
    assert j["seq"].tolist() == [0, 1, 2, 3] and j.index.is_unique, "the joined frame: each tick once"
    assert j["x_0"].tolist() == [0.0, 0.1, 0.2, 0.3], "the first copy"
    assert j["u_0"].tolist() == [0.0, 0.1, 0.2, 0.3]
    with pytest.warns(DuplicateTicksWarning):  # read again: the same joined frame
        pd.testing.assert_frame_equal(read_run(file)["arm-0"].joined, j, check_exact=True)


def test_a_batch_repeating_a_tick_counts_per_robot_item(tmp_path):
    """Batch channels whose batches repeat ticks: whole state batches twice (both robots'
    ticks 1, 3 and 4), arm-0's tick 2 in two more batches (3 copies), arm-0's command of
    tick 1 in two command batches, and a telemetry batch naming omni-0 twice. Counted per
    robot item as split, sorted by (robot, kind, seq); the warning names the first five,
    then how many more, and the count."""
    robots = ("arm-0", "omni-0")
    sb = "ppc/hand/batch/plant-1/state"
    cb = "ppc/hand/batch/controller-2/cmd/controller-2"
    tb = "ppc/hand/batch/controller-2/telemetry"

    def states(seq: int, *rs: str) -> tuple[str, str, dict]:
        return (sb, "state_batch", {"node": "plant-1", "states": [state(r, seq) for r in rs]})

    def cmds(seq: int, *rs: str) -> tuple[str, str, dict]:
        return (cb, "cmd_batch", {"node": "controller-2", "cmds": [cmd(r, seq) for r in rs]})

    def tels(seq: int, *rs: str) -> tuple[str, str, dict]:
        items = [{"robot": r, "run_id": RUN_ID, "seq": seq, "t": seq * 0.001, "e_x": [0.0]} for r in rs]
        return (tb, "telemetry_batch", {"node": "controller-2", "items": items})

    msgs = [
        states(0, *robots), cmds(0, *robots), tels(0, "arm-0", "omni-0", "omni-0"),
        states(1, *robots), states(1, *robots), cmds(1, *robots), cmds(1, "arm-0"),
        states(2, *robots), states(2, "arm-0"), states(2, "arm-0"), cmds(2, *robots),
        states(3, *robots), states(3, *robots), states(4, *robots), states(4, *robots),
    ]
    file = write_mcap(tmp_path / "batched.mcap", msgs, robots)
    with pytest.warns(DuplicateTicksWarning) as rec:
        run = read_run(file)
    assert run.batches == len(msgs) and run.skipped == 0
    want = [("arm-0", "cmd", 1, 2), ("arm-0", "state", 1, 2), ("arm-0", "state", 2, 3),
            ("arm-0", "state", 3, 2), ("arm-0", "state", 4, 2), ("omni-0", "state", 1, 2),
            ("omni-0", "state", 3, 2), ("omni-0", "state", 4, 2), ("omni-0", "telemetry", 0, 2)]
    assert_duplicates(run, [dict(zip(DUPLICATE_FIELDS, w)) for w in want])
    assert list(run.duplicates.itertuples(index=False, name=None)) == want, "sorted by (robot, kind, seq)"
    assert [str(w.message) for w in rec] == [
        f"{file}: arm-0: cmd seq 1 recorded 2 times; arm-0: state seq 1 recorded 2 times; "
        "arm-0: state seq 2 recorded 3 times; arm-0: state seq 3 recorded 2 times; "
        "arm-0: state seq 4 recorded 2 times; and 4 more (9 ticks recorded more than once)"
    ]
    assert run["arm-0"].state["seq"].tolist() == [0, 1, 1, 2, 2, 2, 3, 3, 4, 4]
    assert run["omni-0"].state["seq"].tolist() == [0, 1, 1, 2, 3, 3, 4, 4]
    assert run["arm-0"].cmd["seq"].tolist() == [0, 1, 1, 2]
    assert run["omni-0"].telemetry["seq"].tolist() == [0, 0]
    for rid in robots:
        assert run[rid].joined["seq"].tolist() == [0, 1, 2, 3, 4]


def test_a_file_recording_each_tick_once_has_no_duplicates_and_no_warning(tmp_path):
    """Each tick once per robot and kind (the same seq on two robots, or on state and cmd, is
    no duplicate): an empty `duplicates` frame with its columns, and no warning."""
    msgs = per_robot("arm-0", [(0, 0.0), (1, 0.1)]) + per_robot("omni-0", [(0, 0.0), (1, 0.1)])
    file = write_mcap(tmp_path / "run.mcap", msgs, ("arm-0", "omni-0"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run = read_run(file)
    assert run.duplicates.empty and list(run.duplicates.columns) == DUPLICATE_FIELDS
    assert_duplicates(run, [])
    assert run["arm-0"].state["seq"].tolist() == [0, 1]
