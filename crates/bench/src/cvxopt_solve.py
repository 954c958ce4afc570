"""Solves a QP with CVXOPT (the paper's solver) N times, timing each solve:
min 1/2 x'Px + q'x  s.t.  Gx <= h, from a JSON file of P, q, G, h (matrices as lists of rows).
Prints JSON: CVXOPT's version, the status and objective of the last solve, every solve's time
in microseconds. `flatflow bench cvxopt` writes the QP and runs this (embedded in the binary).

Usage: python cvxopt_solve.py QP_JSON N
"""
import json
import sys
import time

import cvxopt
from cvxopt import matrix, solvers

qp = json.load(open(sys.argv[1]))
n = int(sys.argv[2])
# cvxopt builds a matrix from a list of columns: the rows given are transposed.
P, q = matrix(qp["P"]).T, matrix(qp["q"])
G, h = matrix(qp["G"]).T, matrix(qp["h"])
solvers.options["show_progress"] = False
solvers.options["abstol"] = 1e-8
solvers.options["reltol"] = 1e-8
times_us, sol = [], None
for _ in range(n):
    t0 = time.perf_counter()
    sol = solvers.qp(P, q, G, h)
    times_us.append((time.perf_counter() - t0) * 1e6)
print(json.dumps({
    "version": cvxopt.__version__,
    "status": sol["status"],
    "objective": sol["primal objective"],
    "times_us": times_us,
}))
