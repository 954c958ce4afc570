"""A Foxglove WebSocket client of playback control, written from the protocol as Foxglove
documents it (subprotocol foxglove.sdk.v1: serverInfo with dataStartTime/dataEndTime and
the playbackControl capability; binary opcodes: client 0x03 playback control request,
server 0x01 message data, 0x02 time, 0x05 playback state). It knows nothing of flatflow
beyond topic names.

    python foxglove_playback.py check ws://127.0.0.1:8765 --topic /plant/clock
    python foxglove_playback.py collect ws://127.0.0.1:8765 /recorded/controller/command ...
    python foxglove_playback.py seeks ws://127.0.0.1:8765 --topic /plant/clock --count 20

check: pause, seek, speed and the end, each asserted (bounds counted in messages of TOPIC);
prints one JSON object of what it measured, exits 1 naming the first failed check.
collect: plays the whole range at --speed and prints every message of the topics as a JSON
line {topic, log_time_ns, data (hex)}. seeks: COUNT seeks, each from a pause with nothing in
flight, timed from the request to its answer and to the first message at its stamp (ms, JSON).
"""

import argparse
import asyncio
import json
import random
import struct
import sys
import time

import websockets

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
OP_MESSAGE_DATA, OP_TIME, OP_PLAYBACK_STATE = 0x01, 0x02, 0x05
OP_PLAYBACK_CONTROL = 0x03
PLAY, PAUSE = 0, 1
STATUS = {0: "playing", 1: "paused", 2: "buffering", 3: "ended"}


class Failed(Exception):
    """A check that did not hold."""


def check(ok, what):
    if not ok:
        raise Failed(what)


def ns(stamp):
    return stamp["sec"] * 1_000_000_000 + stamp["nsec"]


class Client:
    """One connection: the server's info, its channels, subscriptions and a receive loop."""

    def __init__(self, ws):
        self.ws, self.info, self.channels, self.subs = ws, None, {}, {}
        self.next_request = 0

    @classmethod
    async def connect(cls, url, timeout_s):
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                ws = await websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None)
                return cls(ws)
            except OSError:
                if time.monotonic() > deadline:
                    raise Failed(f"no Foxglove server at {url}")
                await asyncio.sleep(0.1)

    async def handshake(self, topics, timeout_s=30):
        """Reads serverInfo and the advertisements until every topic is known; subscribes."""
        deadline = time.monotonic() + timeout_s
        while self.info is None or any(t not in self.channels for t in topics):
            check(time.monotonic() < deadline, f"advertised: {sorted(self.channels)}; wanted {topics}")
            frame = await asyncio.wait_for(self.ws.recv(), timeout_s)
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "serverInfo":
                    self.info = msg
                elif msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        self.channels[ch["topic"]] = ch["id"]
        subs = [{"id": i + 1, "channelId": self.channels[t]} for i, t in enumerate(topics)]
        self.subs = {i + 1: t for i, t in enumerate(topics)}
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def range(self):
        check("playbackControl" in self.info.get("capabilities", []), f"capabilities {self.info}")
        start, end = ns(self.info["dataStartTime"]), ns(self.info["dataEndTime"])
        check(start < end, f"time range {start}..{end}")
        return start, end

    async def request(self, command, speed, seek_ns=None):
        """Sends a playback control request; returns its request id."""
        self.next_request += 1
        rid = f"r{self.next_request}".encode()
        body = struct.pack("<BBfBQI", OP_PLAYBACK_CONTROL, command, speed,
                           seek_ns is not None, seek_ns or 0, len(rid)) + rid
        await self.ws.send(body)
        return rid.decode()

    async def events(self, seconds):
        """What arrives within `seconds`: ("msg", topic, log_time, data, wall) or
        ("state", dict, wall) or ("time", ns, wall)."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = await asyncio.wait_for(self.ws.recv(), left)
            except asyncio.TimeoutError:
                return
            event = parse(frame, self.subs)
            if event is not None:
                yield event


def parse(frame, subs):
    now = time.monotonic()
    if isinstance(frame, str) or not frame:
        return None
    op = frame[0]
    if op == OP_MESSAGE_DATA:
        sid, log_time = struct.unpack_from("<IQ", frame, 1)
        return ("msg", subs.get(sid), log_time, bytes(frame[13:]), now)
    if op == OP_TIME:
        return ("time", struct.unpack_from("<Q", frame, 1)[0], now)
    if op == OP_PLAYBACK_STATE:
        status, current, speed, did_seek, n = struct.unpack_from("<BQfBI", frame, 1)
        rid = bytes(frame[19:19 + n]).decode()
        state = {"status": STATUS.get(status, status), "current_ns": current,
                 "speed": speed, "did_seek": bool(did_seek), "request_id": rid}
        return ("state", state, now)
    return None


async def answer(client, rid, timeout_s=10):
    """The playback state answering request `rid`, and the messages that came before it."""
    before = []
    async for e in client.events(timeout_s):
        if e[0] == "state" and e[1]["request_id"] == rid:
            return e[1], before
        if e[0] == "msg":
            before.append(e)
    raise Failed(f"no playback state answered request {rid}")


async def run_check(url, topic, period_ns, slack):
    """The scripted checks; returns what was measured."""
    c = await Client.connect(url, 60)
    out = {}
    async with c.ws:
        await c.handshake([topic])
        start, end = c.range()
        out["range_ns"] = [start, end]
        span = end - start
        # Play from the start: the stream flows.
        state, before = await answer(c, await c.request(PLAY, 1.0, start))
        check(state["status"] == "playing" and state["did_seek"], f"play answered {state}")
        flowing = before + [e async for e in c.events(1.0) if e[0] == "msg"]
        check(len(flowing) >= 5, f"{len(flowing)} messages in 1 s of play")
        check(start <= flowing[0][2] < start + 2 * period_ns, f"play from the start began at {flowing[0][2]}")
        # Pause: the answer says paused; a few messages already queued may follow, then none.
        state, _ = await answer(c, await c.request(PAUSE, 1.0))
        check(state["status"] == "paused", f"pause answered {state}")
        after = [e async for e in c.events(1.0) if e[0] == "msg"]
        check(len(after) <= slack, f"{len(after)} messages after pause (bound {slack})")
        quiet = [e async for e in c.events(1.0) if e[0] == "msg"]
        check(not quiet, f"{len(quiet)} messages a second into the pause")
        out["after_pause"] = len(after)
        # Seek while paused, then play: the stream restarts at the requested stamp.
        target = start + span * 2 // 5
        sent = time.monotonic()
        state, before = await answer(c, await c.request(PLAY, 1.0, target))
        check(state["did_seek"] and state["current_ns"] == target, f"seek answered {state}")
        # Data and control travel apart: what was played may arrive before the answer.
        msgs = before + [e async for e in c.events(1.0) if e[0] == "msg"]
        check(msgs, "nothing played after the seek")
        first = msgs[0][2]
        check(target <= first < target + 2 * period_ns, f"first message after seek at {first}, asked {target}")
        stamps = [m[2] for m in msgs]
        check(stamps == sorted(stamps), "messages after the seek out of order")
        out["seek_first_ms"] = round((msgs[0][4] - sent) * 1e3, 2)
        # Speed 2: simulated time runs twice as fast as the wall clock.
        state, _ = await answer(c, await c.request(PLAY, 2.0))
        check(state["speed"] == 2.0 and state["status"] == "playing", f"speed answered {state}")
        msgs = [e async for e in c.events(3.0) if e[0] == "msg"][slack:]
        check(len(msgs) >= 20, f"{len(msgs)} messages in 3 s at speed 2")
        sim = msgs[-1][2] - msgs[0][2]
        wall = msgs[-1][4] - msgs[0][4]
        off = abs(sim - 2.0 * wall * 1e9) / period_ns
        out["speed2_sim_per_wall"] = round(sim / (wall * 1e9), 3)
        check(off <= slack, f"at speed 2, {sim} ns simulated in {wall:.3f} s ({off:.1f} messages off)")
        # Seek back while playing: queued messages of before may come first, then the stamp.
        back = start + span // 10
        state, before = await answer(c, await c.request(PLAY, 1.0, back))
        msgs = before + [e async for e in c.events(1.0) if e[0] == "msg"]
        stale = [m[2] > back + span // 5 for m in msgs]
        n_stale = sum(stale)
        check(n_stale <= slack and not any(stale[n_stale:]),
              f"{n_stale} stale messages after a seek back, or not first (bound {slack})")
        fresh = msgs[n_stale:]
        check(fresh and back <= fresh[0][2] < back + 2 * period_ns,
              f"first after seek back at {fresh[0][2] if fresh else None}, asked {back}")
        out["stale_after_seek_back"] = n_stale
        # Near the end: the server says it ended.
        state, _ = await answer(c, await c.request(PLAY, 4.0, end - period_ns * 5))
        ended = [e for e in [x async for x in c.events(5.0)] if e[0] == "state" and e[1]["status"] == "ended"]
        check(ended and ended[0][1]["current_ns"] == end, f"no ended state at {end}: {ended}")
    return out


async def run_collect(url, topics, speed):
    c = await Client.connect(url, 60)
    async with c.ws:
        await c.handshake(topics)
        start, end = c.range()
        await answer(c, await c.request(PAUSE, speed))
        async for _ in c.events(0.5):
            pass
        _, before = await answer(c, await c.request(PLAY, speed, start))
        for e in before:
            print(json.dumps({"topic": e[1], "log_time_ns": e[2], "data": e[3].hex()}), flush=True)
        async for e in c.events(end / 1e9 / speed + 60):
            if e[0] == "state" and e[1]["status"] == "ended":
                break
            if e[0] == "msg":
                print(json.dumps({"topic": e[1], "log_time_ns": e[2], "data": e[3].hex()}), flush=True)
        else:
            raise Failed("the playback did not end")
        # What was still queued when the end was announced: until a second of silence.
        while True:
            late = [e async for e in c.events(1.0) if e[0] == "msg"]
            if not late:
                break
            for e in late:
                print(json.dumps({"topic": e[1], "log_time_ns": e[2], "data": e[3].hex()}), flush=True)


async def run_seeks(url, topic, count, seed, period_ns):
    """COUNT seeks to random stamps, each from a pause with nothing in flight: the time from
    the request to its answer and to the first message at the stamp (within two periods)."""
    c = await Client.connect(url, 60)
    rng = random.Random(seed)
    first, answered = [], []
    async with c.ws:
        await c.handshake([topic])
        start, end = c.range()
        for _ in range(count):
            await answer(c, await c.request(PAUSE, 1.0))
            while [e async for e in c.events(0.3) if e[0] == "msg"]:
                pass
            # A stamp of the topic (its messages every period from the start): due at once.
            target = start + period_ns * rng.randrange(max(1, int((end - start) * 0.9) // period_ns))
            sent = time.monotonic()
            rid = await c.request(PLAY, 1.0, target)
            got = None
            async for e in c.events(10.0):
                if e[0] == "state" and e[1]["request_id"] == rid:
                    answered.append(round((e[2] - sent) * 1e3, 3))
                elif e[0] == "msg" and got is None:
                    check(target <= e[2] < target + 2 * period_ns, f"seek to {target} began at {e[2]}")
                    got = round((e[4] - sent) * 1e3, 3)
                if got is not None and len(answered) == len(first) + 1:
                    break
            else:
                raise Failed(f"no answer or no message at {target} ns within 10 s of the seek")
            first.append(got)
    return {"range_ns": [start, end], "latencies_ms": first, "answer_ms": answered}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("check")
    a.add_argument("url")
    a.add_argument("--topic", default="/plant/clock")
    a.add_argument("--period-ns", type=int, default=100_000_000, help="the topic's period")
    a.add_argument("--slack", type=int, default=5, help="bound, in messages")
    b = sub.add_parser("collect")
    b.add_argument("url")
    b.add_argument("topics", nargs="+")
    b.add_argument("--speed", type=float, default=10.0)
    s = sub.add_parser("seeks")
    s.add_argument("url")
    s.add_argument("--topic", default="/plant/clock")
    s.add_argument("--count", type=int, default=20)
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--period-ns", type=int, default=100_000_000, help="the topic's period")
    args = ap.parse_args()
    try:
        if args.cmd == "check":
            print(json.dumps(asyncio.run(run_check(args.url, args.topic, args.period_ns, args.slack))))
        elif args.cmd == "collect":
            asyncio.run(run_collect(args.url, args.topics, args.speed))
        else:
            print(json.dumps(asyncio.run(run_seeks(args.url, args.topic, args.count, args.seed, args.period_ns))))
    except Failed as e:
        print(f"check failed: {e}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
