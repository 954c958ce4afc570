# Sourced by the scripts: one target directory outside the clone, reused by every checkout
# (CI clones afresh each time; rebuilding zenoh/iceoryx2/clarabel from nothing takes minutes).
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-${HOME:-/root}/.cache/flatflow/target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
if ! command -v cargo >/dev/null 2>&1 && [ -x "${HOME:-/root}/.cargo/bin/cargo" ]; then
  export PATH="${HOME:-/root}/.cargo/bin:$PATH"
fi
