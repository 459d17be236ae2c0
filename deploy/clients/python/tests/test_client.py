"""Unit tests of what needs no network: python3 -m unittest discover deploy/clients/python/tests"""

import math
import os
import struct
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from teleop_client import wire  # noqa: E402
from teleop_client.log import CsvLog, fmt, two_link_columns  # noqa: E402
from teleop_client.safe import SafeRule  # noqa: E402
from teleop_client.side import ACCEPTED, FROM_THE_FUTURE, INCONSISTENT, NON_FINITE, STALE, WRONG_LAYOUT, _Intake, judge  # noqa: E402


class Format(unittest.TestCase):
    def test_teleops_float_text(self):
        cases = [
            (0.0, "0.0"), (-0.0, "-0.0"), (1.0, "1.0"), (100.0, "100.0"), (0.1, "0.1"), (1e-4, "0.0001"),
            (1.5e-5, "0.000015"), (-1.5e-5, "-0.000015"), (1e-7, "1e-7"), (2.9802322387695312e-08, "2.9802322387695312e-8"),
            (1e15, "1000000000000000.0"), (1e16, "1e+16"), (3.439070283483335e35, "3.439070283483335e+35"),
            (5e-324, "5e-324"), (6.62607015e-34, "6.62607015e-34"), (math.nan, "NaN"), (math.inf, "inf"), (-math.inf, "-inf"),
        ]
        for v, text in cases:
            self.assertEqual(fmt(v), text, repr(v))
            if v == v:
                self.assertEqual(float(fmt(v)), v)

    def test_the_paper_arms_columns(self):
        c = two_link_columns()
        self.assertEqual(len(c), 24)
        self.assertEqual(",".join(c), "t,q1,q2,dq1,dq2,ddq1,ddq2,tau1,tau2,tau_ext1,tau_ext2,tr,qr1,qr2,dqr1,dqr2,theta1,theta2,theta3,x,y,fx,fy,e_pc")

    def test_a_row_names_its_columns_and_leaves_the_rest_nan(self):
        with tempfile.TemporaryDirectory() as d:
            p = os.path.join(d, "master.csv")
            log = CsvLog(p, two_link_columns(), 2)
            log.row(0.001, [1.0, 2.0], [0.0, -0.0], None, {"tau1": 3.5})
            log.close()
            with open(p) as f:
                lines = f.read().splitlines()
        self.assertEqual(lines[1], "0.001,1.0,2.0,0.0,-0.0,NaN,NaN,3.5," + ",".join(["NaN"] * 16))


class Wire(unittest.TestCase):
    def test_fnv1a_64(self):
        self.assertEqual(wire.fingerprint(b""), 0xCBF29CE484222325)
        self.assertEqual(wire.fingerprint(b"a"), 0xAF63DC4C8601EC8C)

    def test_state_layout_is_the_documented_one(self):
        b = wire.encode_state(0x0102030405060708, 1.5, [1.0, -2.0], [0.25, 3.0])
        self.assertEqual(len(b), 54)
        self.assertEqual(struct.unpack_from("<HHQdH4d", b), (7, 1, 0x0102030405060708, 1.5, 2, 1.0, -2.0, 0.25, 3.0))
        s = wire.decode(b)
        self.assertEqual((s.seq, s.t_s, s.q, s.dq, s.layout), (0x0102030405060708, 1.5, (1.0, -2.0), (0.25, 3.0), 0))

    def test_rejections_in_order(self):
        good = wire.encode_state(3, 0.003, [0.1, 0.2], [0.0, 0.0])
        with self.assertRaises(wire.CodecError):
            wire.decode(good[:19])
        with self.assertRaises(wire.CodecError):
            wire.decode(struct.pack("<H", 5) + good[2:])
        with self.assertRaises(wire.CodecError):
            wire.decode(good[:2] + struct.pack("<H", 11) + good[4:])
        with self.assertRaises(wire.CodecError):
            wire.decode(good[:20] + struct.pack("<H", 9) + good[22:])
        with self.assertRaises(wire.CodecError):
            wire.decode(good[:-1])
        nan = good[:30] + struct.pack("<d", math.nan) + good[38:]
        with self.assertRaises(wire.NonFinite) as e:
            wire.decode(nan)
        self.assertEqual(e.exception.field, "q2")

    def test_model_sample_has_six_values_after_the_joints(self):
        # The documented layout: header, joints, q, dq, then normal, d, k, b (kind 10).
        model = (0.0, -1.0, 0.0, -2.232, 9876.5, 101.0)
        b = struct.pack("<HHQdH", 7, 10, 3, 0.003, 2) + struct.pack("<10d", 0.1, 0.2, 0.3, 0.4, *model)
        self.assertEqual(len(b), wire.state_bytes(wire.LAYOUT_MODEL, 2))
        self.assertEqual(len(b), 102)
        s = wire.decode(b)
        self.assertEqual((s.layout, s.q, s.dq, s.port), (3, (0.1, 0.2), (0.3, 0.4), (model,)))
        with self.assertRaises(wire.NonFinite) as e:
            wire.decode(b[:-16] + struct.pack("<d", math.nan) + b[-8:])
        self.assertEqual(e.exception.field, "k_n_per_m")
        with self.assertRaises(wire.CodecError):
            wire.decode(b[:-8])
        # Inside a batch: 16 + 32 + 48 bytes a sample.
        st = wire.Steps(3, 0.003, 3, 2, 0, 0, 1, [], [(3, s)])
        back = wire.decode(wire.encode_steps(st))
        self.assertEqual(back.deliveries[0][1].port, (model,))
        self.assertEqual(wire.delivery_bytes(3, 2), 8 + 96)

    def test_states_and_steps_round_trip(self):
        samples = [(k, k * 1e-3, [0.1 * k, 0.2], [0.0, math.nan]) for k in range(5, 8)]
        m = wire.decode(wire.encode_states(5, 4, samples, 2))
        self.assertEqual((m.first, m.orders, len(m.samples), m.t_s), (5, 4, 3, 0.005))
        self.assertTrue(math.isnan(m.samples[0].dq[1]))  # a diverged plant's samples travel
        d = wire.WireSample(9, 0.009, (1.0, 2.0), (3.0, 4.0))
        st = wire.Steps(10, 0.01, 0, 2, order=3, received=11, ticks=2, bounds=[(10, 0.5)], deliveries=[(10, d), (11, d)])
        back = wire.decode(wire.encode_steps(st))
        self.assertEqual((back.seq, back.order, back.received, back.ticks, back.bounds), (10, 3, 11, 2, [(10, 0.5)]))
        self.assertEqual([k for k, _ in back.deliveries], [10, 11])
        bad = wire.Steps(10, 0.01, 0, 2, 3, 11, 2, [], [(12, d)])
        with self.assertRaises(wire.CodecError):
            wire.decode(wire.encode_steps(bad))
        out_of_seq = bytearray(wire.encode_states(5, 0, samples, 2))
        struct.pack_into("<Q", out_of_seq, 40 + 48, 99)
        with self.assertRaises(wire.CodecError):
            wire.decode(bytes(out_of_seq))

    def test_control_messages(self):
        r = wire.RunInfo(0, 0.0, 123, 0xABC, 10000, 1_000_000, 1)
        self.assertEqual(len(wire.encode_run_info(r)), 54)
        self.assertEqual(wire.decode(wire.encode_run_info(r)), r)
        s = wire.Stop(7, 0.0, 1, 123, 0xABC)
        self.assertEqual(wire.decode(wire.encode_stop(s)), s)
        b = wire.Bound(3000, 3.0, 1.5)
        self.assertEqual(len(wire.encode_bound(b)), 28)
        self.assertEqual(wire.decode(wire.encode_bound(b)), b)
        with self.assertRaises(wire.CodecError):
            wire.decode(wire.encode_bound(wire.Bound(0, 0.0, -1.0)))


class Rules(unittest.TestCase):
    DT = 1e-3

    def s(self, seq, t=None, q=(0.0, 0.0), layout=0):
        return wire.WireSample(seq, seq * self.DT if t is None else t, q, (0.0, 0.0), layout)

    def test_the_receive_rule(self):
        self.assertEqual(judge(self.s(100), 2, self.DT, 1.0, None), ACCEPTED)
        self.assertEqual(judge(self.s(100), 2, self.DT, 1.0, 100), STALE)
        self.assertEqual(judge(self.s(100, 0.1006), 2, self.DT, 1.0, None), INCONSISTENT)
        self.assertEqual(judge(self.s(5000), 2, self.DT, 1.0, None), FROM_THE_FUTURE)
        self.assertEqual(judge(self.s(1, q=(math.nan, 0.0)), 2, self.DT, 1.0, None), NON_FINITE)
        self.assertEqual(judge(self.s(1, layout=1), 2, self.DT, 1.0, None), WRONG_LAYOUT)

    def test_the_safe_rule(self):
        r = SafeRule(True, 0.1)
        self.assertFalse(r.check(10.0, 0.0))  # no bound yet
        r.set_bound(0.0, 0.5)
        self.assertFalse(r.check(1.0, 0.5))
        self.assertTrue(r.check(1.2, 0.5))
        for k in range(100):
            self.assertFalse(r.check(1.2 + k * 1e-3, None))
        self.assertTrue(r.fresh(1.4, 0.9))
        st = r.stats()
        self.assertEqual((st["entries"], st["steps"], st["first_at_s"], st["last_resume_at_s"]), (1, 101, 1.2, 1.4))
        r2 = SafeRule(True, 0.1)
        r2.set_bound(0.0, 2.5)
        r2.set_bound(5.0, 0.1)
        self.assertAlmostEqual(r2.limit(7.55), 2.6)
        self.assertAlmostEqual(r2.limit(7.65), 0.2)

    def test_the_intake_takes_orders_in_order(self):
        i = _Intake()
        d = wire.WireSample(0, 0.0, (0.0, 0.0), (0.0, 0.0))
        first = wire.Steps(0, 0.0, 0, 2, 0, 1, 0, [(0, 0.5)], [(0, d)])  # 0 ticks: entries only
        self.assertEqual(i.take(first, 0), ("run", []))
        self.assertEqual(i.take(wire.Steps(0, 0.0, 0, 2, 2, 1, 3), 0), "gap")
        run = i.take(wire.Steps(0, 0.0, 0, 2, 1, 1, 3, [], [(2, d)]), 0)
        self.assertEqual([(k, b, len(ds)) for k, b, ds in run[1]], [(0, 0.5, 1), (1, None, 0), (2, None, 1)])
        self.assertEqual(i.take(wire.Steps(0, 0.0, 0, 2, 1, 1, 3), 3), "copy")
        self.assertEqual(i.take(wire.Steps(5, 0.005, 0, 2, 2, 1, 3), 3), "wrong_tick")
        self.assertEqual(i.next_order, 2)


if __name__ == "__main__":
    unittest.main()


class Layouts(unittest.TestCase):
    def test_a_run_of_another_layout_is_refused_by_name(self):
        from teleop_client import scenario, side

        here = os.path.dirname(os.path.abspath(__file__))
        src = os.path.join(here, "..", "..", "..", "scenarios", "paper-free.toml")
        text = open(src).read()
        for kind, layout, words in [("wave", 1, "wave variables"), ("tdpa", 2, "TDPA power"), ("mmt", 3, "environment models")]:
            with tempfile.TemporaryDirectory() as d:
                p = os.path.join(d, "s.toml")
                with open(p, "w") as f:
                    f.write(f'controller = {{ kind = "{kind}" }}\n' + text)
                scn = scenario.load(p)
                self.assertEqual(scn.layout, layout)
                with self.assertRaises(side.TeleopError) as e:
                    side._check_common("master", "run-1", "sim", scn)
                self.assertIn(words, str(e.exception))
