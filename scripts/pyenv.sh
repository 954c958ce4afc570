# Sourced by scripts/test and the benchmark scripts: FLATFLOW_PYTHON names the interpreter of
# the project's one virtual environment (scripts/python_env: the Python client with its pinned
# PyPI dependencies, the reference MCAP reader `mcap` and `zstandard` among them), made once
# per machine under ~/.cache/flatflow.
FLATFLOW_PYTHON="$(scripts/python_env)"
export FLATFLOW_PYTHON
