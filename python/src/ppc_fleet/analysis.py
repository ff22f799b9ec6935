"""The per-robot figures ``coordinator analyze --json`` computes, from a run's recorded series.

Each is computed as ``coordinator::summary::RobotTracker`` computes it, in the same order:

* states of the run's ``run_id`` in file order, a tick counted once (a state whose ``seq``
  is not above the last counted one is skipped): ``ticks_seen``, ``first_seq``,
  ``last_seq``, and ``deadline_misses``/``clamps`` of the last counted state;
* commands of the run, each tick once (the 64-tick window of ``seq_window``): ``cmds_seen``,
  ``last_cmd_seq``, ``worst_u_ratio`` = max |u_i|/ū_i, ``saturation_share`` (commands with
  some |u_i| ≥ 0.999 ū_i over the commands), ū the law's bound from the robot's config;
* ``telemetry_seen``: every telemetry message of the robot;
* over the counted ticks, from the telemetry of the same tick: ``rms_e_x`` (√(Σ e_x,i²/N),
  summed tick by tick), ``worst_ex_ratio`` = max |e_x,i|/ρ_x,i, ``worst_ev_ratio`` (0 for a
  single-stage law), ``ticks_outside_x``/``_v`` (ticks whose worst ratio is ≥ 1) and
  ``time_outside_x``/``_v`` (dt per such tick).

The Rust analysis re-evaluates e_x, ρ_x, e_v, ρ_v with a shadow copy of the law from the
state and its own evaluation of the reference; the controller's telemetry carries the same
law's output for the same state, so with telemetry on every tick (``[run] telemetry_every =
1``, the default) the figures agree. N is the number of counted ticks that have telemetry
(``ticks_with_telemetry``), which is ``ticks_seen`` then.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .recording import Run

__all__ = ["RobotFigures", "figures", "u_bar", "table"]


@dataclass
class RobotFigures:
    """One robot's figures (the fields of ``analyze --json``'s ``robots[]`` of the same name)."""

    robot: str
    ticks_seen: int = 0
    first_seq: int | None = None
    last_seq: int | None = None
    cmds_seen: int = 0
    last_cmd_seq: int | None = None
    telemetry_seen: int = 0
    ticks_with_telemetry: int = 0
    rms_e_x: list[float] = field(default_factory=list)
    worst_ex_ratio: float = 0.0
    worst_ev_ratio: float = 0.0
    worst_u_ratio: float = 0.0
    saturation_share: float = 0.0
    ticks_outside_x: int = 0
    ticks_outside_v: int = 0
    time_outside_x: float = 0.0
    time_outside_v: float = 0.0
    deadline_misses: int = 0
    clamps: int = 0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _fmax(a: float, b: float) -> float:
    """Rust's f64::max: the other operand when one is NaN."""
    if math.isnan(b):
        return a
    if math.isnan(a):
        return b
    return a if a >= b else b


def _sent_bound(bar: list[float], planar: bool) -> list[float]:
    """``Frame::sent_bound``: in a planar body frame the two linear axes reach ‖(bar_x, bar_y)‖."""
    b = [float(x) for x in bar]
    if planar:
        lin = float(np.hypot(b[0], b[1]))  # libm hypot, as Rust's f64::hypot
        b[0] = b[1] = lin
    return b


def _axes(v: Any, n: int) -> list[float]:
    """A per-axis value of a config: a list, or one number for every axis."""
    return [float(x) for x in v] if isinstance(v, list) else [float(v)] * n


def u_bar(cfg: dict[str, Any]) -> list[float]:
    """ū of a robot's resolved config, as ``controller::Law::u_bar``: τ̄ (two-stage) or v̄
    (single-stage) per axis, ‖(·_x, ·_y)‖ on the linear axes of a body-frame robot (omni,
    omni-dynamic); the PID's output limit; the MPC's v̄; for classic PPC the declared bound."""
    kind, law = cfg["kind"], cfg["law"]
    torque = kind != "omni"
    planar = kind in ("omni", "omni-dynamic")
    n = len(cfg["v_bar"])
    if law == "ppc-bounded":
        law = "single-stage" if kind == "omni" else "two-stage"
    if law == "two-stage":
        return _sent_bound(cfg["tau_bar"], kind == "omni-dynamic")
    if law == "single-stage":
        return _sent_bound(cfg["v_bar"], planar)
    if law == "ppc-classic":
        return [float(x) for x in cfg["tau_bar"]] if torque else _sent_bound(cfg["v_bar"], planar)
    if law == "pid":
        limit = (cfg.get("pid") or {}).get("u_limit")
        if limit is None:
            limit = cfg["tau_bar"] if torque else cfg["v_bar"]
        return _sent_bound(_axes(limit, n), planar)
    if law == "mpc":
        return _sent_bound(cfg["v_bar"], planar)
    raise ValueError(f"robot {cfg.get('id')}: law {law!r} unknown")


class _SeqWindow:
    """``coordinator::seq_window::SeqWindow``: ticks seen among the 64 up to the newest."""

    WINDOW = 64

    def __init__(self) -> None:
        self.newest: int | None = None
        self.seen = 0

    def insert(self, seq: int) -> bool:
        if self.newest is None:
            self.newest, self.seen = seq, 1
            return True
        if seq > self.newest:
            shift = seq - self.newest
            self.seen = (0 if shift >= self.WINDOW else (self.seen << shift) & (2**64 - 1)) | 1
            self.newest = seq
            return True
        age = self.newest - seq
        if age >= self.WINDOW:
            return True
        bit = 1 << age
        new = self.seen & bit == 0
        self.seen |= bit
        return new


def _vec(df: pd.DataFrame, name: str) -> np.ndarray:
    """The ``name_<i>`` columns of ``df`` as an (rows × axes) array (no columns: no axes)."""
    cols, i = [], 0
    while f"{name}_{i}" in df:
        cols.append(f"{name}_{i}")
        i += 1
    return df[cols].to_numpy(dtype=float) if cols else np.zeros((len(df), 0))


def _of_run(df: pd.DataFrame, run_id: int | None) -> pd.DataFrame:
    if run_id is None or df.empty or "run_id" not in df:
        return df
    return df[df["run_id"] == run_id]


def _count_states(f: RobotFigures, state: pd.DataFrame) -> list[int]:
    """Counts the ticks; returns the counted states' seqs in order."""
    seqs: list[int] = []
    if state.empty:
        return seqs
    last = None
    cols = (state[c].tolist() for c in ("seq", "deadline_misses", "clamps"))
    for seq, misses, clamps in zip(*cols):
        if last is not None and seq <= last:
            continue
        last = seq
        seqs.append(seq)
        f.deadline_misses, f.clamps = int(misses), int(clamps)
    if seqs:
        f.ticks_seen, f.first_seq, f.last_seq = len(seqs), seqs[0], seqs[-1]
    return seqs


def _count_cmds(f: RobotFigures, cmd: pd.DataFrame, ubar: list[float]) -> None:
    if cmd.empty:
        return
    window, saturated = _SeqWindow(), 0
    u = _vec(cmd, "u")
    for k, seq in enumerate(cmd["seq"].tolist()):
        if not window.insert(seq):
            continue
        f.cmds_seen += 1
        f.last_cmd_seq = seq if f.last_cmd_seq is None else max(f.last_cmd_seq, seq)
        sat = False
        for ui, b in zip(u[k].tolist(), ubar):
            r = abs(ui) / b
            f.worst_u_ratio = _fmax(f.worst_u_ratio, r)
            sat |= r >= 0.999
        saturated += sat
    f.saturation_share = saturated / max(f.cmds_seen, 1)


def _worst(e: list[float], rho: list[float]) -> float:
    w = 0.0
    for x, r in zip(e, rho):
        w = _fmax(w, abs(x) / r)
    return w


def _count_errors(f: RobotFigures, seqs: list[int], tel: pd.DataFrame, dt: float) -> None:
    n = _vec(tel, "e_x").shape[1] if not tel.empty else 0
    sum_sq = [0.0] * n
    if not tel.empty:
        first = tel.drop_duplicates("seq", keep="first")
        row = {s: i for i, s in enumerate(first["seq"].tolist())}
        ex, rx, ev, rv = (_vec(first, c).tolist() for c in ("e_x", "rho_x", "e_v", "rho_v"))
        for seq in seqs:
            i = row.get(seq)
            if i is None:
                continue
            f.ticks_with_telemetry += 1
            wx, wv = _worst(ex[i], rx[i]), _worst(ev[i], rv[i])
            for a, e in enumerate(ex[i]):
                sum_sq[a] += e * e
            f.worst_ex_ratio = _fmax(f.worst_ex_ratio, wx)
            f.worst_ev_ratio = _fmax(f.worst_ev_ratio, wv)
            if wx >= 1.0:
                f.ticks_outside_x += 1
                f.time_outside_x += dt
            if wv >= 1.0:
                f.ticks_outside_v += 1
                f.time_outside_v += dt
    div = float(max(f.ticks_with_telemetry, 1))
    f.rms_e_x = [math.sqrt(s / div) for s in sum_sq]


def robot_figures(run: Run, robot: str) -> RobotFigures:
    """The figures of ``robot`` of ``run`` (see the module docs)."""
    cfg = run.configs.get(robot)
    if cfg is None:
        raise KeyError(f"{run.path}: robot {robot!r} has no config in the ppc.robots metadata")
    data = run[robot]
    f = RobotFigures(robot=robot, telemetry_seen=len(data.telemetry))
    seqs = _count_states(f, _of_run(data.state, run.run_id))
    _count_cmds(f, _of_run(data.cmd, run.run_id), u_bar(cfg))
    _count_errors(f, seqs, _of_run(data.telemetry, run.run_id), float(cfg["run"]["dt"]))
    if not f.rms_e_x:
        f.rms_e_x = [0.0] * len(cfg["v_bar"])
    return f


def figures(run: Run) -> dict[str, RobotFigures]:
    """Every configured robot's figures, by id (as ``analyze --json``'s ``robots``)."""
    return {rid: robot_figures(run, rid) for rid in sorted(run.configs) if rid in run.robots}


def table(figs: dict[str, RobotFigures]) -> str:
    """The figures as a text table, one line per robot."""
    head = (
        f"{'robot':<12} {'ticks':>7} {'cmds':>7} {'telem':>7} {'RMS e_x':>24} {'max|e|/rx':>10} "
        f"{'max|e|/rv':>10} {'max|u|/u':>9} {'out x':>6} {'out v':>6}"
    )
    lines = [head]
    for f in figs.values():
        rms = ",".join(f"{x:.2e}" for x in f.rms_e_x)
        lines.append(
            f"{f.robot:<12} {f.ticks_seen:>7} {f.cmds_seen:>7} {f.telemetry_seen:>7} {rms:>24} "
            f"{f.worst_ex_ratio:>10.4f} {f.worst_ev_ratio:>10.4f} {f.worst_u_ratio:>9.4f} "
            f"{f.ticks_outside_x:>6} {f.ticks_outside_v:>6}"
        )
    return "\n".join(lines)
