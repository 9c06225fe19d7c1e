#!/usr/bin/env bash
# Prints the absolute path of the ONNX Runtime shared library inside the installed onnxruntime
# wheel, for the Rust side's ORT_DYLIB_PATH:  export ORT_DYLIB_PATH="$(onnx/ort-dylib.sh)"
# Runs setup.sh first (a no-op once installed).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
"$here/setup.sh"
exec "$(dirname "$here")/.venv/bin/python" - <<'PY'
import pathlib
import sys

import onnxruntime

capi = pathlib.Path(onnxruntime.__file__).resolve().parent / "capi"
library = capi / f"libonnxruntime.so.{onnxruntime.__version__}"
if not library.is_file():
    sys.exit(f"ort-dylib.sh: {library} not found (onnxruntime {onnxruntime.__version__})")
print(library)
PY
