#!/usr/bin/env bash
# The whole test suite: Rust (fmt, clippy, tests) and Python (the pip-installed package, pytest).
# Usage: scripts/test.sh            (from a fresh clone; installs what it needs)
# Env:   ARCADE_VENV=DIR            where the Python environment goes (default .venv)
#        ARCADE_SKIP_LINT=1         skip fmt/clippy (faster local runs)
#        ARCADE_CLI=FILE            the arcade-cli binary the end-to-end tests run (default: the one
#                                   `cargo test` built)
#        ARCADE_WRITE_SAMPLE_DATASET=FILE  the write_sample_dataset example the MCAP reader tests
#                                   run (default: the one `cargo test` built)
set -euo pipefail
cd "$(dirname "$0")/.."

# Each stage's wall time, so a slow CI run shows where its time went.
stage_start=$SECONDS
stage() {
    echo "== $1 (at $SECONDS s; the stage before took $((SECONDS - stage_start)) s)"
    stage_start=$SECONDS
}

if ! command -v cargo >/dev/null 2>&1; then
    echo "error: cargo not found: install Rust (https://rustup.rs) 1.89 or newer" >&2
    exit 2
fi

if [ "${ARCADE_SKIP_LINT:-0}" != 1 ]; then
    stage "cargo fmt --check"
    cargo fmt --all --check
    stage "cargo clippy -D warnings"
    cargo clippy --workspace --all-targets --locked -- -D warnings
fi

stage "cargo test"
cargo test --workspace --exclude arcade-py --locked

# The end-to-end tests run the CLI and an example that `cargo test` just built. Building them again
# with `cargo build -p arcade-cli` or `cargo run -p arcade-core` would resolve the dependencies'
# features for that one package (serde, zerocopy and either differ from the workspace's with its
# dev-dependencies) and compile much of the graph a second time.
target_dir="$(cargo metadata --format-version 1 --no-deps --locked |
    python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')"
if [ -z "${ARCADE_CLI:-}" ] && [ -x "$target_dir/debug/arcade-cli" ]; then
    export ARCADE_CLI="$target_dir/debug/arcade-cli"
fi
if [ -z "${ARCADE_WRITE_SAMPLE_DATASET:-}" ] && [ -x "$target_dir/debug/examples/write_sample_dataset" ]; then
    export ARCADE_WRITE_SAMPLE_DATASET="$target_dir/debug/examples/write_sample_dataset"
fi

stage "Python package (pip install '.[test]')"
venv="${ARCADE_VENV:-.venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
# Large wheels (torch pulls ~5 GB of CUDA libraries from PyPI) sometimes lose their connection half
# way: resume each download many times, and retry the whole install a few times (finished wheels
# stay in pip's cache, so a retry only fetches what is missing).
pip_install() {
    local attempt
    for attempt in 1 2 3 4; do
        if "$venv/bin/python" -m pip install --quiet --timeout 60 --resume-retries 30 "$@"; then
            return 0
        fi
        echo "pip install failed (attempt $attempt of 4); retrying" >&2
        sleep 5
    done
    echo "error: pip install $* failed 4 times" >&2
    return 1
}
"$venv/bin/python" -m pip install --quiet --upgrade pip
pip_install ".[test]"

stage "pytest"
# Run from outside the source tree so the installed package is the one tested.
"$venv/bin/python" -m pytest -q -p no:cacheprovider --durations=15 --rootdir . python/tests tests "$@"
stage "done"
