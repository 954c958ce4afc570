"""A Foxglove WebSocket client (protocol v1: subprotocol foxglove.sdk.v1, formerly
foxglove.websocket.v1) that subscribes to topics of a
flatflow live view and prints what arrives, decoded with the schema the server advertised.

    python foxglove_probe.py ws://127.0.0.1:8765 /tf /plant/true_state --count 20

One JSON object per line: {"topic", "log_time_ns", "schema_name", "message"}. It knows nothing
of flatflow's types: each channel's ros2msg schema (with its dependencies) is registered with
rosbags' type system and the CDR payload decoded with it. Exits 0 once --count messages of
every topic arrived, 1 on a timeout (naming what was advertised), 2 on an unexpected encoding.
"""

import argparse
import asyncio
import json
import struct
import sys
import time

import websockets
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

SUBPROTOCOL = "foxglove.sdk.v1"
SEPARATOR = "=" * 80
OP_MESSAGE_DATA = 0x01


def full_name(name):
    """pkg/Type -> pkg/msg/Type (ros2msg dependency headers omit the msg/)."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


def register(store, schema_name, schema):
    """Registers a ros2msg schema: the main definition, then `MSG: pkg/Type` sections."""
    types = {}
    sections = schema.split(SEPARATOR + "\n")
    types.update(get_types_from_msg(sections[0], full_name(schema_name)))
    for section in sections[1:]:
        header, _, body = section.partition("\n")
        if not header.startswith("MSG: "):
            raise ValueError(f"bad schema section header {header!r}")
        types.update(get_types_from_msg(body, full_name(header[5:].strip())))
    store.register(types)


def plain(value):
    """A decoded rosbags message as JSON-ready data."""
    if hasattr(value, "__dataclass_fields__"):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__ if k != "__msgtype__"}
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


async def probe(url, topics, count, timeout_s):
    deadline = time.monotonic() + timeout_s
    ws = None
    while ws is None:
        try:
            ws = await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
        except OSError:
            if time.monotonic() > deadline:
                print(f"no Foxglove server at {url}", file=sys.stderr)
                return 1
            await asyncio.sleep(0.1)
    store = get_typestore(Stores.EMPTY)
    subscribed = {}  # subscription id -> (topic, schema name)
    got = {t: 0 for t in topics}
    async with ws:
        while any(n < count for n in got.values()):
            left = deadline - time.monotonic()
            if left <= 0:
                advertised = sorted(t for t, _ in subscribed.values())
                print(f"timed out; received {got}, subscribed to {advertised}", file=sys.stderr)
                return 1
            try:
                frame = await asyncio.wait_for(ws.recv(), left)
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") != "advertise":
                    continue
                subs = []
                for ch in msg["channels"]:
                    if ch["topic"] in got and ch["topic"] not in (t for t, _ in subscribed.values()):
                        if ch["encoding"] != "cdr" or ch["schemaEncoding"] != "ros2msg":
                            print(f"unexpected encoding on {ch['topic']}: {ch}", file=sys.stderr)
                            return 2
                        register(store, ch["schemaName"], ch["schema"])
                        sid = len(subscribed) + 1
                        subscribed[sid] = (ch["topic"], full_name(ch["schemaName"]))
                        subs.append({"id": sid, "channelId": ch["id"]})
                if subs:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            if not frame or frame[0] != OP_MESSAGE_DATA:
                continue
            sid, log_time = struct.unpack_from("<IQ", frame, 1)
            topic, schema_name = subscribed[sid]
            if got[topic] >= count:
                continue
            decoded = store.deserialize_cdr(bytes(frame[13:]), schema_name)
            got[topic] += 1
            line = {"topic": topic, "log_time_ns": log_time, "schema_name": schema_name, "message": plain(decoded)}
            print(json.dumps(line), flush=True)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url")
    ap.add_argument("topics", nargs="+")
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds, connection included")
    a = ap.parse_args()
    sys.exit(asyncio.run(probe(a.url, a.topics, a.count, a.timeout)))


if __name__ == "__main__":
    main()
