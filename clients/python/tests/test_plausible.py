"""The receivers' checks: the cases of crates/msgs/src/plausible.rs's tests, and (with
FLATFLOW_BAGS) every message of real flights believed under the facts this client derives
from the bag's own run file."""

from __future__ import annotations

import tomllib
import unittest

from flatflow_client import Checker, Codec, Implausible, RunConfig, RunFacts, SeqGuard, registry
from flatflow_client.plausible import MAX_JUMP, contradicts, out_of_range

from helpers import flight_bags, messages, metadata

C = Codec()
RUN = RunFacts(tick_ns=100_000_000, measurement_ns=10_000_000, ticks=50, window_len=21, window_dt_s=0.1)


def clock(seq, tick, stamp_ns, phase):
    return C.make("Clock", header=C.make("SeqStamp", seq=seq, stamp_ns=stamp_ns), tick=tick, phase=phase)


def refused(f, *args) -> str | None:
    try:
        f(*args)
        return None
    except Implausible as e:
        return e.field


class Rules(unittest.TestCase):
    def test_clocks_must_match_the_run(self):
        self.assertIsNone(refused(contradicts, "Clock", clock(0, 3, 300_000_000, 0), RUN))
        self.assertIsNone(refused(contradicts, "Clock", clock(0, 50, 5_000_000_000, 1), RUN))
        for c in [clock(0, 3, 300_000_001, 0), clock(0, 50, 5_000_000_000, 0),
                  clock(0, 12_000_000_000_000_000_000, 0, 0), clock(0, 49, 4_900_000_000, 1)]:
            self.assertIsNotNone(refused(contradicts, "Clock", c, RUN), c)
        with self.assertRaisesRegex(Implausible, r"^phase = 216: more than 1$"):
            out_of_range("Clock", clock(0, 1, 0, 216))

    def test_windows_commands_and_samples_must_match_the_run(self):
        w = C.make("ReferenceWindow", header=C.make("SeqStamp", stamp_ns=4_900_000_000), tick=49, dt_s=0.1, len=21)
        self.assertIsNone(refused(contradicts, "ReferenceWindow", w, RUN))
        w.tick, w.header.stamp_ns = 50, 5_000_000_000
        self.assertEqual(refused(contradicts, "ReferenceWindow", w, RUN), "tick")
        w.tick, w.header.stamp_ns, w.len = 49, 4_900_000_000, 20
        self.assertEqual(refused(contradicts, "ReferenceWindow", w, RUN), "len")
        w.len, w.dt_s = 21, 0.1000001
        self.assertEqual(refused(contradicts, "ReferenceWindow", w, RUN), "dt_s")
        w.shaped = 2
        self.assertEqual(refused(out_of_range, "ReferenceWindow", w), "shaped")
        cmd = lambda tick, stamp, mode: C.make("Command", header=C.make("SeqStamp", stamp_ns=stamp), tick=tick, mode=mode)
        self.assertIsNone(refused(contradicts, "Command", cmd(49, 4_900_000_000, 0), RUN))
        self.assertIsNotNone(refused(contradicts, "Command", cmd(50, 5_000_000_000, 0), RUN))
        self.assertIsNotNone(refused(out_of_range, "Command", cmd(0, 0, 3)))
        m = lambda stamp: C.make("Measurement", header=C.make("SeqStamp", stamp_ns=stamp))
        self.assertIsNone(refused(contradicts, "Measurement", m(5_000_000_000), RUN))
        self.assertIsNotNone(refused(contradicts, "Measurement", m(5_010_000_000), RUN))
        self.assertIsNotNone(refused(contradicts, "Measurement", m(15_000_001), RUN))

    def test_reports_name_a_publisher_and_its_own_topics(self):
        def report(service, stamp, counts, rejected):
            cs = [C.make("TopicCount", topic=t, published=n) for t, n in counts]
            rs = [C.make("TopicRejections", topic=t, malformed=a, implausible=b) for t, a, b in rejected]
            return C.make("Report", header=C.make("SeqStamp", stamp_ns=stamp), service=service,
                          len=len(cs), counts=cs + [C.make("TopicCount")] * (4 - len(cs)),
                          rejected_len=len(rs), rejected=rs + [C.make("TopicRejections")] * (4 - len(rs)))
        ok = report("plant", 0, [("/plant/clock", 3)], [("/controller/command", 1, 2)])
        self.assertIsNone(refused(contradicts, "Report", ok, RUN))
        self.assertEqual(refused(contradicts, "Report", report("stranger", 0, [], []), RUN), "service")
        self.assertEqual(refused(contradicts, "Report", report("plant", 0, [("/controller/command", 3)], []), RUN), "counts.topic")
        self.assertIsNotNone(refused(contradicts, "Report", report("plant", RUN.end_ns + 1, [], []), RUN))

    def test_sequence_numbers_go_up_but_a_restart_is_recognized(self):
        g = SeqGuard()
        for s in (40, 41, 45):
            g.admit(s)
        self.assertIsNotNone(refused(g.admit, 45), "a repeat")
        self.assertIsNotNone(refused(g.admit, 30), "backwards")
        self.assertIsNone(refused(g.admit, 3), "a restart counts from 0")
        self.assertIsNone(refused(g.admit, 4))
        g = SeqGuard()
        g.admit(100)
        self.assertIsNotNone(refused(g.admit, 1 << 60), "a jump")
        self.assertIsNone(refused(g.admit, 101))
        self.assertIsNone(refused(g.admit, 102))
        far = 102 + MAX_JUMP + 500
        self.assertIsNotNone(refused(g.admit, far))
        self.assertIsNotNone(refused(g.admit, far + 1))
        self.assertIsNone(refused(g.admit, far + 2))
        self.assertIsNone(refused(g.admit, far + 3))

    def test_a_checker_checks_range_then_run_then_sequence(self):
        c = Checker("/plant/clock", RUN)
        self.assertIsNone(refused(c.check, clock(20, 0, 0, 0)))
        self.assertIsNotNone(refused(c.check, clock(21, 0, 1, 0)), "stamp")
        self.assertIsNone(refused(c.check, clock(21, 1, 100_000_000, 0)))
        self.assertIsNotNone(refused(c.check, clock(30, 2, 200_000_000, 7)), "phase")
        self.assertIsNotNone(refused(c.check, clock(21, 2, 200_000_000, 0)), "seq repeat")
        self.assertIsNone(refused(c.check, clock(22, 2, 200_000_000, 0)), "refusals do not advance")
        self.assertIsNone(refused(Checker("/plant/clock", None).check, clock(0, 1 << 62, 5, 0)))
        reports = Checker(registry.REPORT, RUN)
        r = C.make("Report", service="plant")
        self.assertIsNone(refused(reports.check, r))
        self.assertIsNone(refused(reports.check, r), "many producers")


class Flights(unittest.TestCase):
    def test_every_recorded_message_of_a_flight_is_believed_under_its_run_file(self):
        for bag in flight_bags():
            with self.subTest(bag=str(bag)):
                run_toml = metadata(bag).get("run_config")
                self.assertTrue(run_toml, f"{bag}: no run_config metadata")
                facts = RunConfig(tomllib.loads(run_toml)).facts()
                checkers: dict[str, Checker] = {}
                end = None
                n = 0
                for topic, schema, _, _, data in messages(bag):
                    if not schema.startswith("flatflow_msgs/"):
                        continue
                    m = C.decode(data, schema)
                    checkers.setdefault(topic, Checker(topic, facts)).check(m)
                    n += 1
                    if topic == "/plant/clock" and m.phase == 1:
                        end = m
                self.assertGreater(n, 100)
                self.assertIsNotNone(end, "the END clock")
                self.assertEqual(end.tick, facts.ticks, "run_ticks from the run file")
                self.assertEqual(end.header.stamp_ns, facts.end_ns)


if __name__ == "__main__":
    unittest.main()
