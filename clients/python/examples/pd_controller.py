#!/usr/bin/env python3
"""The flatflow ``controller`` service in Python: the paper's PD baseline, in a lock-step
flight over zenoh, in place of ``flatflow service controller``.

Start the logger, estimator, reference and shaper with ``flatflow service ...`` as usual,
then this (instead of the Rust controller), then the plant:

    flatflow config --controller pd --out run.toml
    flatflow service logger --transport zenoh --listen tcp/127.0.0.1:7447 --config run.toml --bag by-hand.mcap
    flatflow service estimator --transport zenoh --connect tcp/127.0.0.1:7447 --config run.toml   # reference, shaper likewise
    python pd_controller.py --connect tcp/127.0.0.1:7447 --config run.toml
    flatflow service plant --transport zenoh --connect tcp/127.0.0.1:7447 --config run.toml

Per tick it does what ``services/controller`` does with ``Law::Pd``: wait for the clock,
the flat state stamped at the tick and the shaped window of the tick; compute the PD law of
``crates/core/src/pd.rs`` with the same IEEE operations in the same order (so the commands
are bit-identical to the Rust controller's; tests/python_client.rs checks it); publish the
``Command``, the ``ControllerDiag`` (status 4, PD: no QP) and the ``Timing`` (the wall-clock
time of the law, ns); on the END clock publish the ``Report`` and exit 0. Exits 1 with a
message naming the silent peer after ``--timeout`` seconds without an input (for the first
clock, before the plant's go, the plant's start-up handshake may take 30 s first).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass

from flatflow_client import (
    ConfigError,
    Endpoints,
    Greeter,
    PdGains,
    RunConfig,
    add_bus_arguments,
    open_bus,
    warn,
)

#: Gravity, m/s^2 (``G`` in crates/core/src/params.rs; not part of the run file).
G = 9.81
MODE_NOMINAL = 0
STATUS_PD = 4
PHASE_END = 1
#: The plant's start-up handshake may last the longer of this and its timeout, s
#: (``HANDSHAKE_LIMIT`` in services/common/src/go.rs).
HANDSHAKE_LIMIT_S = 30.0


@dataclass
class Flat:
    """The flat state the PD law reads (``flat_from_msg`` in services/common)."""

    x: float
    xd: float
    y: float
    yd: float
    z: float
    psi: float


@dataclass
class Ref:
    """One reference point (``ref_from_msg``)."""

    pos: tuple[float, float, float]
    vel: tuple[float, float, float]
    acc: tuple[float, float, float]
    yaw: float
    yaw_rate: float


def wrap_angle(a: float) -> float:
    """Angle in (-pi, pi] (``wrap_angle`` in crates/core/src/estimator.rs): Rust's
    ``rem_euclid`` is ``fmod`` plus the divisor when negative."""
    two_pi = 2.0 * math.pi
    r = math.fmod(a + math.pi, two_pi)
    if r < 0.0:
        r = r + two_pi
    w = r - math.pi
    return math.pi if w == -math.pi else w


def attitude_of(xdd: float, ydd: float, psi: float, zdd: float) -> tuple[float, float]:
    """Roll and pitch giving horizontal acceleration (xdd, ydd) at yaw psi (``attitude_of``
    in crates/core/src/flatness.rs)."""
    sp, cp = math.sin(psi), math.cos(psi)
    gz = zdd + G
    alpha = (cp * xdd + sp * ydd) / gz
    beta = (sp * xdd - cp * ydd) / gz
    theta = math.atan(alpha)
    return math.atan(beta * math.cos(theta)), theta


def pd_step(g: PdGains, z: Flat, r: Ref) -> tuple[float, float, float, float]:
    """(zd_cmd, phi_cmd, theta_cmd, psid_cmd) for flat state z tracking r (``Pd::step``):
    feedback linearization at the measured yaw; non-finite results give hover (zeros)."""
    ax = r.acc[0] + g.kp_xy * (r.pos[0] - z.x) + g.kd_xy * (r.vel[0] - z.xd)
    ay = r.acc[1] + g.kp_xy * (r.pos[1] - z.y) + g.kd_xy * (r.vel[1] - z.yd)
    phi, theta = attitude_of(ax, ay, z.psi, 0.0)
    u = (
        r.vel[2] + g.kp_z * (r.pos[2] - z.z),
        phi,
        theta,
        r.yaw_rate + g.kp_yaw * wrap_angle(r.yaw - z.psi),
    )
    return u if all(math.isfinite(v) for v in u) else (0.0, 0.0, 0.0, 0.0)


def flat_of(m) -> Flat:
    # float(): Python floats, so that math.* (the C library, like Rust's f64 methods) does
    # the arithmetic, not numpy's own routines.
    p, v = [float(x) for x in m.pos_m], [float(x) for x in m.vel_mps]
    return Flat(x=p[0], xd=v[0], y=p[1], yd=v[1], z=p[2], psi=float(m.yaw_rad))


def ref_of(window, z: Flat) -> Ref:
    if window.len == 0:
        # No point: hold the current position (``hold`` in services/controller).
        return Ref((z.x, z.y, z.z), (0.0,) * 3, (0.0,) * 3, z.psi, 0.0)
    p = window.points[0]
    f3 = lambda a: (float(a[0]), float(a[1]), float(a[2]))  # noqa: E731
    return Ref(f3(p.pos_m), f3(p.vel_mps), f3(p.acc_mps2), float(p.yaw_rad), float(p.yaw_rate_radps))


class Silent(Exception):
    """A lock-step wait timed out."""


def first_clock(clock_sub, greeter, timeout: float):
    """The first clock: ``timeout`` after the go (or the start, if later); before the go, the
    plant's handshake may take its limit first (``Go::first_input_deadline``)."""
    started = time.monotonic()
    go_at = None
    while True:
        if go_at is None and greeter.go.is_set():
            go_at = time.monotonic()
        if go_at is None:
            deadline = started + max(HANDSHAKE_LIMIT_S, timeout) + timeout
        else:
            deadline = max(go_at, started) + timeout
        left = deadline - time.monotonic()
        c = clock_sub.recv(min(max(left, 0.0), 0.05))
        if c is not None or left <= 0:
            return c, time.monotonic() - started


def fly(args, cfg: RunConfig) -> int:
    bus = open_bus(args, alive_as="controller")
    codec = bus.codec
    try:
        # The endpoints the registry declares for the controller, in the Rust service's
        # order (the report lists them so).
        ep = Endpoints(bus, "controller", cfg.facts())
        clock_sub = ep.subscriber("/plant/clock")
        flat_sub = ep.subscriber("/estimator/flat_state")
        ref_sub = ep.subscriber("/reference/shaped")
        cmd_pub = ep.publisher("/controller/command")
        diag_pub = ep.publisher("/controller/diagnostics")
        timing_pub = ep.publisher("/diag/timing")
        greeter = Greeter(bus, "controller")
        print("READY controller", flush=True)
        try:
            first = True
            while True:
                if first:
                    c, waited = first_clock(clock_sub, greeter, args.timeout)
                    first = False
                else:
                    c, waited = clock_sub.recv(args.timeout), args.timeout
                if c is None:
                    raise Silent(f"no clock within {waited:.3f} s (is the plant running?)")
                if c.phase == PHASE_END:
                    ep.report(c.header.stamp_ns)
                    if bus.mode == "peer" and not bus.outlive("logger", args.timeout):
                        warn(f"the logger still runs {args.timeout} s after the report; closing")
                    return cmd_pub.published
                tick, stamp = int(c.tick), int(c.header.stamp_ns)
                flat = flat_sub.recv_matching(args.timeout, lambda f: f.header.stamp_ns >= stamp)
                if flat is None:
                    raise Silent(f"no flat state at {stamp} ns within {args.timeout} s (is the estimator running?)")
                window = ref_sub.recv_matching(args.timeout, lambda w: w.tick >= tick)
                if window is None:
                    raise Silent(f"no reference window of tick {tick} within {args.timeout} s (is the shaper running?)")
                started = time.perf_counter_ns()
                z = flat_of(flat)
                u = pd_step(cfg.pd, z, ref_of(window, z))
                solve_time_ns = time.perf_counter_ns() - started
                header = lambda: codec.make("SeqStamp", stamp_ns=stamp)  # noqa: E731
                cmd_pub.publish(
                    codec.make(
                        "Command",
                        header=header(),
                        tick=tick,
                        zd_cmd_mps=u[0],
                        phi_cmd_rad=u[1],
                        theta_cmd_rad=u[2],
                        psid_cmd_radps=u[3],
                        mode=MODE_NOMINAL,
                    )
                )
                diag_pub.publish(codec.make("ControllerDiag", header=header(), tick=tick, status=STATUS_PD))
                timing_pub.publish(codec.make("Timing", header=header(), tick=tick, solve_time_ns=solve_time_ns))
        finally:
            greeter.stop()
    finally:
        bus.close()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", required=True, metavar="RUN.toml", help="the run file every service reads (flatflow config --out)")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S", help="lock-step wait for each input before failing [default: 10]")
    add_bus_arguments(p)
    args = p.parse_args()
    try:
        cfg = RunConfig.load(args.config)
    except ConfigError as e:
        print(f"controller: {e}", file=sys.stderr)
        return 2
    if cfg.controller_kind != "pd":
        print(f"controller: {args.config} asks for controller.kind = {cfg.controller_kind!r}; this example flies PD only", file=sys.stderr)
        return 2
    try:
        ticks = fly(args, cfg)
    except Silent as e:
        print(f"controller: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    print(f"controller: {ticks} ticks answered", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
