#!/usr/bin/env bash
# CVXOPT (the paper's QP solver) on the identical single-axis QP that
# `cargo bench -p flatflow-core --bench core -- axis_qp` times for Clarabel.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
venv="${FLATFLOW_VENV:-$HOME/.cache/flatflow/venv}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import cvxopt" 2>/dev/null || "$venv/bin/pip" install --quiet cvxopt
cargo run --quiet --release -p flatflow-core --example export_qp > "$CARGO_TARGET_DIR/axis_qp.json"
"$venv/bin/python" scripts/bench_cvxopt.py "$CARGO_TARGET_DIR/axis_qp.json" "${1:-2000}"
