"""The fleet's wire messages as dataclasses, field for field the Rust types of the
``protocol`` crate (``protocol::messages``, ``protocol::tap``, ``protocol::published``).

Each class names its schema (``TYPE``, ``VERSION``: ``ppc.<TYPE>/v<VERSION>``) and its
postcard ``LAYOUT``: the fields in wire order with their kind, which ``ppc_fleet.codec``
walks to encode and decode. Field names, order and meaning are those of docs/wire.md.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, ClassVar, Optional, Union

# Field kinds of a LAYOUT: "str", "u64", "f64", "bool", "f64s" (Vec<f64>), "strs"
# (Vec<String>), "bytes" (Vec<u8>), "opt_str" (Option<String>), "map_u64"
# (BTreeMap<String, u64>), "mode" (the Mode enum), or a message class (Vec of it).


class Mode(enum.Enum):
    """Time mode of a run (``protocol::Mode``); the value is its variant index."""

    LOCKSTEP = 0
    """Plant-sim waits for the command of tick k before it integrates: deterministic."""
    REALTIME = 1
    """Plant-sim ticks at dt on the wall clock with zero-order hold on the latest command."""

    @property
    def serde_name(self) -> str:
        """The name serde writes (kebab-case): ``lockstep``, ``realtime``."""
        return self.name.lower()


class Severity(enum.Enum):
    """Severity of an event (``protocol::Severity``)."""

    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


@dataclass
class State:
    """Plant-sim → controller, once per tick: the measured state at tick ``seq`` (t = k·dt)."""

    TYPE: ClassVar[str] = "State"
    VERSION: ClassVar[int] = 2
    robot: str
    """Robot id."""
    run_id: int
    """Run id this tick belongs to."""
    seq: int
    """Tick index k."""
    t: float
    """Run time t = k·dt (s)."""
    x: list[float]
    """Configuration x."""
    v: list[float]
    """Velocity v."""
    d: list[float]
    """Ground-truth disturbance d(t) (simulation only); may be NaN."""
    u_applied: list[float]
    """The input the actuator applied over the previous period."""
    deadline_misses: int = 0
    """Periods in which the command was not there in time (realtime), so far."""
    clamps: int = 0
    """Input components clamped by the actuator so far."""
    rtt_ns: int = 0
    """Round trip of the previous tick: state k−1 published → its command received (ns)."""
    late_rtt_ns: int = 0
    """Round trip of an older command that came late (ns), 0 if none."""
    tick_late_ns: int = 0
    """How late the plant's tick thread woke for this tick, past t0 + k·dt (ns)."""
    LAYOUT: ClassVar[tuple] = (
        ("robot", "str"), ("run_id", "u64"), ("seq", "u64"), ("t", "f64"),
        ("x", "f64s"), ("v", "f64s"), ("d", "f64s"), ("u_applied", "f64s"),
        ("deadline_misses", "u64"), ("clamps", "u64"), ("rtt_ns", "u64"),
        ("late_rtt_ns", "u64"), ("tick_late_ns", "u64"),
    )


@dataclass
class Cmd:
    """Controller → plant-sim: the command u answering state ``seq`` (within ±ū)."""

    TYPE: ClassVar[str] = "Cmd"
    VERSION: ClassVar[int] = 1
    robot: str
    """Robot id."""
    run_id: int
    """Run id."""
    seq: int
    """The state's tick index this command answers."""
    t: float
    """Run time of that state (s)."""
    u: list[float]
    """The command u (τ or body velocity)."""
    LAYOUT: ClassVar[tuple] = (
        ("robot", "str"), ("run_id", "u64"), ("seq", "u64"), ("t", "f64"), ("u", "f64s"),
    )


@dataclass
class Telemetry:
    """Controller telemetry: the law's internals for tick ``seq``."""

    TYPE: ClassVar[str] = "Telemetry"
    VERSION: ClassVar[int] = 1
    robot: str
    """Robot id."""
    run_id: int
    """Run id."""
    seq: int
    """Tick index."""
    t: float
    """Run time (s)."""
    x_ref: list[float]
    """x_ref(t)."""
    v_ref: list[float]
    """ẋ_ref(t)."""
    e_x: list[float]
    """e_x = x − x_ref."""
    rho_x: list[float]
    """ρ_x(t), the position funnel."""
    e_v: list[float]
    """e_v (empty for single-stage laws)."""
    rho_v: list[float]
    """ρ_v(t) (empty for single-stage laws)."""
    v_r: list[float]
    """v_r, the first stage's output."""
    u: list[float]
    """The command sent."""
    fault: Optional[str] = None
    """Why the command was zeroed, if it was."""
    ref_stale: bool = False
    """The streamed reference went silent and is being held."""
    compute_ns: int = 0
    """Wall time of the law step (ns)."""
    LAYOUT: ClassVar[tuple] = (
        ("robot", "str"), ("run_id", "u64"), ("seq", "u64"), ("t", "f64"),
        ("x_ref", "f64s"), ("v_ref", "f64s"), ("e_x", "f64s"), ("rho_x", "f64s"),
        ("e_v", "f64s"), ("rho_v", "f64s"), ("v_r", "f64s"), ("u", "f64s"),
        ("fault", "opt_str"), ("ref_stale", "bool"), ("compute_ns", "u64"),
    )


@dataclass
class RefSample:
    """A sample of a streamed reference, put by any client on ``ppc/<fleet>/ref/<name>``.

    The controller holds the latest sample (x_ref, ẋ_ref) until the next one; ``t`` is the
    run time the sample is for, informational (the controller does not read it).
    """

    TYPE: ClassVar[str] = "RefSample"
    VERSION: ClassVar[int] = 1
    name: str
    """Reference name."""
    seq: int
    """Sample counter."""
    t: float
    """Run time the sample is for (s)."""
    x: list[float]
    """Position x_ref."""
    v: list[float]
    """Velocity ẋ_ref."""
    LAYOUT: ClassVar[tuple] = (
        ("name", "str"), ("seq", "u64"), ("t", "f64"), ("x", "f64s"), ("v", "f64s"),
    )


@dataclass
class RunStart:
    """``Run::Start`` (variant 0) on ``ppc/<fleet>/run``: t = 0 of every robot is at wall
    time ``t0_unix_ns`` (realtime) or at once (lockstep)."""

    TYPE: ClassVar[str] = "Run"
    VERSION: ClassVar[int] = 1
    VARIANT: ClassVar[int] = 0
    run_id: int
    """Run id (unique per run of a fleet)."""
    mode: Mode
    """Time mode."""
    t0_unix_ns: int
    """Wall-clock instant of t = 0, ns since the Unix epoch."""
    ticks: int
    """Number of ticks to run."""
    LAYOUT: ClassVar[tuple] = (
        ("run_id", "u64"), ("mode", "mode"), ("t0_unix_ns", "u64"), ("ticks", "u64"),
    )


@dataclass
class RunStop:
    """``Run::Stop`` (variant 1) on ``ppc/<fleet>/run``: stop run ``run_id``."""

    TYPE: ClassVar[str] = "Run"
    VERSION: ClassVar[int] = 1
    VARIANT: ClassVar[int] = 1
    run_id: int
    """Run id."""
    LAYOUT: ClassVar[tuple] = (("run_id", "u64"),)


Run = Union[RunStart, RunStop]
"""A ``ppc.Run/v1`` message: the enum's two variants."""
RUN_VARIANTS: tuple[type, ...] = (RunStart, RunStop)


@dataclass
class StateBatch:
    """Plant-sim → controllers in batch mode: every hosted robot's state of one tick, on
    ``ppc/<fleet>/batch/<node>/state``."""

    TYPE: ClassVar[str] = "StateBatch"
    VERSION: ClassVar[int] = 2
    node: str
    """The plant node's id."""
    states: list[State] = field(default_factory=list)
    """The states, one per hosted robot."""
    LAYOUT: ClassVar[tuple] = (("node", "str"), ("states", State))


@dataclass
class CmdBatch:
    """Controller → plant node in batch mode: the commands answering one state batch."""

    TYPE: ClassVar[str] = "CmdBatch"
    VERSION: ClassVar[int] = 1
    node: str
    """The controller node's id."""
    cmds: list[Cmd] = field(default_factory=list)
    """The commands."""
    LAYOUT: ClassVar[tuple] = (("node", "str"), ("cmds", Cmd))


@dataclass
class TelemetryBatch:
    """Controller telemetry in batch mode, on ``ppc/<fleet>/batch/<node>/telemetry``."""

    TYPE: ClassVar[str] = "TelemetryBatch"
    VERSION: ClassVar[int] = 1
    node: str
    """The controller node's id."""
    items: list[Telemetry] = field(default_factory=list)
    """One entry per robot due for telemetry at this tick."""
    LAYOUT: ClassVar[tuple] = (("node", "str"), ("items", Telemetry))


@dataclass
class TapItem:
    """One copied loop message: its key, its encoding and its payload, unchanged."""

    key: str
    """The key expression it was published on."""
    encoding: str
    """Its Zenoh encoding (``application/octet-stream;ppc.State/v2``, …)."""
    bytes: bytes
    """Its payload, as published."""
    LAYOUT: ClassVar[tuple] = (("key", "str"), ("encoding", "str"), ("bytes", "bytes"))


@dataclass
class Tap:
    """Plant-sim → recorder every 5 ms on ``ppc/<fleet>/tap/<node>``: copies of the states
    it published and the commands that reached it, in order (docs/recording.md)."""

    TYPE: ClassVar[str] = "Tap"
    VERSION: ClassVar[int] = 1
    node: str
    """The plant-sim node (``plant-<pid>``)."""
    items: list[TapItem] = field(default_factory=list)
    """The copies."""
    LAYOUT: ClassVar[tuple] = (("node", "str"), ("items", TapItem))


@dataclass
class Published:
    """Node → coordinator at the end of its part of a run, on ``ppc/<fleet>/published/<node>``:
    the messages it handed to Zenoh per key."""

    TYPE: ClassVar[str] = "Published"
    VERSION: ClassVar[int] = 2
    node: str
    """The node (``plant-<pid>``, ``controller-<pid>``)."""
    run_id: int
    """The run counted."""
    robots: list[str] = field(default_factory=list)
    """The robots whose messages this node publishes."""
    keys: dict[str, int] = field(default_factory=dict)
    """Messages handed to Zenoh, per key expression (written in key order)."""
    resent: dict[str, int] = field(default_factory=dict)
    """Of those puts, how many repeated a message already put, per key expression (written
    in key order): a lockstep re-send of a state, a controller's cached answer to one."""
    LAYOUT: ClassVar[tuple] = (
        ("node", "str"), ("run_id", "u64"), ("robots", "strs"), ("keys", "map_u64"),
        ("resent", "map_u64"),
    )


@dataclass
class Event:
    """A feasibility or runtime flag, JSON ``ppc.Event/v1`` on ``ppc/<fleet>/events``."""

    TYPE: ClassVar[str] = "Event"
    VERSION: ClassVar[int] = 1
    kind: str
    """What kind of event: ``infeasible``, ``funnel-x``, ``reference-stale``, …"""
    robot: Optional[str]
    """The robot it concerns, if any."""
    axis: Optional[int]
    """The axis, if any."""
    severity: Severity
    """Severity."""
    t_start: float
    """Run time the condition started (s)."""
    t_end: Optional[float]
    """Run time it ended (s); None while it lasts."""
    value: Optional[float]
    """The worst value seen (e.g. max |e|/ρ), if it has one."""
    message: str
    """Human-readable description."""


POSTCARD_TYPES: tuple[type, ...] = (
    State, Cmd, Telemetry, RefSample, RunStart, StateBatch, CmdBatch, TelemetryBatch, Tap,
    Published,
)
"""One class per postcard schema (``Run`` by its ``RunStart`` variant)."""

Message = Union[
    State, Cmd, Telemetry, RefSample, RunStart, RunStop, StateBatch, CmdBatch,
    TelemetryBatch, Tap, Published,
]


def schema(cls: Any) -> str:
    """``ppc.<Type>/v<N>`` of a message class or instance."""
    return f"ppc.{cls.TYPE}/v{cls.VERSION}"
