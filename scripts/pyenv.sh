# Sourced by scripts/test: a Python virtual environment with the reference MCAP reader (PyPI
# `mcap`, zstd chunks through `zstandard`), for the logger-kill drill's public-reader check.
# Made once per machine under ~/.cache/flatflow; FLATFLOW_PYTHON names its interpreter.
flatflow_venv="${HOME:-/root}/.cache/flatflow/venv"
if ! "$flatflow_venv/bin/python" -c 'import mcap, zstandard' >/dev/null 2>&1; then
  python3 -m venv "$flatflow_venv"
  "$flatflow_venv/bin/pip" install --quiet --disable-pip-version-check 'mcap==1.6.0' 'zstandard>=0.22'
fi
export FLATFLOW_PYTHON="$flatflow_venv/bin/python"
unset flatflow_venv
