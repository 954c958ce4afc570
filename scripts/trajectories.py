#!/usr/bin/env python3
"""Writes seeded random trajectory files (config/trajectories/) on stdout.

    scripts/trajectories.py random NAME SEED VMIN VMAX [--waypoints 14] [--loops 3]
    scripts/trajectories.py unseen NAME SHAPE SEED VMIN VMAX [--time-scale S]

Flight volume: x in [-3.5, 3.5] m, y in [-3, 3] m, z in [1, 2] m, yaw in [-0.5, 0.5] rad.
Each segment's time is its length divided by a speed uniform in [VMIN, VMAX] m/s (at least
0.8 s). The file's description is completed by hand with the `flatflow trajectory check`
result (the line CHECK it holds).

random: a closed training trajectory (the broad training set) through --waypoints waypoints
uniform in the flight volume, each at least 1.5 m from the previous one, flown --loops times.
The shapes are random on purpose: they resemble no test trajectory, and the speed ranges set
how far the demands go past the vehicle's limits (measured with `flatflow trajectory check`,
recorded in the file).

unseen: one trajectory of the generalization set, shapes no model is trained on. SHAPE is one of
- tour:   a closed loop (flown once) through 8 to 10 waypoints uniform in the flight volume,
- spiral: an open helix of 1.5 to 2.5 turns around a random centre, the radius shrinking or
          growing between 0.8 and 3 m, climbing or descending between z = 1 and 2 m,
- open:   an open path of 8 to 10 waypoints, each 1.5 to 3 m from the previous, that ends far
          from where it starts.
A segment's time is also at least its height change / 0.4 m/s (else a short, steep segment
sets the whole file's pace), then multiplied by --time-scale (what `flatflow trajectory check
NAME --fit 0.9` asks for when the drawn speeds exceed the limits).
"""
import argparse
import math
import random

X, Y, Z = (-3.5, 3.5), (-3.0, 3.0), (1.0, 2.0)
VZ = 0.4  # m/s: mean climb rate of an unseen segment at most (the limit is 1 m/s at the peak)


def inside(q):
    return X[0] <= q[0] <= X[1] and Y[0] <= q[1] <= Y[1] and Z[0] <= q[2] <= Z[1]


def scattered(rng, n):
    """n waypoints uniform in the flight volume, each at least 1.5 m from the previous one."""
    pts = []
    while len(pts) < n:
        q = [rng.uniform(*X), rng.uniform(*Y), rng.uniform(*Z)]
        if not pts or math.dist(q, pts[-1]) >= 1.5:
            pts.append(q)
    return pts


def tour(rng):
    return scattered(rng, rng.randint(8, 10)), True


def spiral(rng):
    turns = rng.uniform(1.5, 2.5)
    r0, r1 = 3.0, rng.uniform(0.8, 1.2)
    if rng.random() < 0.5:
        r0, r1 = r1, r0
    z0, z1 = (1.0, 2.0) if rng.random() < 0.5 else (2.0, 1.0)
    sense = rng.choice([-1.0, 1.0])
    a0 = rng.uniform(0, 2 * math.pi)
    cx, cy = rng.uniform(-0.4, 0.4), rng.uniform(-0.1, 0.1)
    n = max(8, round(turns * 6))
    pts = []
    for i in range(n + 1):
        f = i / n
        r = r0 + (r1 - r0) * f
        a = a0 + sense * 2 * math.pi * turns * f
        # the flight volume is 6 m wide in y: squash the helix there
        pts.append([cx + r * math.cos(a), cy + 0.95 * r * math.sin(a), z0 + (z1 - z0) * f])
    return pts, False


def open_path(rng):
    n = rng.randint(8, 10)
    while True:
        pts = [[rng.uniform(*X), rng.uniform(*Y), rng.uniform(*Z)]]
        tries = 0
        while len(pts) < n and tries < 1000:
            tries += 1
            d, a = rng.uniform(1.5, 3.0), rng.uniform(0, 2 * math.pi)
            q = [pts[-1][0] + d * math.cos(a), pts[-1][1] + d * math.sin(a), rng.uniform(*Z)]
            if inside(q):
                pts.append(q)
        if len(pts) == n and math.dist(pts[0][:2], pts[-1][:2]) >= 3.0:
            return pts, False


SHAPES = {"tour": tour, "spiral": spiral, "open": open_path}
WHAT = {
    "tour": "a closed tour through {n} random waypoints, flown once",
    "spiral": "an open helix through {n} waypoints",
    "open": "an open path through {n} random waypoints",
}


def write(name, description, closed, loops, pts, yaw, times):
    """Prints the trajectory file: `description` is its lines up to the command's."""
    print(f'name = "{name}"')
    print('description = """')
    for line in description:
        print(line)
    print("CHECK")
    print('"""')
    print(f"closed = {'true' if closed else 'false'}")
    print(f"loops = {loops}")
    print("# x, y, z")
    print("waypoints_m = [")
    for q in pts:
        print(f"    [{q[0]:.3f}, {q[1]:.3f}, {q[2]:.3f}],")
    print("]")
    print("yaw_rad = [" + ", ".join(f"{y:.3f}" for y in yaw) + "]")
    print("segment_times_s = [" + ", ".join(f"{t:.2f}" for t in times) + "]")


def random_file(a):
    rng = random.Random(a.seed)
    pts = scattered(rng, a.waypoints)
    yaw = [rng.uniform(-0.5, 0.5) for _ in pts]
    times = []
    for i, q in enumerate(pts):
        d = math.dist(q, pts[(i + 1) % len(pts)])
        times.append(max(0.8, d / rng.uniform(a.vmin, a.vmax)))
    cmd = (
        f"scripts/trajectories.py random {a.name} {a.seed} {a.vmin} {a.vmax}"
        f" --waypoints {a.waypoints} --loops {a.loops}"
    )
    description = [
        f"Broad training trajectory (random, seed {a.seed}): {a.waypoints} waypoints drawn uniformly in the",
        f"flight volume, segment speeds uniform in [{a.vmin}, {a.vmax}] m/s. Written by",
        f"`{cmd}`.",
    ]
    write(a.name, description, True, a.loops, pts, yaw, times)


def unseen_file(a):
    rng = random.Random(a.seed)
    pts, closed = SHAPES[a.shape](rng)
    yaw = [rng.uniform(-0.5, 0.5) for _ in pts]
    segments = len(pts) if closed else len(pts) - 1
    times = []
    for i in range(segments):
        q = pts[(i + 1) % len(pts)]
        d, dz = math.dist(pts[i], q), abs(q[2] - pts[i][2])
        times.append(a.time_scale * max(0.8, d / rng.uniform(a.vmin, a.vmax), dz / VZ))
    cmd = f"scripts/trajectories.py unseen {a.name} {a.shape} {a.seed} {a.vmin} {a.vmax}"
    if a.time_scale != 1.0:
        cmd += f" --time-scale {a.time_scale}"
    description = [
        f"Generalization set (never trained or tuned on): {WHAT[a.shape].format(n=len(pts))},",
        f"seed {a.seed}, segment speeds uniform in [{a.vmin}, {a.vmax}] m/s. Written by",
        f"`{cmd}`.",
    ]
    write(a.name, description, closed, 1, pts, yaw, times)


def main():
    p = argparse.ArgumentParser(description="Writes a seeded random trajectory file on stdout.")
    sub = p.add_subparsers(dest="kind", required=True)
    r = sub.add_parser("random", help="a closed training trajectory (the broad training set)")
    r.add_argument("name")
    r.add_argument("seed", type=int)
    r.add_argument("vmin", type=float)
    r.add_argument("vmax", type=float)
    r.add_argument("--waypoints", type=int, default=14)
    r.add_argument("--loops", type=int, default=3)
    r.set_defaults(write=random_file)
    u = sub.add_parser("unseen", help="one trajectory of the generalization set")
    u.add_argument("name")
    u.add_argument("shape", choices=sorted(SHAPES))
    u.add_argument("seed", type=int)
    u.add_argument("vmin", type=float)
    u.add_argument("vmax", type=float)
    u.add_argument("--time-scale", type=float, default=1.0)
    u.set_defaults(write=unseen_file)
    a = p.parse_args()
    a.write(a)


if __name__ == "__main__":
    main()
