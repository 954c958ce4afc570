#!/usr/bin/env python3
"""Writes a closed training trajectory through seeded random waypoints (the broad training set).

    scripts/random_trajectory.py NAME SEED VMIN VMAX [--waypoints 14] [--loops 3]

Waypoints are uniform in the flight volume (x in [-3.5, 3.5] m, y in [-3, 3] m, z in [1, 2] m,
yaw in [-0.5, 0.5] rad), each at least 1.5 m from the previous one; each segment's time is its
length divided by a speed drawn uniformly from [VMIN, VMAX] m/s (at least 0.8 s). The shapes are
random on purpose: they resemble no test trajectory, and the speed ranges set how far the demands
go past the vehicle's limits (measured with `flatflow trajectory check`, recorded in the file).
"""
import argparse
import math
import random


def main():
    p = argparse.ArgumentParser()
    p.add_argument("name")
    p.add_argument("seed", type=int)
    p.add_argument("vmin", type=float)
    p.add_argument("vmax", type=float)
    p.add_argument("--waypoints", type=int, default=14)
    p.add_argument("--loops", type=int, default=3)
    a = p.parse_args()
    rng = random.Random(a.seed)
    pts = []
    while len(pts) < a.waypoints:
        q = [rng.uniform(-3.5, 3.5), rng.uniform(-3.0, 3.0), rng.uniform(1.0, 2.0)]
        if not pts or math.dist(q, pts[-1]) >= 1.5:
            pts.append(q)
    yaw = [rng.uniform(-0.5, 0.5) for _ in pts]
    times = []
    for i, q in enumerate(pts):
        d = math.dist(q, pts[(i + 1) % len(pts)])
        times.append(max(0.8, d / rng.uniform(a.vmin, a.vmax)))
    cmd = f"scripts/random_trajectory.py {a.name} {a.seed} {a.vmin} {a.vmax} --waypoints {a.waypoints} --loops {a.loops}"
    print(f'name = "{a.name}"')
    print('description = """')
    print(f"Broad training trajectory (random, seed {a.seed}): {a.waypoints} waypoints drawn uniformly in the")
    print(f"flight volume, segment speeds uniform in [{a.vmin}, {a.vmax}] m/s. Written by")
    print(f"`{cmd}`.")
    print("CHECK")
    print('"""')
    print("closed = true")
    print(f"loops = {a.loops}")
    print("# x, y, z")
    print("waypoints_m = [")
    for q in pts:
        print(f"    [{q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f}],")
    print("]")
    print("yaw_rad = [" + ", ".join(f"{y:.3f}" for y in yaw) + "]")
    print("segment_times_s = [" + ", ".join(f"{t:.2f}" for t in times) + "]")


if __name__ == "__main__":
    main()
