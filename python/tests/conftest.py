"""Shared fixtures: where the repository and its built binaries are, and free ports."""

import itertools
import os
import socket
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def bin_dir() -> Path:
    """The Rust binaries the tests drive: $PPC_BIN_DIR, else the workspace's debug build."""
    return Path(os.environ.get("PPC_BIN_DIR", REPO / "target" / "debug"))


def binary(name: str) -> Path:
    path = bin_dir() / name
    if not path.exists():
        pytest.fail(f"{path} is missing: run `cargo build --workspace --bins` first")
    return path


# The lowest port `free_port` hands out (as the Rust side's `node_runtime::ports`).
FIRST_PORT = 12_000


def ephemeral_range() -> tuple[int, int]:
    """The kernel's ephemeral port range (Linux's ip_local_port_range; IANA's elsewhere)."""
    try:
        lo, hi = Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[:2]
        return int(lo), int(hi)
    except (OSError, ValueError):
        return 49_152, 65_535


def _is_free(port: int) -> bool:
    """Whether 127.0.0.1:port can be bound now for TCP and UDP (QUIC listens on UDP)."""
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


_ports = itertools.count(
    (os.getpid() * 7919) ^ (time.time_ns() % 1_000_000_000)
)  # one start per process, then walking on from it


def free_port() -> int:
    """A port free on 127.0.0.1 now for TCP and UDP, picked below the kernel's ephemeral
    range as the Rust harness does (`node_runtime::ports::free_local_port`): a port from
    bind(0) lies in the range outgoing connections take their local ports from, so another
    process's `connect` could take it before the listener binds it. The start differs per
    process and calls walk on from it, so a test run never gets a port twice; where the
    ephemeral range leaves too little room below it, the OS picks."""
    eph_lo, _ = ephemeral_range()
    if eph_lo < FIRST_PORT + 1000:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]
    span = eph_lo - FIRST_PORT
    for _ in range(span):
        port = FIRST_PORT + next(_ports) % span
        if _is_free(port):
            return port
    raise OSError(f"no free port in {FIRST_PORT}..{eph_lo}")


@pytest.fixture
def repo() -> Path:
    return REPO


@pytest.fixture
def golden_dir() -> Path:
    return REPO / "protocol" / "tests" / "golden"
