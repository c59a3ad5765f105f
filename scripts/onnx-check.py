#!/usr/bin/env python3
"""Checks graphs that `recoat export` wrote against ONNX Runtime itself.

Usage: onnx-check.py DIR...

Each DIR holds `model.onnx` and `case.json`, which names the inputs and recoat's outputs for
them as raw little-endian float32 files beside it:
  {"inputs": {"history": {"shape": [3, 10, 5], "file": "history.f32"}, ...},
   "outputs": {"trajectories": {...}, "probabilities": {...}}}
For each: `onnx.checker.check_model(full_check=True)` passes, and ONNX Runtime (CPU) gives each
output within 1e-4 of its largest absolute value. Prints one line per case; exit 1 on a failure.
The integration tests (tests/integration/onnx.rs) write the cases and run this with the Python
that RECOAT_ONNX_PYTHON names.
"""

import json
import pathlib
import sys

import numpy as np
import onnx
import onnxruntime

TOLERANCE = 1e-4


def read(directory, entry):
    data = np.fromfile(directory / entry["file"], dtype="<f4")
    return data.reshape(entry["shape"])


def check(directory):
    case = json.loads((directory / "case.json").read_text())
    model_path = directory / "model.onnx"
    onnx.checker.check_model(onnx.load(str(model_path)), full_check=True)
    session = onnxruntime.InferenceSession(
        str(model_path), providers=["CPUExecutionProvider"]
    )
    declared = {i.name for i in session.get_inputs()}
    feeds = {
        name: read(directory, entry)
        for name, entry in case["inputs"].items()
        if name in declared
    }
    missing = declared - feeds.keys()
    if missing:
        return f"graph inputs without data: {sorted(missing)}"
    names = list(case["outputs"])
    got = dict(zip(names, session.run(names, feeds)))
    report = []
    for name in names:
        expected = read(directory, case["outputs"][name])
        if got[name].shape != expected.shape:
            return f"{name}: shape {got[name].shape}, recoat's {expected.shape}"
        scale = float(np.abs(expected).max())
        difference = float(np.abs(got[name] - expected).max())
        if not difference <= TOLERANCE * scale:
            return f"{name}: differs by {difference:.3e}, largest value {scale:.3e}"
        report.append(f"{name} {difference:.1e} of {scale:.2e}")
    print(f"{directory.name}: ok ({', '.join(report)})")
    return None


def main():
    failures = 0
    for argument in sys.argv[1:]:
        directory = pathlib.Path(argument)
        problem = check(directory)
        if problem:
            print(f"{directory.name}: FAILED: {problem}")
            failures += 1
    print(f"onnx {onnx.__version__}, onnxruntime {onnxruntime.__version__}")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
