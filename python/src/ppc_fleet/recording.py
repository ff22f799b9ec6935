"""``read_run(path)``: a recorded run (``coordinator run --out DIR``) as pandas DataFrames.

What it reads is what the Rust reader reads (``coordinator export`` writes the same out):

* the run's files: ``run.mcap`` (or the folder holding it) and its split files
  ``run.1.mcap``, ``run.2.mcap``, … after it, as one run; a file cut short (a killed
  recorder) up to where it was cut — every record that came out whole, a torn last chunk's
  too, as the Rust reader's streaming decompression does — with a
  ``TruncatedRecordingWarning`` naming the file;
* the fleet's JSON channels only: ``ppc/<fleet>/robot/<id>/{state,cmd,telemetry}``,
  ``…/events``, ``…/run``, ``…/ref/<name>``; the batch channels
  (``…/batch/<node>/state``, ``…/batch/<node>/cmd/<controller>``,
  ``…/batch/<controller>/telemetry``) split into the per-robot messages; the 3D view's
  protobuf channels (``…/viz/…``) and anything else skipped (counted in ``Run.skipped``);
* a tick recorded more than once (the recorder records each (robot, kind, seq) once; an
  older or hand-made file may hold one twice, a lockstep re-send of a state recorded again):
  the per-channel frames keep every message as the file holds it, the joined frame takes
  each tick once (its first copy), and ``Run.duplicates`` lists the repeated ticks (a batch
  element counted per robot, as split), with a ``DuplicateTicksWarning`` naming the file
  and the first few (``coordinator export`` writes the same list, ``duplicates.json``).

Columns: one per scalar field (``seq``, ``t``, ``deadline_misses``, …) and one per axis of a
vector field, ``<field>_<axis>`` from 0 (``x_0``, ``x_1``, ``rho_x_1``, ``u_applied_2``); an
empty vector (``e_v`` of a single-stage law) has none. A JSON ``null`` in a vector (the
recorder writes NaN as ``null``) is NaN. Every channel frame also has ``log_time`` (run time,
ns) and ``publish_time`` (receipt, Unix ns) from the MCAP message.
"""

from __future__ import annotations

import json
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .mcapread import RawFile, RawMessage, RecordingError, read_file

__all__ = [
    "Run",
    "RobotData",
    "RecordingError",
    "TruncatedRecordingWarning",
    "DuplicateTicksWarning",
    "read_run",
    "run_files",
]

CHANNELS = ("state", "cmd", "telemetry")
# batch schema → (per-robot leaf, the JSON field holding the elements); the Rust reader
# splits exactly these (coordinator::record::schema::Kind::batch_of)
BATCHES = {
    "ppc.StateBatch/v2": ("state", "states"),
    "ppc.CmdBatch/v1": ("cmd", "cmds"),
    "ppc.TelemetryBatch/v1": ("telemetry", "items"),
}
_CHUNK = re.compile(r"[A-Za-z0-9_-]{1,64}")
_TIMES = ("log_time", "publish_time")
DUPLICATE_COLUMNS = ("robot", "kind", "seq", "copies")
_WARN_FIRST = 5  # duplicates a DuplicateTicksWarning names (as the Rust summary line)


class TruncatedRecordingWarning(UserWarning):
    """A file of the run ended early and was read up to its last complete record."""


class DuplicateTicksWarning(UserWarning):
    """The run holds a (robot, kind, seq) more than once (``Run.duplicates`` lists them)."""


@dataclass
class RobotData:
    """One robot's recorded channels, each in file order with a RangeIndex (every message the
    file holds, a tick it holds twice twice: see ``Run.duplicates``), and ``joined``: state,
    command and telemetry of this run joined on ``seq`` (each tick once: its first message
    per channel, in file order), indexed by the state's run time ``t``; the command's u is
    ``u_<i>`` (the telemetry's copy of it is left out)."""

    robot: str
    state: pd.DataFrame
    cmd: pd.DataFrame
    telemetry: pd.DataFrame
    joined: pd.DataFrame


@dataclass
class Run:
    """A recorded run.

    ``configs``: every robot's resolved ``RobotConfig`` (the ``ppc.robots`` metadata, JSON
    parsed: ``run.dt``, ``tau_bar`` τ̄, ``v_bar`` v̄, ``funnel_x`` ρ_x parameters, …);
    ``feasibility``: the report (``ppc.feasibility``); ``metadata``: every record as written.
    ``duplicates``: the ticks the run holds more than once, one row per (``robot``, ``kind``
    — ``state``, ``cmd`` or ``telemetry`` —, ``seq``) with its ``copies`` (≥ 2), sorted by
    (robot, kind, seq); empty, with those columns, when every tick is recorded once.
    """

    path: Path
    files: list[Path]
    fleet: str
    run_id: int | None
    mode: str | None
    manifest: str | None
    configs: dict[str, dict[str, Any]]
    feasibility: Any
    urdf: dict[str, str]
    metadata: dict[str, dict[str, str]]
    robots: dict[str, RobotData]
    events: pd.DataFrame
    references: dict[str, pd.DataFrame]
    run_markers: list[dict[str, Any]]
    batches: int = 0
    skipped: int = 0
    truncated: str | None = None
    robot_ids: list[str] = field(default_factory=list)
    duplicates: pd.DataFrame = field(default_factory=lambda: duplicates_frame([]))

    def __getitem__(self, robot: str) -> RobotData:
        try:
            return self.robots[robot]
        except KeyError:
            raise KeyError(f"{self.path}: no robot {robot!r} (robots: {', '.join(self.robots)})") from None


def run_files(path: Path | str) -> list[Path]:
    """``path`` (a folder: its ``run.mcap``), then ``stem.1.ext``, ``stem.2.ext``, … while
    they exist beside it (as ``coordinator::replay::timeline::run_files``)."""
    p = Path(path)
    if p.is_dir() and (p / "run.mcap").exists():
        p = p / "run.mcap"
    files = [p]
    if not p.suffix or not p.stem:
        return files
    n = 1
    while (nxt := p.with_name(f"{p.stem}.{n}{p.suffix}")).exists():
        files.append(nxt)
        n += 1
    return files


def read_run(path: Path | str) -> Run:
    """Reads the run at ``path`` (``run.mcap``, a split run's first file, or the run's
    folder); see the module docs. Raises ``FileNotFoundError`` or ``RecordingError`` naming
    the file for a missing, non-MCAP or unreadable recording."""
    files = run_files(path)
    raws = [read_file(f) for f in files]
    for r in raws:
        if r.truncated is not None:
            warnings.warn(
                f"{r.path}: read up to where it was cut, its last complete record ({r.truncated}); "
                "`coordinator recover` makes it whole",
                TruncatedRecordingWarning,
                stacklevel=2,
            )
    meta = raws[0].metadata
    messages = [m for r in raws for m in r.messages]
    fleet = _fleet(meta, messages)
    if fleet is None:
        raise RecordingError(f"{files[0]}: no fleet name (no ppc.fleet metadata, no ppc/<fleet>/… channel)")
    sorted_ = _sort(files[0], fleet, messages, meta)
    run = _assemble(files, raws, meta, fleet, sorted_)
    if not run.duplicates.empty:
        warnings.warn(_duplicates_message(files[0], run.duplicates), DuplicateTicksWarning, stacklevel=2)
    return run


def _fleet(meta: dict[str, dict[str, str]], messages: list[RawMessage]) -> str | None:
    """The ``ppc.fleet`` metadata's name, else the fleet of the first ``ppc/<fleet>/…`` topic."""
    name = meta.get("ppc.fleet", {}).get("name")
    if name is not None:
        return name
    for m in messages:
        if m.topic.startswith("ppc/"):
            return m.topic.split("/")[1]
    return None


@dataclass
class _Sorted:
    """The run's JSON messages by destination: (robot, channel), events, run, ref name."""

    robot: dict[tuple[str, str], list[tuple[dict[str, Any], RawMessage]]] = field(default_factory=dict)
    events: list[tuple[dict[str, Any], RawMessage]] = field(default_factory=list)
    run: list[tuple[dict[str, Any], RawMessage]] = field(default_factory=list)
    refs: dict[str, list[tuple[dict[str, Any], RawMessage]]] = field(default_factory=dict)
    batches: int = 0
    skipped: int = 0


def _split_batch(m: RawMessage, leaf: str, items_field: str) -> list[RawMessage]:
    """The per-robot messages of batch ``m`` (elements without a robot id skipped), each on
    ``ppc/<fleet>/robot/<id>/<leaf>`` with the log time of its own t, as the Rust reader."""
    fleet = m.topic.split("/")[1] if m.topic.startswith("ppc/") else ""
    try:
        batch = json.loads(m.data)
    except ValueError:
        return []
    items = batch.get(items_field) if isinstance(batch, dict) else None
    if not isinstance(items, list):
        return []
    out = []
    for item in items:
        robot = item.get("robot") if isinstance(item, dict) else None
        if not isinstance(robot, str):
            continue
        out.append(
            RawMessage(
                topic=f"ppc/{fleet}/robot/{robot}/{leaf}",
                schema_name="",
                message_encoding="json",
                log_time=_log_time(item.get("t"), m.log_time),
                publish_time=m.publish_time,
                data=json.dumps(item).encode(),
            )
        )
    return out


def _log_time(t: Any, fallback: int) -> int:
    """round(t·1e9) for a finite t ≥ 0 (half away from zero, as Rust's f64::round), else
    ``fallback``."""
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
        return fallback
    x = float(t) * 1e9
    r = math.floor(x)
    return int(r + 1 if x - r >= 0.5 else r)


def _sort(path: Path, fleet: str, messages: list[RawMessage], meta: dict[str, dict[str, str]]) -> _Sorted:
    s = _Sorted()
    for rid in meta.get("ppc.robots", {}):
        if _CHUNK.fullmatch(rid):
            for ch in CHANNELS:
                s.robot.setdefault((rid, ch), [])
    prefix = f"ppc/{fleet}/"
    for m in messages:
        batch = BATCHES.get(m.schema_name)
        if batch is not None:
            s.batches += 1
            parts = _split_batch(m, *batch)
        else:
            parts = [m]
        for p in parts:
            if not _place(s, prefix, p):
                s.skipped += 1
    return s


def _place(s: _Sorted, prefix: str, m: RawMessage) -> bool:
    """Files ``m`` under its destination; ``False`` when it has none (not JSON, not a fleet
    key, not one JSON object)."""
    if m.message_encoding != "json" or not m.topic.startswith(prefix):
        return False
    chunks = m.topic[len(prefix) :].split("/")
    try:
        obj = json.loads(m.data)
    except ValueError:
        return False
    if not isinstance(obj, dict):
        return False
    entry = (obj, m)
    if len(chunks) == 3 and chunks[0] == "robot" and chunks[2] in CHANNELS and _CHUNK.fullmatch(chunks[1]):
        for ch in CHANNELS:
            s.robot.setdefault((chunks[1], ch), [])
        s.robot[(chunks[1], chunks[2])].append(entry)
    elif chunks == ["events"]:
        s.events.append(entry)
    elif chunks == ["run"]:
        s.run.append(entry)
    elif len(chunks) == 2 and chunks[0] == "ref" and _CHUNK.fullmatch(chunks[1]):
        s.refs.setdefault(chunks[1], []).append(entry)
    else:
        return False
    return True


def _seq(obj: dict[str, Any]) -> int | None:
    """The message's ``seq``: an integer of u64, else ``None`` (not a tick, as the Rust
    reader)."""
    seq = obj.get("seq")
    if isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq < 1 << 64:
        return None
    return seq


def duplicates_frame(rows: list[tuple[str, str, int, int]]) -> pd.DataFrame:
    """The ``Run.duplicates`` frame of (robot, kind, seq, copies) ``rows``, sorted."""
    rows = sorted(rows)
    return pd.DataFrame(
        {
            "robot": pd.Series([r[0] for r in rows], dtype=object),
            "kind": pd.Series([r[1] for r in rows], dtype=object),
            "seq": pd.Series([r[2] for r in rows], dtype="uint64"),
            "copies": pd.Series([r[3] for r in rows], dtype="int64"),
        },
        columns=list(DUPLICATE_COLUMNS),
    )


def _duplicates(s: _Sorted) -> pd.DataFrame:
    """Every (robot, kind, seq) the sorted messages hold more than once, with its count (a
    batch element counted as its robot's message, as split)."""
    rows = []
    for (rid, ch), entries in s.robot.items():
        counts: dict[int, int] = {}
        for obj, _ in entries:
            seq = _seq(obj)
            if seq is not None:
                counts[seq] = counts.get(seq, 0) + 1
        rows += [(rid, ch, seq, n) for seq, n in counts.items() if n > 1]
    return duplicates_frame(rows)


def _duplicates_message(path: Path, dups: pd.DataFrame) -> str:
    """``<path>: <robot> <kind> seq <seq> recorded <n> times; …; and <m> more (<k> ticks
    recorded more than once)``, naming the first few."""
    parts = [
        f"{r.robot}: {r.kind} seq {r.seq} recorded {r.copies} times"
        for r in dups.head(_WARN_FIRST).itertuples(index=False)
    ]
    k = len(dups)
    if k > _WARN_FIRST:
        parts.append(f"and {k - _WARN_FIRST} more")
    return f"{path}: {'; '.join(parts)} ({k} tick{'s' if k != 1 else ''} recorded more than once)"


def frame(rows: list[tuple[dict[str, Any], RawMessage]], where: str = "") -> pd.DataFrame:
    """The DataFrame of JSON messages ``rows`` in order: a column per scalar field, one per
    axis of a vector field (``<field>_<i>``; ``null`` → NaN), and the MCAP ``log_time``
    and ``publish_time``. ``where`` names the file and channel in errors."""
    fields: dict[str, None] = {}
    for obj, _ in rows:
        fields.update(dict.fromkeys(obj))
    cols: dict[str, Any] = {}
    n = len(rows)
    for f in fields:
        vals = [obj.get(f) for obj, _ in rows]
        if not any(isinstance(v, list) for v in vals):
            cols[f] = vals
            continue
        width = max((len(v) for v in vals if isinstance(v, list)), default=0)
        arr = np.full((n, width), np.nan)
        try:
            for i, v in enumerate(vals):
                if isinstance(v, list):
                    arr[i, : len(v)] = [math.nan if x is None else x for x in v]
        except (TypeError, ValueError) as e:
            raise RecordingError(f"{where}: field {f!r}, message {i}: not a vector of numbers ({e})") from None
        for j in range(width):
            cols[f"{f}_{j}"] = arr[:, j]
    cols["log_time"] = np.array([m.log_time for _, m in rows], dtype=np.uint64)
    cols["publish_time"] = np.array([m.publish_time for _, m in rows], dtype=np.uint64)
    return pd.DataFrame(cols)


def joined(state: pd.DataFrame, cmd: pd.DataFrame, tel: pd.DataFrame, run_id: int | None) -> pd.DataFrame:
    """State, command and telemetry of run ``run_id`` (all, when unknown) joined on ``seq``:
    each tick's first message per channel, ticks in order, indexed by the state's ``t``."""

    def ticks(df: pd.DataFrame, keep: list[str] | None, drop: set[str]) -> pd.DataFrame:
        if df.empty or "seq" not in df:
            return pd.DataFrame({"seq": pd.Series([], dtype="uint64")})
        if run_id is not None and "run_id" in df:
            df = df[df["run_id"] == run_id]
        df = df.drop_duplicates("seq", keep="first")
        cols = [c for c in df.columns if (keep is None or c in keep or c == "seq") and c not in drop]
        return df[cols]

    base = {"robot", "run_id", *_TIMES}
    s = ticks(state, None, base)
    u = [c for c in cmd.columns if re.fullmatch(r"u_\d+", c)]
    c = ticks(cmd, u, base | {"t"})
    tel_keep = [x for x in tel.columns if x not in base | {"t", "seq"} and not re.fullmatch(r"u_\d+", x)]
    tm = ticks(tel, tel_keep, base | {"t"})
    out = s.merge(c, on="seq", how="left").merge(tm, on="seq", how="left")
    out = out.sort_values("seq", kind="stable")
    if "t" in out:
        out = out.set_index("t")
    return out


def _assemble(
    files: list[Path], raws: list[RawFile], meta: dict[str, dict[str, str]], fleet: str, s: _Sorted
) -> Run:
    """The ``Run`` of the sorted messages ``s`` and the first file's metadata ``meta``."""
    fm = meta.get("ppc.fleet", {})
    run_id = int(fm["run_id"]) if fm.get("run_id", "").isdigit() else None
    configs = {}
    for rid, text in meta.get("ppc.robots", {}).items():
        try:
            configs[rid] = json.loads(text)
        except ValueError as e:
            raise RecordingError(f"{files[0]}: ppc.robots: robot {rid}: config is not JSON ({e})") from None
    feas = meta.get("ppc.feasibility", {}).get("json")
    try:
        feasibility = json.loads(feas) if feas is not None else None
    except ValueError as e:
        raise RecordingError(f"{files[0]}: ppc.feasibility: not JSON ({e})") from None
    robots = {}
    for rid in sorted({r for r, _ in s.robot}):
        fr = {ch: frame(s.robot[(rid, ch)], f"{files[0]}: robot {rid} {ch}") for ch in CHANNELS}
        j = joined(fr["state"], fr["cmd"], fr["telemetry"], run_id)
        robots[rid] = RobotData(rid, fr["state"], fr["cmd"], fr["telemetry"], j)
    trunc = next((f"{r.path}: {r.truncated}" for r in raws if r.truncated is not None), None)
    return Run(
        path=files[0],
        files=files,
        fleet=fleet,
        run_id=run_id,
        mode=fm.get("mode"),
        manifest=fm.get("manifest"),
        configs=configs,
        feasibility=feasibility,
        urdf=dict(meta.get("ppc.urdf", {})),
        metadata=meta,
        robots=robots,
        events=frame(s.events, f"{files[0]}: events"),
        references={n: frame(r, f"{files[0]}: ref {n}") for n, r in s.refs.items()},
        run_markers=[obj for obj, _ in s.run],
        batches=s.batches,
        skipped=s.skipped,
        truncated=trunc,
        robot_ids=list(robots),
        duplicates=_duplicates(s),
    )
