"""Plausibility: what a well-formed message claims, checked against what the receiver knows.

The rules of ``crates/msgs/src/plausible.rs`` (ARCHITECTURE.md, Plausibility), in its order:
range (whatever the run), the run's facts (:class:`RunFacts`), then sequence numbers per
publisher (:class:`SeqGuard`) on every topic with one producer. A receiver skips and counts
a message that fails; it does not act on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import registry
from .codec import name_str

PHASE_END = 1
MODE_HOVER = 2
STATUS_ACTIVE_SET = 5
FAILURE_NON_FINITE = 4
MAX_REF_POINTS = 128
MAX_REPORTED_TOPICS = 4

#: Below this, a seq lower than the last one is a restarted publisher (counts from 0 again).
RESTART_SEQ = 16
#: A seq more than this far ahead of the last accepted one is refused.
MAX_JUMP = 1000
#: This many increasing refused seqs in a row are believed.
RESTART_RUN = 3


@dataclass(frozen=True)
class RunFacts:
    """What every service of a run knows of it (``RunFacts`` in plausible.rs)."""

    #: Simulated time between control ticks: tick k is stamped k * tick_ns.
    tick_ns: int
    #: Simulated time between measurements.
    measurement_ns: int
    #: Running ticks are 0..ticks; the END clock carries tick ``ticks``.
    ticks: int
    #: Points in every reference window.
    window_len: int
    #: Spacing of the points of every reference window, s.
    window_dt_s: float

    @property
    def end_ns(self) -> int:
        """The stamp of the END clock."""
        return min(self.ticks * self.tick_ns, 2**64 - 1)


class Implausible(Exception):
    """Why a well-formed message is not believed."""

    def __init__(self, field: str, value: Any, rule: str) -> None:
        super().__init__(f"{field} = {value}: {rule}")
        self.field = field


def _at_most(field: str, value: int, most: int) -> None:
    if value > most:
        raise Implausible(field, value, f"more than {most}")


def _tick_stamp(run: RunFacts, tick: int, stamp_ns: int, last: int) -> None:
    if tick > last:
        raise Implausible("tick", tick, f"after tick {last}")
    expected = min(tick * run.tick_ns, 2**64 - 1)
    if stamp_ns != expected:
        raise Implausible("header.stamp_ns", stamp_ns, f"tick {tick} is at {expected} ns")


def _sample_stamp(run: RunFacts, stamp_ns: int) -> None:
    if stamp_ns > run.end_ns:
        raise Implausible("header.stamp_ns", stamp_ns, f"after the run's end at {run.end_ns} ns")
    if stamp_ns % max(run.measurement_ns, 1) != 0:
        raise Implausible(
            "header.stamp_ns",
            stamp_ns,
            f"not a multiple of the {run.measurement_ns} ns measurement period",
        )


def out_of_range(kind: str, m: Any) -> None:
    """Raises :class:`Implausible` for a field out of its type's range (whatever the run)."""
    if kind == "Clock":
        _at_most("phase", m.phase, PHASE_END)
    elif kind == "Command":
        _at_most("mode", m.mode, MODE_HOVER)
    elif kind == "ControllerDiag":
        _at_most("status", m.status, STATUS_ACTIVE_SET)
        _at_most("failure", m.failure, FAILURE_NON_FINITE)
        _at_most("failure_axis", m.failure_axis, 4)
        _at_most("solver_status", m.solver_status, 11)
    elif kind == "ReferenceWindow":
        _at_most("len", m.len, MAX_REF_POINTS)
        _at_most("shaped", m.shaped, 1)
        _at_most("fallback", m.fallback, 1)
    elif kind == "RealtimeDiag":
        _at_most("failsafe", m.failsafe, 1)
    elif kind == "Report":
        _at_most("len", m.len, MAX_REPORTED_TOPICS)
        _at_most("rejected_len", m.rejected_len, MAX_REPORTED_TOPICS)
    elif kind == "Hello":
        _at_most("go", m.go, 1)


def contradicts(kind: str, m: Any, run: RunFacts) -> None:
    """Raises :class:`Implausible` for a claim that contradicts the run."""
    stamp = int(m.header.stamp_ns)
    last_running = max(run.ticks - 1, 0)
    if kind in ("Measurement", "TrueState", "FlatState"):
        _sample_stamp(run, stamp)
    elif kind == "Clock":
        ending = m.phase == PHASE_END
        if ending and m.tick != run.ticks:
            raise Implausible("tick", m.tick, f"the END clock carries tick {run.ticks}")
        _tick_stamp(run, int(m.tick), stamp, run.ticks if ending else last_running)
    elif kind == "ReferenceWindow":
        if m.len != run.window_len:
            raise Implausible("len", m.len, f"windows of this run have {run.window_len} points")
        if m.dt_s != run.window_dt_s:
            raise Implausible("dt_s", m.dt_s, f"windows of this run are spaced {run.window_dt_s} s")
        _tick_stamp(run, int(m.tick), stamp, last_running)
    elif kind in ("Command", "ControllerDiag", "Timing", "RealtimeDiag"):
        _tick_stamp(run, int(m.tick), stamp, last_running)
    elif kind == "Report":
        who = name_str(m.service)
        spec = next((s for s in registry.publishing() if s.name == who), None)
        if spec is None:
            raise Implausible("service", who, "not a publishing service")
        for c in m.counts[: m.len]:
            topic = name_str(c.topic)
            if topic not in spec.produces:
                raise Implausible("counts.topic", topic, f"{spec.name} does not publish it")
        for r in m.rejected[: m.rejected_len]:
            topic = name_str(r.topic)
            if topic not in spec.consumes:
                raise Implausible("rejected.topic", topic, f"{spec.name} does not subscribe to it")
        _at_most("header.stamp_ns", stamp, run.end_ns)
    elif kind == "Hello":
        who = name_str(m.service)
        if registry.service_bit(who) == 0:
            raise Implausible("service", who, "not a service")


class SeqGuard:
    """Sequence numbers of one publisher go up by 1 to :data:`MAX_JUMP`; a low seq after
    higher ones is a restart; :data:`RESTART_RUN` increasing refused ones are believed."""

    def __init__(self) -> None:
        self.last: int | None = None
        self.refused: tuple[int, int] | None = None

    def admit(self, seq: int) -> None:
        """Accepts ``seq`` (and remembers it) or raises :class:`Implausible`."""
        if self.last is not None:
            nxt = seq > self.last and seq - self.last <= MAX_JUMP
            if not nxt and seq >= RESTART_SEQ:
                run = self.refused[1] + 1 if self.refused and seq > self.refused[0] else 1
                if run < RESTART_RUN:
                    self.refused = (seq, run)
                    raise Implausible("header.seq", seq, f"not within {MAX_JUMP} after {self.last}")
        self.last = seq
        self.refused = None


class Checker:
    """A receiver's checks of one topic: range, the run's facts (when known) and, on a topic
    with one producer (all but /system/report and /system/hello), the sequence numbers."""

    def __init__(self, topic: str, run: RunFacts | None) -> None:
        self.kind = registry.ALL_TOPICS[topic]
        self.run = run
        single = topic not in (registry.REPORT, registry.HELLO)
        self.seq = SeqGuard() if single else None

    def check(self, m: Any) -> None:
        """Raises :class:`Implausible` unless ``m`` is believed; a believed one advances the
        sequence, a refused one does not."""
        out_of_range(self.kind, m)
        if self.run is not None:
            contradicts(self.kind, m, self.run)
        if self.seq is not None:
            self.seq.admit(int(m.header.seq))
