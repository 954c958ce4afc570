"""Renders the fault drills' JSON lines (scripts/fault_drills) into docs/faults.md."""
import json
import platform
import subprocess
import sys
from collections import defaultdict

lines = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
command = sys.argv[2]
runs = defaultdict(list)
for l in lines:
    runs[l["drill"]].append(l["figures"])

rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
print(f"""# Fault drills

Produced by `{command}` (commit {rev}, {platform.machine()}, 2 cores): the drills of
`tests/docker/drills.rs`, each on compose.yaml's default flight in real time
(`FLATFLOW_REALTIME=true`: FMPC on test trajectory 1, 176 ticks of 100 ms, plant failsafe
after `--max-command-age` 3 ticks without a fresh command), with real containers and the
docker commands a user would type. The same drills run in the README's test command, which
asserts their bounds (in ticks and messages) on every submission.

How the figures are measured: the plant logs the Unix time of tick 0; the test notes the
Unix time of each docker command, so a fault and its repair land on a (fractional) tick.
From the plant's own account of its failsafe gaps (its log; the bag's `/plant/realtime`
records, one per tick, must agree where they reached the logger): *ticks fault to failsafe*
is the first failsafe tick minus the fault's tick; *failsafe ticks* the length of the one contiguous
failsafe gap; *repair to control* the time from the repair command to the first tick after
the gap (normal control). *Messages lost* are what the publishers' end-of-run reports
counted and the bag does not hold. Bounds asserted by the tests: failsafe within 3 + 1
ticks of the fault (one more for the router restart, whose fault is noted when the command is
issued: the router stops up to a tick later), normal control within 30 ticks (3 s) of the repair and to the end of the
flight, the plant's container exits 0; for the logger kill, the cut bag opens with
`flatflow` (`Bag::open`, `flatflow analyze`) and with the reference Python MCAP library
(`scripts/mcap_count.py`, record by record up to the cut, as `mcap recover` keeps), both read
the same messages, and the loss is at most one flush interval (the bag writer flushes every
2 s of log time: 20 ticks) plus three ticks of messages.

Each cell: the value of every run, in order. For the logger kill, *messages lost estimate*
is the pipeline's per-tick message rate (from the bag) times the ticks between the last
flushed message and the kill; the bag's messages include the logger's derived `/tf` and
`/viz` channels, which *messages recorded* (pipeline topics only) leaves out. When the
router restarts, the plant's messages published during the outage are lost (zenoh keeps no
history) and the logger exits 1 naming them, as it should: the bag is complete and says
what it misses.
""")


def cell(rows, key):
    return ", ".join(str(r.get(key, "-")) for r in rows)


gap_keys = [
    ("fault_tick", "fault at tick"),
    ("ticks_fault_to_failsafe", "ticks fault to failsafe"),
    ("failsafe_ticks", "failsafe ticks"),
    ("repair_to_control_s", "repair to control, s"),
    ("messages_lost", "messages lost"),
    ("logger_exit", "logger exit status"),
]
for drill, rows in runs.items():
    print(f"## {drill}\n")
    print(f"{len(rows)} runs.\n")
    print("| figure | runs |\n|---|---|")
    keys = [k for k in rows[0].keys() if k not in ("ticks", "lost_per_topic")]
    names = dict(gap_keys)
    for k in keys:
        print(f"| {names.get(k, k.replace('_', ' '))} | {cell(rows, k)} |")
    lost = [r.get("lost_per_topic") for r in rows if r.get("lost_per_topic")]
    if lost:
        print(f"\nLost per topic (first run with a loss): {', '.join(lost[0])}.")
    print()
