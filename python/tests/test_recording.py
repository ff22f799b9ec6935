"""read_run against what the Rust reader reads (`coordinator export`) of runs recorded by the
real fleet: a per-robot run, a batched run, a split run and a truncated copy; and the
per-robot figures against `coordinator analyze --json`."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pandas as pd
import pytest
from mcap.reader import make_reader

import fleet_runs
from ppc_fleet.analysis import figures
from ppc_fleet.recording import CHANNELS, RecordingError, TruncatedRecordingWarning, read_run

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
    events and the metadata records."""
    exported = sorted(p.name for p in out.iterdir() if p.is_dir() and p.name != "refs")
    assert sorted(run.robots) == exported
    for rid in exported:
        for ch in CHANNELS:
            lines = fleet_runs.jsonl(out / rid / f"{ch}.jsonl")
            assert_frame_holds(getattr(run.robots[rid], ch), lines, f"{rid} {ch}")
    assert_frame_holds(run.events, fleet_runs.jsonl(out / "events.jsonl"), "events")
    assert run.run_markers == fleet_runs.jsonl(out / "run.jsonl")
    meta = __import__("json").loads((out / "metadata.json").read_text())
    assert run.metadata == meta
    assert run.fleet == meta["ppc.fleet"]["name"]
    assert run.run_id == int(meta["ppc.fleet"]["run_id"])
    assert run.mode == "lockstep" and run.manifest == meta["ppc.fleet"]["manifest"]
    assert set(run.configs) == set(meta["ppc.robots"]) == {"arm-0", "omni-0"}
    assert run.configs["arm-0"]["tau_bar"] == [10.0, 10.0]
    assert [f["robot"] for f in run.feasibility] == ["arm-0", "omni-0"]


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
