#!/usr/bin/env python3
"""Analyse a recorded run: print the per-robot figures (as `coordinator analyze` computes
them) and write one robot's figure (e_x/ρ_x and e_v/ρ_v against ±1, u against ±ū).

    python examples/analyse_run.py out/demo [--robot scara-1] [--out scara-1.png]

RUN is a run.mcap, a split run's first file, or the run's folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ppc_fleet.analysis import figures, table
from ppc_fleet.plot import plot_robot
from ppc_fleet.recording import read_run


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", type=Path, help="run.mcap, a split run's first file, or the run's folder")
    p.add_argument("--robot", help="the robot to plot (default: the first)")
    p.add_argument("--out", type=Path, help="the figure to write (default: <robot>-funnels.png here)")
    a = p.parse_args(argv)
    run = read_run(a.run)
    print(f"{run.path} (fleet {run.fleet}, run {run.run_id}, {run.mode}, {len(run.files)} file(s))")
    print(table(figures(run)))
    if not run.robots:
        print("no robots recorded", file=sys.stderr)
        return 1
    robot = a.robot or next(iter(run.robots))
    if robot not in run.robots:
        print(f"no robot {robot!r} in {run.path}: {', '.join(run.robots)}", file=sys.stderr)
        return 2
    out = a.out or Path(f"{robot}-funnels.png")
    plot_robot(run, robot, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
