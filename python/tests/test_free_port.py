"""The tests' port picker: distinct ports, free for TCP and UDP, below the ephemeral range
(as the Rust harness's), so no outgoing connection can take one before its listener."""

import socket

from conftest import FIRST_PORT, ephemeral_range, free_port


def test_ports_are_distinct_free_and_below_the_ephemeral_range():
    lo, hi = ephemeral_range()
    assert lo <= hi, (lo, hi)
    ports = [free_port() for _ in range(50)]
    assert len(set(ports)) == len(ports), ports
    for p in ports:
        if lo >= FIRST_PORT + 1000:
            assert FIRST_PORT <= p < lo, (p, lo)
        with socket.socket() as s:
            s.bind(("127.0.0.1", p))  # still free
