"""The PD example's law (examples/pd_controller.py) on the cases of crates/core/src/pd.rs's
tests; bit-for-bit agreement with the Rust controller is tests/python_client.rs's."""

from __future__ import annotations

import importlib.util
import math
import sys
import unittest

from flatflow_client import PdGains

from helpers import CHECKOUT

spec = importlib.util.spec_from_file_location("pd_controller", CHECKOUT / "clients/python/examples/pd_controller.py")
pd = importlib.util.module_from_spec(spec)
sys.modules["pd_controller"] = pd
spec.loader.exec_module(pd)


def horizontal_acceleration(phi, theta, psi):
    # Eq. 3 at zdd = 0 (flatness.rs): what attitude_of inverts.
    g = pd.G
    sp, cp = math.sin(psi), math.cos(psi)
    tt, tp = math.tan(theta), math.tan(phi) / math.cos(theta)
    return g * (cp * tt + sp * tp), g * (sp * tt - cp * tp)


class Law(unittest.TestCase):
    def test_on_reference_it_feeds_the_reference_acceleration_forward(self):
        r = pd.Ref((1.0, 2.0, 1.5), (0.5, 0.0, 0.1), (0.8, -0.3, 0.0), 0.4, 0.0)
        z = pd.Flat(x=1.0, xd=0.5, y=2.0, yd=0.0, z=1.5, psi=0.4)
        zd, phi, theta, psid = pd.pd_step(PdGains(), z, r)
        ax, ay = horizontal_acceleration(phi, theta, 0.4)
        self.assertAlmostEqual(ax, 0.8, delta=1e-12)
        self.assertAlmostEqual(ay, -0.3, delta=1e-12)
        self.assertAlmostEqual(zd, 0.1, delta=1e-12)
        self.assertAlmostEqual(psid, 0.0, delta=1e-12)

    def test_gains_act_on_errors_and_non_finite_gives_hover(self):
        zero = pd.Ref((0.0, 0.0, 1.1), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0)
        self.assertAlmostEqual(pd.pd_step(PdGains(), pd.Flat(0, 0, 0, 0, 1.0, 0), zero)[0], 1.0, delta=1e-12)
        still = pd.Ref((0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0, 0.0)
        theta = pd.pd_step(PdGains(), pd.Flat(0, -0.1, 0, 0, 0, 0), still)[2]
        self.assertAlmostEqual(theta, math.atan(0.8 / 9.81), delta=1e-12)
        self.assertEqual(pd.pd_step(PdGains(), pd.Flat(math.nan, 0, 0, 0, 0, 0), still), (0.0, 0.0, 0.0, 0.0))

    def test_wrap_angle_is_in_minus_pi_pi(self):
        self.assertEqual(pd.wrap_angle(math.pi), math.pi)
        self.assertEqual(pd.wrap_angle(-math.pi), math.pi)
        self.assertAlmostEqual(pd.wrap_angle(3 * math.pi / 2), -math.pi / 2, delta=1e-15)
        self.assertAlmostEqual(pd.wrap_angle(-7.0), -7.0 + 2 * math.pi, delta=1e-15)


if __name__ == "__main__":
    unittest.main()
