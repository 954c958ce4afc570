#!/usr/bin/env python3
"""Solves the exported single-axis FMPC QP with CVXOPT (the paper's solver), timing it.

Usage: scripts/bench_cvxopt.sh (installs cvxopt into a venv, exports the QP, runs this).
Prints the median and p90 solve time over N solves and checks the objective against
Clarabel's.
"""
import json, sys, time, statistics
import cvxopt
from cvxopt import matrix, solvers

qp = json.load(open(sys.argv[1]))
n_runs = int(sys.argv[2]) if len(sys.argv) > 2 else 2000
P, q = matrix(qp["P"]).T, matrix(qp["q"])
G, h = matrix(qp["G"]).T, matrix(qp["h"])
solvers.options["show_progress"] = False
solvers.options["abstol"] = 1e-8
solvers.options["reltol"] = 1e-8
times, sol = [], None
for _ in range(n_runs):
    t0 = time.perf_counter()
    sol = solvers.qp(P, q, G, h)
    times.append(time.perf_counter() - t0)
times.sort()
print(json.dumps({
    "cvxopt_version": cvxopt.__version__,
    "status": sol["status"],
    "objective": sol["primal objective"],
    "clarabel_objective": qp["clarabel_objective"],
    "median_us": statistics.median(times) * 1e6,
    "p90_us": times[int(0.9 * len(times))] * 1e6,
    "runs": n_runs,
}, indent=1))
