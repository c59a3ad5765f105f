#!/usr/bin/env bash
# recoat's inference engines side by side, in one go, on the paper's vehicle network (random
# weights): the network alone at batch 8 and 32 through ONNX Runtime's Python package, through
# `recoat predict`'s engines (native, onnxruntime) and `recoat predict` end to end on synthetic
# scenarios (agents per second, features and rasters included), then the criterion figures.
#
#   scripts/compare-engines.sh
#
# ONNX Runtime, once, in a virtual environment outside the repository:
#
#   python3 -m venv ~/venv-ort && ~/venv-ort/bin/pip install onnxruntime onnx numpy
#   export RECOAT_ORT_PYTHON=~/venv-ort/bin/python
#
# Environment:
#   RECOAT_ORT_PYTHON   the Python that has onnxruntime (default python3)
#   ORT_DYLIB_PATH      ONNX Runtime's library for recoat's engine (default: the one in
#                       RECOAT_ORT_PYTHON's onnxruntime package)
#   RECOAT_COMPARE_BENCHES  criterion's filter (default `vehicle`: the network alone and
#                       `Predictor` end to end; `vehicle/network` for the network alone)
#   CARGO_TARGET_DIR    as for cargo
set -euo pipefail
cd "$(dirname "$0")/.."
python=${RECOAT_ORT_PYTHON:-python3}
if [[ -z ${ORT_DYLIB_PATH:-} ]]; then
  ORT_DYLIB_PATH=$("$python" -c 'import onnxruntime, pathlib; print(next((pathlib.Path(onnxruntime.__file__).parent / "capi").glob("libonnxruntime.so*")))')
fi
export ORT_DYLIB_PATH

cargo build --release --locked
recoat="${CARGO_TARGET_DIR:-$PWD/target}/release/recoat"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# A paper-sized vehicle run (one step of training, so random weights) to export.
"$recoat" synth --out "$work/data" --scenarios 24 --seed 5 >/dev/null
"$recoat" config show vehicle | sed "s|data/womd/training|$work/data|; s|^validation = .*|validation = []|" >"$work/vehicle.toml"
"$recoat" train --config "$work/vehicle.toml" --out "$work/run" --max-steps 1 --batch-size 2 >/dev/null 2>&1 || true
"$recoat" export "$work/run" --onnx "$work/vehicle.onnx"

echo "== ONNX Runtime from Python, the network alone"
"$python" scripts/onnx-bench.py "$work/vehicle.onnx" --batches 8 32 --runs 10

echo "== recoat predict end to end ($(nproc) threads), 24 scenarios"
for engine in native onnxruntime; do
  for batch in 8 32; do
    start=$(date +%s%N)
    "$recoat" predict "$work/data" --models "$work/run" --fallback constant-velocity \
      --engine "$engine" --batch-size "$batch" --out "$work/$engine-$batch.jsonl" >"$work/out.txt" 2>/dev/null
    end=$(date +%s%N)
    agents=$(grep -o 'predicted [0-9]* agents' "$work/out.txt" | grep -o '[0-9]*')
    vehicles=$(grep -c '"agent_type":"vehicle"' "$work/$engine-$batch.jsonl" || true)
    ms=$(((end - start) / 1000000))
    echo "$engine batch $batch: $ms ms for $agents agents ($vehicles vehicles by the network, $((vehicles * 1000 / ms)) a second)"
  done
done

filter=${RECOAT_COMPARE_BENCHES:-vehicle}
echo "== criterion: cargo bench --bench predict -- $filter"
cargo bench --locked -p recoat-benches --bench predict -- "$filter" 2>&1 | grep -E "^vehicle|time:|thrpt:"
