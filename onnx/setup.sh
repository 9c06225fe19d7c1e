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
# uv, not pip, installs them: it unpacks each wheel as it downloads it, so the disk peaks at
# the installed size (5.8 GiB, measured) where pip keeps every download (~3 GB of wheels)
# beside the unpacked files until the end; a CI disk ran out under pip. No cache: it would keep another
# copy on the disk the Rust build needs next. A failure says how much room there was where.
log="$(mktemp)"
if ! { "$venv/bin/python" -m pip install --disable-pip-version-check --quiet --no-cache-dir \
           "uv==0.13.15" &&
       "$venv/bin/python" -m uv pip install --quiet --no-cache --python "$venv/bin/python" \
           -r "$requirements"; } >"$log" 2>&1; then
    cat "$log" >&2
    rm -f "$log"
    echo "setup.sh: installing the requirements failed; it needs ~6 GiB free, and had:" >&2
    df -h "$venv" "${TMPDIR:-/tmp}" >&2 || true
    exit 1
fi
rm -f "$log"
echo "$want" >"$stamp"
