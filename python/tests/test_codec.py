"""The Python wire codec against the golden fixtures the Rust suite pins
(protocol/tests/golden), and its refusals: wrong encodings, truncation at every byte,
trailing garbage, invalid values, oversized payloads."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import pytest

from ppc_fleet import codec
from ppc_fleet import messages as m
from ppc_fleet.errors import EncodeError, Malformed, TooLarge, WrongEncoding


def fixtures(golden_dir: Path) -> list[tuple[str, dict, bytes]]:
    out = []
    for p in sorted(golden_dir.glob("*.json")):
        out.append((p.stem, json.loads(p.read_text(encoding="utf-8")), p.with_suffix(".bin").read_bytes()))
    assert out, f"no fixtures in {golden_dir}"
    return out


def test_every_golden_fixture_decodes_to_its_json_and_re_encodes_to_its_bytes(golden_dir):
    for name, f, golden in fixtures(golden_dir):
        want = codec.from_serde(f["type"], f["message"])
        assert codec.encoding_of(want) == f["encoding"], name
        assert codec.encode(want) == golden, f"{name}: encoding the JSON's value"
        got = codec.decode(f["encoding"], golden)
        assert got == want, f"{name}: decoding the golden bytes"
        assert codec.encode(got) == golden, f"{name}: decode → encode is not bit exact"
        assert codec.decode_as(type(want), f["encoding"], golden) == want, name


def test_the_fixtures_cover_every_postcard_type_and_the_layouts_edges(golden_dir):
    all_ = fixtures(golden_dir)
    types = {f["type"] for _, f, _ in all_}
    assert types == {c.TYPE for c in m.POSTCARD_TYPES}
    msgs = [codec.from_serde(f["type"], f["message"]) for _, f, _ in all_]
    states = [s for x in msgs if isinstance(x, m.State) for s in [x]]
    assert any(s.rtt_ns == 2**64 - 1 for s in states), "u64::MAX"
    assert any(math.copysign(1, v) < 0 and v == 0 for s in states for v in s.d), "-0.0"
    assert any(0 < abs(v) < 2.2250738585072014e-308 for s in states for v in s.v), "subnormal"
    assert any(not s.robot.isascii() for s in states), "a non-ASCII string"
    assert any(isinstance(x, m.RefSample) and len(x.x) >= 128 for x in msgs), "a two-byte length"
    assert {type(x) for x in msgs} >= {m.RunStart, m.RunStop}
    assert {x.mode for x in msgs if isinstance(x, m.RunStart)} == set(m.Mode)
    tels = [x for x in msgs if isinstance(x, m.Telemetry)]
    assert {x.fault is None for x in tels} == {True, False}


def test_tap_items_carry_the_bytes_of_real_messages(golden_dir):
    tap = codec.decode(codec.encoding_of(m.Tap), (golden_dir / "tap.bin").read_bytes())
    state = codec.decode(tap.items[0].encoding, tap.items[0].bytes)
    assert isinstance(state, m.State) and state.robot == "scara-1"
    batch = codec.decode(tap.items[2].encoding, tap.items[2].bytes)
    assert [s.robot for s in batch.states] == ["omni-0", "omni-1"]


def test_nan_and_infinities_travel_bit_exact():
    """JSON cannot hold NaN, so this case is not a golden fixture: bit patterns here."""
    quiet = float("nan")
    payload_nan = struct.unpack("<d", bytes.fromhex("010000000000f8ff"))[0]  # -NaN, payload 1
    s = m.State("a", 1, 2, 0.5, [float("inf")], [-float("inf")], [quiet, payload_nan], [], 0, 0, 0, 0, 0)
    b = codec.encode(s)
    back = codec.decode_as(m.State, codec.encoding_of(m.State), b)
    assert struct.pack("<d", back.d[0]) == struct.pack("<d", quiet)
    assert struct.pack("<d", back.d[1]) == struct.pack("<d", payload_nan)
    assert back.x == [float("inf")] and back.v == [-float("inf")]
    assert codec.encode(back) == b


@pytest.mark.parametrize(
    "expected, got",
    [
        (m.State, "application/octet-stream;ppc.Cmd/v1"),  # another type
        (m.State, "application/octet-stream;ppc.State/v1"),  # another version
        (m.State, "application/json;ppc.State/v2"),  # json, not octet-stream
        (m.State, "application/octet-stream"),  # no schema
        (m.RunStart, "application/octet-stream;ppc.Run/v2"),
        (m.Event, "application/octet-stream;ppc.Event/v1"),  # octet-stream, not json
    ],
)
def test_wrong_encodings_are_refused(golden_dir, expected, got):
    payload = (golden_dir / "state.bin").read_bytes()
    with pytest.raises(WrongEncoding) as e:
        codec.decode_as(expected, got, payload)
    assert got in str(e.value) and codec.encoding_of(expected) in str(e.value)
    if "ppc.State/v2" not in got and "ppc.Cmd/v1" not in got:
        with pytest.raises(WrongEncoding):
            codec.decode(got, payload)


def test_every_truncation_and_trailing_garbage_is_refused(golden_dir):
    for name, f, golden in fixtures(golden_dir):
        for cut in range(len(golden)):
            with pytest.raises(Malformed) as e:
                codec.decode(f["encoding"], golden[:cut])
            msg = str(e.value)
            assert msg.startswith(f"ppc.{f['type']}/v") and "at byte" in msg, f"{name}[:{cut}]: {msg}"
        with pytest.raises(Malformed, match=r"1 trailing bytes"):
            codec.decode(f["encoding"], golden + b"\0")


def test_errors_name_the_field_and_offset(golden_dir):
    golden = (golden_dir / "state.bin").read_bytes()
    enc = codec.encoding_of(m.State)
    # robot "scara-1" (8 bytes), run_id (9), seq 128 (2), t (8): x's length at byte 27
    with pytest.raises(Malformed, match=r"ppc.State/v2: field x\[?.*at byte 28") as e:
        codec.decode(enc, golden[:35])
    assert e.value.field == "x" and e.value.offset == 28
    batch = (golden_dir / "state_batch.bin").read_bytes()
    with pytest.raises(Malformed, match=r"field states\[1\]\.") as e:
        codec.decode(codec.encoding_of(m.StateBatch), batch[:-3])


@pytest.mark.parametrize(
    "payload, what",
    [
        (b"\x00\x80\x80\x80\x80\x80\x80\x80\x80\x80\x02", "overflows"),  # run_id > u64::MAX
        (b"\x00" + b"\x80" * 10 + b"\x00", "longer than 10"),
        (b"\x02\xff\xfe", "invalid UTF-8"),
    ],
)
def test_invalid_varints_and_strings_are_refused(payload, what):
    with pytest.raises(Malformed, match=what):
        codec.decode(codec.encoding_of(m.Cmd), payload)


def test_invalid_bool_option_and_enum_indices_are_refused(golden_dir):
    tel = bytearray((golden_dir / "telemetry_ok.bin").read_bytes())
    # the tail is: fault None (0), ref_stale false (0), compute_ns 0 (0)
    assert tel[-3:] == b"\0\0\0"
    for i, what in [(-3, "option tag 2"), (-2, "bool byte 2")]:
        bad = bytearray(tel)
        bad[i] = 2
        with pytest.raises(Malformed, match=what):
            codec.decode(codec.encoding_of(m.Telemetry), bytes(bad))
    run = codec.encoding_of(m.RunStart)
    with pytest.raises(Malformed, match="Run variant 2"):
        codec.decode(run, b"\x02\x07")
    with pytest.raises(Malformed, match="Mode variant 2"):
        codec.decode(run, b"\x00\x07\x02\x00\x00")


def test_oversized_payloads_are_refused_before_decoding():
    huge = bytes(codec.MAX_PAYLOAD + 1)
    with pytest.raises(TooLarge, match=r"ppc.State/v2: payload of 1048577 bytes"):
        codec.decode(codec.encoding_of(m.State), huge)
    with pytest.raises(TooLarge):
        codec.decode_event(codec.encoding_of(m.Event), huge)


def test_events_decode_from_json_and_refuse_bad_fields():
    enc = "application/json;ppc.Event/v1"
    ev = {"kind": "reference-resumed", "robot": "omni-0", "axis": None, "severity": "info",
          "t_start": 0.25, "t_end": None, "value": None, "message": "streamed reference samples resumed"}
    got = codec.decode(enc, json.dumps(ev).encode())
    assert got == m.Event("reference-resumed", "omni-0", None, m.Severity.INFO, 0.25, None, None, ev["message"])
    for field, bad in [("severity", "fatal"), ("t_start", "0"), ("kind", None), ("axis", 1.5)]:
        with pytest.raises(Malformed, match=f"field {field}"):
            codec.decode(enc, json.dumps({**ev, field: bad}).encode())
    with pytest.raises(Malformed, match="not JSON"):
        codec.decode(enc, b"{")


def test_values_the_layout_cannot_carry_are_refused_when_encoding():
    for bad in [-1, 2**64, 1.0, True]:
        with pytest.raises(EncodeError, match="seq"):
            codec.encode(m.Cmd("a", 1, bad, 0.0, []))
    with pytest.raises(EncodeError, match=r"u\[1\]"):
        codec.encode(m.Cmd("a", 1, 1, 0.0, [0.0, "x"]))
    with pytest.raises(EncodeError, match="not a postcard wire message"):
        codec.encode(m.TapItem("k", "e", b""))
