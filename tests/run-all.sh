#!/usr/bin/env bash
# The whole test suite, from a fresh machine: installs what the tests need, builds every
# binary, then runs the Rust tests (unit, closed-loop, multi-process) and lints.
set -euo pipefail
cd "$(dirname "$0")/.."

as_root() { if [[ $(id -u) -eq 0 ]]; then "$@"; else sudo "$@"; fi; }

# Python side: the dataset must load with numpy/pandas in one call (tested from Rust).
if ! python3 -c "import numpy, pandas" 2>/dev/null; then
    python3 -m pip install --quiet --disable-pip-version-check "numpy>=1.26" "pandas>=2.1"
fi
# The training package and ONNX Runtime live in .venv (PyTorch, onnxruntime 1.31.1).
if ! python3 -m venv --help >/dev/null 2>&1 || ! python3 -c "import ensurepip" 2>/dev/null; then
    as_root apt-get update -qq && as_root apt-get install -y -qq python3-venv
fi
bash onnx/setup.sh
ORT_DYLIB_PATH="$(bash onnx/ort-dylib.sh)"
export ORT_DYLIB_PATH

# iceoryx2's own CLI, for the test that inspects a live run with it (tests/tests/inspect.rs);
# ~3 min of compiling once, the version the processes link.
if ! command -v iox2 >/dev/null 2>&1 && [[ ! -x "$HOME/.cargo/bin/iox2" ]]; then
    cargo install --quiet --locked iceoryx2-cli --version 0.10.0
fi

cargo fmt --all -- --check
cargo build --release --workspace --bins
cargo clippy --release --workspace --all-targets -- -D warnings
# The Touch driver's real path, linked against its own no-op HD symbols (no OpenHaptics here).
cargo clippy --release -p bilateral-touch --all-targets --features stub -- -D warnings
cargo test --release --workspace
# The trainer's own tests (tiny synthetic dataset; both training modes, export agreement).
bash onnx/run-tests.sh
# The dataset exporter's tests (LeRobot v3.0 / robomimic / ACT; synthetic sets, and real
# teleop and autonomous sets through `bilateral export`).
PYTHONPATH=dataset/python .venv/bin/python -m pytest -q -p no:cacheprovider dataset/python/tests
# The systemd units (installs systemd-analyze if missing).
bash deploy/verify.sh
