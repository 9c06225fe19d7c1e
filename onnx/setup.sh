#!/usr/bin/env bash
# Creates the repository's virtualenv (.venv at the repo root) and installs onnx/requirements.txt.
# Idempotent: a stamp inside .venv holds the hash of requirements.txt, so a re-run with nothing
# changed returns at once. Prints nothing unless it installs (then one line) or fails.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$(dirname "$here")/.venv"
requirements="$here/requirements.txt"
stamp="$venv/.bilateral-train-requirements.sha256"
python="${PYTHON:-python3}"

want="$(sha256sum "$requirements" | cut -d' ' -f1)"
if [[ -x "$venv/bin/python" && -f "$stamp" && "$(cat "$stamp")" == "$want" ]]; then
    exit 0
fi

if [[ ! -x "$venv/bin/python" ]]; then
    "$python" -m venv "$venv"
fi
echo "setup.sh: installing onnx/requirements.txt into $venv (torch pulls ~3 GB of CUDA wheels)" >&2
# No wheel cache: it would keep another ~3 GB on the disk the Rust build needs next. The install
# peaks at ~9 GiB (the downloads in $TMPDIR plus ~6 GiB unpacked), so a failure says how much
# room there was where.
log="$(mktemp)"
if ! "$venv/bin/python" -m pip install --disable-pip-version-check --quiet --no-cache-dir \
        -r "$requirements" >"$log" 2>&1; then
    cat "$log" >&2
    rm -f "$log"
    echo "setup.sh: pip install failed; it needs ~9 GiB free, and had:" >&2
    df -h "$venv" "${TMPDIR:-/tmp}" >&2 || true
    exit 1
fi
rm -f "$log"
echo "$want" >"$stamp"
