"""The codec against bytes the Rust side wrote (a committed fixture bag; with FLATFLOW_BAGS,
bags of real flights holding every recorded type), against layouts written out by hand, and
against malformed input."""

from __future__ import annotations

import random
import struct
import unittest

from flatflow_client import CDR_LE_HEADER, Codec, MsgError, registry
from flatflow_client.codec import find_schemas

from helpers import CHECKOUT, FIXTURE_BAG, flight_bags, messages

CODEC = Codec()
#: Every recorded type: what a lock-step flight's bag holds (RealtimeDiag only in real time).
LOCK_STEP_TYPES = {t for n, t in registry.TOPICS.items() if n != "/plant/realtime"}


def round_trip(test: unittest.TestCase, bag) -> set[str]:
    """Decodes every flatflow message of ``bag`` and re-encodes it: the same bytes. Also the
    bag's schema text starts with our schemas/ file (the Rust side compiled the same one)."""
    seen: set[str] = set()
    for topic, schema_name, schema_text, _, data in messages(bag):
        if not schema_name.startswith("flatflow_msgs/"):
            continue
        short = schema_name.rsplit("/", 1)[1]
        test.assertEqual(registry.ALL_TOPICS[topic], short, topic)
        own = (CODEC.schemas / f"{short}.msg").read_text()
        test.assertTrue(schema_text.startswith(own), f"{bag}: {schema_name} schema differs from schemas/")
        msg = CODEC.decode(data, schema_name)
        test.assertEqual(CODEC.encode(msg), data, f"{bag}: {topic} re-encodes differently")
        seen.add(short)
    return seen


class RustBytes(unittest.TestCase):
    def test_the_fixture_bag_round_trips_bit_for_bit(self):
        seen = round_trip(self, FIXTURE_BAG)
        self.assertEqual(seen, {"Clock", "Measurement", "TrueState", "Command"})

    def test_flight_bags_round_trip_bit_for_bit_with_every_type(self):
        for bag in flight_bags():
            with self.subTest(bag=str(bag)):
                self.assertEqual(round_trip(self, bag), LOCK_STEP_TYPES)


class Layout(unittest.TestCase):
    """CDR by hand (struct, little endian, each primitive aligned to its size counted after
    the 4-byte header): independent of rosbags."""

    def test_schemas_are_this_checkouts(self):
        self.assertEqual(find_schemas(), CHECKOUT / "schemas")

    def test_hello(self):
        h = CODEC.make("Hello", service="controller", heard=0b100101, go=0)
        h.header.seq, h.header.stamp_ns = 7, 0
        expected = CDR_LE_HEADER + struct.pack("<QQ16sBB", 7, 0, b"controller", 0b100101, 0)
        self.assertEqual(CODEC.encode(h), expected)
        self.assertEqual(len(expected), CODEC.size("Hello"))

    def test_controller_diag_pads_to_alignment(self):
        d = CODEC.make(
            "ControllerDiag", tick=3, status=4, iterations=5, active_bounds=6, fallback_count=7,
            cost=1.5, predicted_pos_m=[1.0, 2.0, 3.0], failure=1, failure_axis=2, solver_status=3,
        )
        d.header.seq, d.header.stamp_ns = 1, 300_000_000
        body = struct.pack("<QQQB3xIIIddddBBB", 1, 300_000_000, 3, 4, 5, 6, 7, 1.5, 1.0, 2.0, 3.0, 1, 2, 3)
        self.assertEqual(CODEC.encode(d), CDR_LE_HEADER + body)

    def test_report(self):
        r = CODEC.make(
            "Report",
            service="controller",
            len=1,
            counts=[CODEC.make("TopicCount", topic="/controller/command", published=9)]
            + [CODEC.make("TopicCount") for _ in range(3)],
            rejected_len=1,
            rejected=[CODEC.make("TopicRejections", topic="/plant/clock", malformed=1, implausible=2)]
            + [CODEC.make("TopicRejections") for _ in range(3)],
        )
        r.header.stamp_ns = 5
        # A nested message is not aligned itself, its fields are (from the body's start):
        # counts[0].topic at 36, its u64 at 72 after 4 bytes of padding; rejected[0].topic
        # at 204, its u64s from 240.
        body = struct.pack("<QQ16sI", 0, 5, b"controller", 1)
        body += struct.pack("<32s4xQ", b"/controller/command", 9) + bytes(40 * 3)
        body += struct.pack("<I", 1)
        body += struct.pack("<32s4xQQ", b"/plant/clock", 1, 2) + bytes(48 * 3)
        self.assertEqual(len(body) + 4, CODEC.size("Report"))
        self.assertEqual(CODEC.encode(r), CDR_LE_HEADER + body)


class Malformed(unittest.TestCase):
    def test_bad_bytes_raise_msg_error_only(self):
        rng = random.Random(11)
        for kind in sorted(set(registry.ALL_TOPICS.values())):
            good = CODEC.encode(CODEC.make(kind))
            cases = [b"", good[:3], b"\x00\x00\x00\x00" + good[4:], b"\x01\x00\x00\x00" + good[4:],
                     good[:-1], good + b"\x00" * 8, good + b"\x01"]
            cases += [bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, len(good) + 9))) for _ in range(40)]
            # Random bodies of the exact length: decode or MsgError (a float may be NaN).
            cases += [CDR_LE_HEADER + bytes(rng.getrandbits(8) for _ in range(len(good) - 4)) for _ in range(40)]
            for raw in cases:
                try:
                    CODEC.decode(raw, kind)
                except MsgError:
                    pass
            for raw in cases[:7]:
                with self.assertRaises(MsgError, msg=f"{kind} {raw[:8].hex()} ({len(raw)} bytes)"):
                    CODEC.decode(raw, kind)

    def test_up_to_7_zero_bytes_of_padding_are_accepted(self):
        good = CODEC.encode(CODEC.make("Clock", tick=4))
        self.assertEqual(CODEC.decode(good + bytes(7), "Clock").tick, 4)

    def test_non_finite_floats_are_refused(self):
        m = CODEC.make("Measurement")
        m.vel_mps[1] = float("inf")
        with self.assertRaisesRegex(MsgError, r"non-finite value \(inf\) at float #4"):
            CODEC.decode(CODEC.encode(m), "Measurement")
        w = CODEC.make("ReferenceWindow")
        w.points[127].yaw_rate_radps = float("nan")
        with self.assertRaises(MsgError):
            CODEC.decode(CODEC.encode(w), "ReferenceWindow")


if __name__ == "__main__":
    unittest.main()
