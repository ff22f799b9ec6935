"""The plot helper and examples/analyse_run.py on a run recorded by the real fleet."""

from __future__ import annotations

import subprocess
import sys

import pytest

import fleet_runs
from conftest import REPO
from ppc_fleet.analysis import figures
from ppc_fleet.plot import plot_robot
from ppc_fleet.recording import read_run

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return fleet_runs.record(tmp_path_factory.mktemp("example"), "pyplot")


def test_plot_robot_draws_each_stage_and_axis_against_its_bounds(run_dir, tmp_path):
    run = read_run(run_dir)
    arm = plot_robot(run, "arm-0", tmp_path / "arm.svg")
    visible = [ax for ax in arm.axes if ax.get_visible()]
    assert len(visible) == 3 * 2, "e_x/ρ_x, e_v/ρ_v and u for both axes of the two-stage arm"
    assert [ax.get_title() for ax in visible[4:]] == ["u, axis 0", "u, axis 1"]
    bounds = sorted(line.get_ydata()[0] for line in visible[4].lines[1:])
    assert bounds == [-10.0, 10.0], "u against ±τ̄"
    omni = plot_robot(run, "omni-0")
    assert len([ax for ax in omni.axes if ax.get_visible()]) == 2 * 3, "no e_v row for a single-stage law"
    assert (tmp_path / "arm.svg").read_text().lstrip().startswith("<?xml")


def test_the_example_prints_the_figures_and_writes_a_png(run_dir, tmp_path):
    out = tmp_path / "omni.png"
    p = subprocess.run(
        [sys.executable, str(REPO / "python" / "examples" / "analyse_run.py"), str(run_dir / "run.mcap"),
         "--robot", "omni-0", "--out", str(out)],
        capture_output=True, text=True, timeout=fleet_runs.TIMEOUT,
    )
    assert p.returncode == 0, p.stderr
    data = out.read_bytes()
    assert data.startswith(PNG) and len(data) > 10_000
    f = figures(read_run(run_dir))["omni-0"]
    row = next(line for line in p.stdout.splitlines() if line.startswith("omni-0"))
    assert row.split()[1:4] == [str(f.ticks_seen), str(f.cmds_seen), str(f.telemetry_seen)]
    assert f"{f.worst_u_ratio:.4f}" in row and "arm-0" in p.stdout
