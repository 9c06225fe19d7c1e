#!/usr/bin/env bash
# The whole test suite, from a fresh machine: installs what the tests need, builds every
# binary, then runs the Rust tests (unit, closed-loop, multi-process) and lints.
set -euo pipefail
cd "$(dirname "$0")/.."

# Python side: the dataset must load with numpy/pandas in one call (tested from Rust).
if ! python3 -c "import numpy, pandas" 2>/dev/null; then
    python3 -m pip install --quiet --disable-pip-version-check "numpy>=1.26" "pandas>=2.1"
fi

cargo fmt --all -- --check
cargo build --release --workspace --bins
cargo clippy --release --workspace --all-targets -- -D warnings
cargo test --release --workspace
