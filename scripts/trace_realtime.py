"""Splits each real-time tick's latency by what the control path's threads were doing, from a
scheduler trace (scripts/trace_realtime makes the inputs; BENCHMARKS.md, Real time, "Where the
tail goes").

  trace_realtime.py BAG EVENTS SERVICES OFFSET_NS

BAG: the flight's MCAP (its /plant/realtime gives each tick's measurement, wall clock, and
its command's applied offset). EVENTS: `perf script --ns -F pid,tid,cpu,time,event,trace` of
sched_switch and sched_waking recorded on CLOCK_MONOTONIC. SERVICES: "pid name" lines.
OFFSET_NS: CLOCK_REALTIME - CLOCK_MONOTONIC, read just before the flight.

A tick's window runs from its measurement to its applied command. It is walked back along its
critical path: the plant's thread that applied the command was running since it was switched in;
before that it waited to run; it had been made ready by the task that woke it (the task running
where the wake-up was issued) or by its own preemption (then its own earlier run goes on the
path); and so on back to the measurement. Each stretch is counted once: running (by the service
of the thread, or the command name of another task), waiting for an idle CPU to wake (the CPU
that ran the thread had been idle right before: an idle virtual CPU halts, and waking it is the
hypervisor's), waiting behind another task (the task it was switched in for; with
`--keep-awake-us` a spinner, a plant thread, keeps a CPU from being idle), or not followed (a
wake-up issued on an idle CPU, from an interrupt, or a thread that never switched in during the
trace). A wake-up from an interrupt on a busy CPU (a timer, say) is followed into the task it
interrupted: the trace does not tell the two apart. A thread whose virtual CPU the host took
away still counts as running, and a wait behind a task that the host kept from switching
counts as such a wait: the guest cannot see that (the flight's stolen CPU time, printed beside,
sees some of it).
"""

import bisect
import re
import struct
import sys
from collections import Counter

from mcap.reader import make_reader

# The service whose thread applies each command (the walk starts there).
PLANT = "plant"
EVENT = re.compile(r"\s*(\d+)/(\d+)\s+\[(\d+)\]\s+(\d+)\.(\d+):\s+sched:(\w+):\s+(.*)")
IDLE, BEHIND, UNFOLLOWED = "waiting for an idle CPU to wake", "waiting behind another task", "not followed"


def ticks(bag):
    """(measurement on CLOCK_REALTIME, applied offset) ns of the ticks with their own command."""
    out = []
    with open(bag, "rb") as f:
        for _, _, m in make_reader(f).iter_messages(topics=["/plant/realtime"]):
            # CDR_LE header, then RealtimeDiag (schemas/RealtimeDiag.msg)
            fields = struct.unpack_from("<QQQQqqqqqIB", m.data, 4)
            wall, applied = fields[3], fields[7]
            if applied > 0:
                out.append((wall, applied))
    return out


def events(path):
    for line in open(path):
        m = EVENT.match(line)
        if m:
            ns = int(m[4]) * 1_000_000_000 + int(m[5].ljust(9, "0")[:9])
            yield ns, int(m[3]), int(m[1]), int(m[2]), m[6], dict(re.findall(r"(\w+)=(\S+)", m[7]))


class Trace:
    """Every thread's switch-ins: when, since when it was ready, and who made it ready."""

    def __init__(self, path):
        self.tgid, self.comm = {}, {}
        self.runs = {}  # tid -> [(switched in, ready since, waker tid or None if preempted, tid switched out)]
        self.ends = {}  # tid -> [when each run ended, None while it goes on]
        ready = {}  # tid -> (since, waker or None)
        for ns, _, pid, tid, kind, f in events(path):
            self.tgid[tid] = pid
            if kind == "sched_waking":
                # The newest wins: a task about to sleep can be "woken" while still on its CPU;
                # its real wake-up comes after it has slept.
                ready[int(f["pid"])] = (ns, tid)
            elif kind == "sched_switch":
                prev, nxt = int(f["prev_pid"]), int(f["next_pid"])
                self.comm[nxt] = f["next_comm"]
                if f["prev_state"].startswith("R"):  # preempted: still ready
                    ready[prev] = (ns, None)
                if self.runs.get(prev):
                    self.ends[prev][-1] = ns
                since, waker = ready.pop(nxt, (ns, None))
                self.runs.setdefault(nxt, []).append((ns, since, waker, prev))
                self.ends.setdefault(nxt, []).append(None)
        self.starts = {t: [r[0] for r in rs] for t, rs in self.runs.items()}

    def name(self, tid, names):
        """The service of a thread, or its command name."""
        return names.get(self.tgid.get(tid), self.comm.get(tid, "?").split("/")[0])

    def run_at(self, tid, t):
        """The switch-in of `tid` it was running from at `t`; None if it was not running then."""
        i = bisect.bisect_right(self.starts.get(tid, []), t) - 1
        if i < 0 or (self.ends[tid][i] or t) < t:
            return None
        return self.runs[tid][i]

    def critical_path(self, tid, t0, t, names):
        """ns per stretch kind ({process name | IDLE | BEHIND | UNFOLLOWED: ns}) back from `t` to `t0`."""
        out = Counter()
        for _ in range(500):
            run = self.run_at(tid, t)
            if run is None or t <= t0:
                break
            start, since, waker, prev = run
            out[self.name(tid, names)] += t - max(start, t0)
            if start <= t0:
                return out
            waited = start - max(since, t0)
            out[IDLE if prev == 0 else BEHIND] += waited
            if prev != 0:
                out[BEHIND + ": " + self.name(prev, names)] += waited
            if since <= t0:
                return out
            if waker is None and since == start:  # switched in with no wake-up seen
                t = start
                break
            t = since
            if waker is not None:
                tid = waker
            if waker == 0:  # woken from an interrupt on an idle CPU
                break
        out[UNFOLLOWED] += max(0, t - t0)
        return out


def pct(v, p):
    v = sorted(v)
    return v[max(0, min(len(v) - 1, -(-len(v) * p // 100) - 1))] if v else float("nan")


def main(bag, events_path, services, offset):
    names = {int(p): n for p, n in (line.split()[:2] for line in open(services) if line.strip())}
    plant = [p for p, n in names.items() if n == PLANT]
    if len(plant) != 1:
        sys.exit("trace_realtime: %d plant processes seen (one expected): %s" % (len(plant), names))
    trace = Trace(events_path)
    rows, flown = [], ticks(bag)
    for wall, applied in flown:
        t0 = wall - offset
        split = trace.critical_path(plant[0], t0, t0 + applied, names)
        if sum(split.values()) > split[UNFOLLOWED]:
            rows.append((applied, split))
    if not rows:
        sys.exit("trace_realtime: no tick of the bag falls in the trace (clocks not aligned?)")
    rows.sort(key=lambda r: r[0])
    # From the p99's nearest rank up, as `flatflow analyze`'s "slowest 1 %".
    n = len(rows)
    k = n - max(1, -(-99 * n // 100)) + 1
    slow, median = rows[-k:], rows[n // 2]
    kinds = sorted({x for _, s in rows for x in s}, key=lambda x: (x.startswith((IDLE, BEHIND, UNFOLLOWED)), x))
    print("%d of the %d ticks with their own command traced; the slowest 1 %%: %d; ms per tick, along each tick's critical path" % (n, len(flown), k))
    e2e = [a / 1e6 for _, a in flown]
    print("end to end over the flight (ms): p50 / p99 / max %.3f / %.3f / %.3f" % (pct(e2e, 50), pct(e2e, 99), max(e2e)))
    print("%-40s %12s %16s" % ("", "median tick", "slowest 1 % mean"))
    print("%-40s %12.3f %16.3f" % ("measurement -> command applied", median[0] / 1e6, sum(r[0] for r in slow) / k / 1e6))
    for x in kinds:
        slow_mean = sum(r[1][x] for r in slow) / k
        if max(median[1][x], slow_mean) < 500:  # under 0.5 µs: noise
            continue
        label = x if x.startswith((IDLE, BEHIND, UNFOLLOWED)) else "running: " + x
        label = label.replace(BEHIND + ": ", "  of which behind ")
        print("%-40s %12.3f %16.3f" % (label, median[1][x] / 1e6, slow_mean / 1e6))
    waits = {IDLE: [], BEHIND: []}
    for tid, rs in trace.runs.items():
        if trace.tgid.get(tid) in names:
            for start, since, _, prev in rs:
                if start > since:
                    waits[IDLE if prev == 0 else BEHIND].append((start - since) / 1e6)
    print("every wait to run of the services' threads (ms): count, p50 / p99 / max")
    for kind, d in waits.items():
        print("  %-34s %7d  %.3f / %.3f / %.3f" % (kind, len(d), pct(d, 50), pct(d, 99), max(d, default=float("nan"))))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
