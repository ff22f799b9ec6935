"""Recording short lockstep runs with the real coordinator, and the Rust side's views of
them (`coordinator export`, `coordinator analyze --json`), for the recording tests."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from conftest import bin_dir, binary, free_port

TIMEOUT = 180  # s: generous, the suite runs on a loaded 2-core machine

ROBOTS = """
[references.circle]
type = "circle"
center = [1.2, 0.0]
radius = 0.3
omega = 0.5

[references.ring]
type = "circle"
center = [0.0, 0.0]
radius = 0.5
omega = 0.1

[[robots]]
id = "arm-0"
kind = "scara2"
transform = "tanh"
phase = 0.7
reference = "circle"
funnel_x = { p = 0.2, q = 0.02, mu = 0.1 }
funnel_v = { p = 2.0, q = 0.02, mu = 0.1 }
v_bar = 6.0
tau_bar = 10.0
bounds = { m_lower = 1.5, m_i = 1.6, v_m = 5.0, d_bar = 2.0, a_r = 6.0 }
disturbance = { type = "sinusoid", amplitude = [2.0], omega = [1.0] }

[[robots]]
id = "omni-0"
kind = "omni"
transform = "zero-gauss"
reference = "ring"
phase = 1.3
funnel_x = { p = 0.1, q = 0.01, mu = 0.1 }
v_bar = [0.07, 0.07, 0.1]
bounds = { d_bar = 0.005 }
disturbance = { type = "noise", bound = [0.004], seed = 3, hold = 0.01 }
"""


def manifest(name: str, batch: bool) -> str:
    """An arm (two-stage law; its tanh transform exceeds the declared ā_r in the first
    ticks, so the run has events) and a mobile robot (single-stage, body frame), each law in
    a controller process; `[run] batch` when asked."""
    run = f'[run]\nname = "{name}"\nduration = 1.0\ndt = 0.001\nmode = "lockstep"\ncontroller = "separate"\n'
    if batch:
        run += "batch = true\n"
    return run + ROBOTS


def coordinator(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """Runs `coordinator ARGS` to its end, failing with its output if it fails."""
    p = subprocess.run(
        [str(binary("coordinator")), *args], cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT
    )
    if p.returncode != 0:
        raise AssertionError(f"coordinator {' '.join(args)}: exit {p.returncode}\n{p.stdout}\n{p.stderr}")
    return p


def record(tmp: Path, name: str, batch: bool = False, *extra: str) -> Path:
    """Records a 1 s lockstep run of `manifest(name, batch)` into `tmp/name`; its folder."""
    tmp.mkdir(parents=True, exist_ok=True)
    m = tmp / f"{name}.toml"
    m.write_text(manifest(name, batch))
    out = tmp / name
    coordinator(
        "run", str(m), "--time-mode", "lockstep", "--duration", "1", "--out", str(out),
        "--bin-dir", str(bin_dir()), "-l", f"tcp/127.0.0.1:{free_port()}",
        "--no-multicast-scouting", "--no-plots", "--verdict", "report", *extra, cwd=tmp,
    )
    return out


def export(run: Path, out: Path) -> tuple[Path, str]:
    """`coordinator export RUN --out OUT`: the folder and the counts line it printed."""
    p = coordinator("export", str(run), "--out", str(out), cwd=out.parent)
    return out, p.stdout


def analyze(file: Path) -> dict:
    """`coordinator analyze --json FILE`, parsed."""
    return json.loads(coordinator("analyze", "--json", str(file), cwd=file.parent).stdout)


def jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]
