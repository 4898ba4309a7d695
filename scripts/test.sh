#!/usr/bin/env bash
# The whole test suite: Rust (fmt, clippy, tests) and Python (the pip-installed package, pytest).
# Usage: scripts/test.sh            (from a fresh clone; installs what it needs)
# Env:   ARCADE_VENV=DIR            where the Python environment goes (default .venv)
#        ARCADE_SKIP_LINT=1         skip fmt/clippy (faster local runs)
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
    echo "error: cargo not found: install Rust (https://rustup.rs) 1.89 or newer" >&2
    exit 2
fi

if [ "${ARCADE_SKIP_LINT:-0}" != 1 ]; then
    echo "== cargo fmt --check"
    cargo fmt --all --check
    echo "== cargo clippy -D warnings"
    cargo clippy --workspace --all-targets --locked -- -D warnings
fi

echo "== cargo test"
cargo test --workspace --exclude arcade-py --locked

echo "== Python package (pip install '.[test]')"
venv="${ARCADE_VENV:-.venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet ".[test]"

echo "== pytest"
# Run from outside the source tree so the installed package is the one tested.
"$venv/bin/python" -m pytest -q -p no:cacheprovider --rootdir . python/tests tests "$@"
