#!/usr/bin/env python3
"""Prints every flatflow message of a namespace, decoded: subscribes to
``flatflow/<namespace>/**`` over zenoh and prints one line per message (``--json``: one JSON
object ``{"topic", "message"}`` per line, like ``flatflow topic echo --json``).

    python topic_printer.py --connect tcp/127.0.0.1:7447 --namespace NS --count 20

It only listens (no hello, no report, no liveliness token). A message that does not decode
(wrong header or length, a non-finite float) or whose key is not a flatflow topic is
counted and reported on stderr, never fatal; one that fails the range or sequence checks
(it has no run file, so those only) is printed with ``"implausible": why``. "listening to
KEY" goes to stderr once the subscriber exists; a summary when it ends (``--count``
messages printed, ``--seconds`` passed, or Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import time
from typing import Any

from flatflow_client import Checker, Implausible, MsgError, add_bus_arguments, name_str, open_bus, registry

#: The uint8[N] fields that hold NUL-padded ASCII names.
NAMES = ("service", "topic")


def compact(v: Any) -> str:
    """One-line text of a plain value; long arrays as ``[N items]`` (``flatflow topic echo``),
    the NUL-padded names (``service``, ``topic``) as text."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {name_str(x) if k in NAMES else compact(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return f"[{len(v)} items]" if len(v) > 8 else "[" + ", ".join(compact(x) for x in v) + "]"
    return str(v)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_bus_arguments(p)
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.add_argument("--count", type=int, default=0, help="stop after this many messages printed [default: never]")
    p.add_argument("--seconds", type=float, default=0.0, help="stop after this long [default: never]")
    p.add_argument("--topic", action="append", default=[], help="print only this topic (repeatable)")
    args = p.parse_args()

    bus = open_bus(args)
    codec = bus.codec
    prefix = f"flatflow/{bus.namespace}/"
    samples: queue.Queue[tuple[str, bytes]] = queue.Queue(1024)
    stopped = False

    def on_sample(s) -> None:
        # A full queue holds the zenoh thread (backpressure, nothing lost) until we stop.
        item = (str(s.key_expr), bytes(s.payload.to_bytes()))
        while not stopped:
            try:
                samples.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    sub = bus.session.declare_subscriber(prefix + "**", on_sample)
    print(f"listening to {prefix}**", file=sys.stderr, flush=True)
    checkers: dict[str, Checker] = {}
    printed = malformed = unknown = 0
    deadline = time.monotonic() + args.seconds if args.seconds > 0 else None
    try:
        while not (args.count and printed >= args.count):
            wait = 0.2 if deadline is None else min(0.2, deadline - time.monotonic())
            if wait <= 0:
                break
            try:
                key, raw = samples.get(timeout=wait)
            except queue.Empty:
                continue
            topic = "/" + key[len(prefix):]
            kind = registry.ALL_TOPICS.get(topic)
            if kind is None:
                unknown += 1
                print(f"skipped: {key} is not a flatflow topic ({len(raw)} bytes)", file=sys.stderr)
                continue
            if args.topic and topic not in args.topic:
                continue
            try:
                msg = codec.decode(raw, kind)
            except MsgError as why:
                malformed += 1
                print(f"skipped: malformed message on {topic}: {why}", file=sys.stderr)
                continue
            plain = codec.to_plain(msg)
            checker = checkers.setdefault(topic, Checker(topic, None))
            try:
                checker.check(msg)
                why = None
            except Implausible as e:
                why = str(e)
            if args.json:
                line = {"topic": topic, "message": plain}
                if why:
                    line["implausible"] = why
                print(json.dumps(line), flush=True)
            else:
                flag = f"  (implausible: {why})" if why else ""
                print(f"{topic} {compact(plain)}{flag}", flush=True)
            printed += 1
    except KeyboardInterrupt:
        pass
    finally:
        stopped = True
        sub.undeclare()
        bus.close()
    print(f"{printed} printed, {malformed} malformed, {unknown} on other keys", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
