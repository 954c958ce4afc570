"""Publishes bad messages on one topic of a running flight until its stdin closes, then
prints what it sent as JSON ({"malformed": n, "implausible": m}) on stdout. Used by
tests/python_client.rs to show that the Python controller counts and skips them.

Alternately: random bytes; a valid header with a body one byte short; a well-formed message
claiming a tick no run has (implausible)."""

from __future__ import annotations

import argparse
import json
import random
import sys
import threading
import time

import zenoh

from flatflow_client import CDR_LE_HEADER, Codec, registry
from flatflow_client.bus import zenoh_config


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--namespace", required=True)
    p.add_argument("--topic", default="/reference/shaped")
    p.add_argument("--period", type=float, default=0.01)
    args = p.parse_args()
    codec = Codec()
    kind = registry.ALL_TOPICS[args.topic]
    session = zenoh.open(zenoh_config(connect=[args.connect]))
    pub = session.declare_publisher(registry.key_expr(args.namespace, args.topic))
    done = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), done.set()), daemon=True).start()
    rng = random.Random(5)
    size = codec.size(kind)
    sent = {"malformed": 0, "implausible": 0}
    i = 0
    # "injecting" once a subscriber (the controller) is linked: puts before would go nowhere.
    deadline = time.monotonic() + 30
    while not pub.matching_status.matching:
        if time.monotonic() > deadline:
            print("no subscriber matched within 30 s", file=sys.stderr, flush=True)
            return 1
        time.sleep(0.005)
    print("injecting", file=sys.stderr, flush=True)
    while not done.wait(args.period):
        if i % 3 == 0:
            pub.put(bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, size))))
            sent["malformed"] += 1
        elif i % 3 == 1:
            pub.put(CDR_LE_HEADER + bytes(size - 5))
            sent["malformed"] += 1
        else:
            m = codec.make(kind, tick=10**12)
            m.header.seq = i
            pub.put(codec.encode(m))
            sent["implausible"] += 1
        i += 1
    session.close()
    print(json.dumps(sent), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
