"""The field's figures of one robot of a recorded run: per axis i, e_x,i/ρ_x,i against ±1,
e_v,i/ρ_v,i against ±1 (two-stage laws), and u_i against ±ū_i, over run time t, with the
robot's closed event intervals shaded.

matplotlib is the ``plot`` extra (``pip install ./python[plot]``) and is imported only when
a figure is drawn; the figure is a ``matplotlib.figure.Figure`` (no pyplot, no display).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from .analysis import u_bar
from .recording import Run

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_robot"]


def _columns(df: pd.DataFrame, name: str) -> list[str]:
    cols, i = [], 0
    while f"{name}_{i}" in df:
        cols.append(f"{name}_{i}")
        i += 1
    return cols


def _rows(j: pd.DataFrame, ubar: list[float]) -> list[tuple[str, list[np.ndarray], list[float]]]:
    """(label, per-axis series, per-axis bound) of each row of panels."""
    rows = []
    for e, rho, label in (("e_x", "rho_x", "e_x/ρ_x"), ("e_v", "rho_v", "e_v/ρ_v")):
        ec, rc = _columns(j, e), _columns(j, rho)
        if ec and len(ec) == len(rc):
            ratios = [j[a].to_numpy(float) / j[b].to_numpy(float) for a, b in zip(ec, rc)]
            rows.append((label, ratios, [1.0] * len(ec)))
    uc = _columns(j, "u")
    if uc:
        rows.append(("u", [j[c].to_numpy(float) for c in uc], ubar[: len(uc)]))
    return rows


def _shade(ax, events: pd.DataFrame, robot: str) -> None:
    if events.empty or "robot" not in events or "t_end" not in events:
        return
    mine = events[(events["robot"] == robot) & events["t_end"].notna()]
    for t0, t1 in zip(mine["t_start"], mine["t_end"]):
        ax.axvspan(float(t0), float(t1), color="tab:red", alpha=0.15, lw=0)


def plot_robot(run: Run, robot: str, out: Path | str | None = None) -> "Figure":
    """Draws ``robot``'s figure (see the module docs) from ``run[robot].joined``; saves it
    to ``out`` (format from the suffix, e.g. ``.png``, ``.svg``) when given. Raises
    ``ImportError`` naming the extra when matplotlib is missing, ``ValueError`` when the
    robot has no recorded ticks."""
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("ppc_fleet.plot needs matplotlib: pip install './python[plot]'") from e
    j = run[robot].joined
    if j.empty:
        raise ValueError(f"{run.path}: robot {robot} has no recorded ticks to plot")
    rows = _rows(j, u_bar(run.configs[robot]) if robot in run.configs else [])
    n = max(len(series) for _, series, _ in rows)
    fig = Figure(figsize=(3.2 * n, 2.2 * len(rows) + 0.6), layout="constrained")
    axes = fig.subplots(len(rows), n, squeeze=False, sharex=True)
    t = j.index.to_numpy(float)
    for r, (label, series, bounds) in enumerate(rows):
        for i in range(n):
            ax = axes[r][i]
            if i >= len(series):
                ax.set_visible(False)
                continue
            ax.plot(t, series[i], lw=1.0, color="tab:blue")
            if i < len(bounds):
                for s in (1, -1):
                    ax.axhline(s * bounds[i], color="k", ls="--", lw=0.8)
            _shade(ax, run.events, robot)
            ax.set_title(f"{label}, axis {i}", fontsize=9)
            if r == len(rows) - 1:
                ax.set_xlabel("t (s)")
    fig.suptitle(f"{run.fleet} / {robot} (run {run.run_id})", fontsize=10)
    if out is not None:
        fig.savefig(out, dpi=100)
    return fig
