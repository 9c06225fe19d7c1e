#!/usr/bin/env bash
# Sets up .venv (a no-op once installed) and runs the onnx/ tests quietly; exits with pytest's code.
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
"$here/setup.sh" || exit 1
cd "$here" || exit 1
exec ../.venv/bin/python -m pytest -q -p no:cacheprovider tests "$@"
