#!/usr/bin/env bash
# GPU check, for a machine with one or more GPUs (on a CPU-only machine it runs what it can:
# wgpu through Mesa's lavapipe, and the throughput of the tiny model on the CPU).
#
#   1. builds recoat, with Burn's CUDA backend (`--features cuda`) where an NVIDIA driver is
#      present, and lists the devices;
#   2. forward/backward parity of wgpu and CUDA against the CPU on a small batch, and one
#      data-parallel step on two CUDA devices (Burn's all-reduce, then the gather) against one
#      device over the whole batch;
#   3. the training throughput of the paper's config at batch 32 on one GPU and, with two or
#      more, on all of them (the batch split across them), with the scaling efficiency;
#   4. the same network's training step in PyTorch on CUDA (scripts/torch_reference.py, with the
#      Python of RECOAT_TORCH_PYTHON, default python3) and the ratio of the two throughputs.
#
# Usage: scripts/gpu-check.sh
#   RECOAT_GPU_CHECK_CONFIG  model to time: paper (default on GPUs), tiny (default on a CPU) or
#                            a training config file
#   RECOAT_GPU_CHECK_BATCH   examples per training step over all devices (default 32)
# The lines under "figures" at the end are what to report; the log is in target/gpu-check.log.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p target
log=target/gpu-check.log
exec > >(tee "$log") 2>&1

# Burn's default device (where a loaded optimiser state lands) is the CPU, as in the binary.
export BURN_DEVICE=flex
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
  XDG_RUNTIME_DIR="$(mktemp -d)"
  chmod 700 "$XDG_RUNTIME_DIR"
  export XDG_RUNTIME_DIR
fi

features=()
if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
  nvidia-smi -L
  features=(--features cuda)
fi

# `cargo SUBCOMMAND` with the features ("${features[@]}" of an empty array is an error under
# `set -u` in bash before 4.4).
cargo_with_features() {
  local subcommand=$1
  shift
  cargo "$subcommand" ${features[@]+"${features[@]}"} "$@"
}

echo "== build ${features[*]:-(default features)}"
cargo_with_features build --release
echo "== devices"
./target/release/recoat devices | tee /tmp/recoat-devices.$$

echo "== parity with the CPU, and data-parallel steps on CUDA"
cargo_with_features test --release --test integration -- scale:: --ignored --nocapture --test-threads 1

# The devices to time: CUDA GPUs, else wgpu adapters that are not a CPU rasteriser, else the CPU.
mapfile -t gpus < <(awk '$1 ~ /^cuda:[0-9]+$/ {print $1}' /tmp/recoat-devices.$$)
if [ "${#gpus[@]}" -eq 0 ]; then
  mapfile -t gpus < <(awk '$1 ~ /^wgpu:[0-9]+$/ && !/llvmpipe|lavapipe|SwiftShader/ {print $1}' /tmp/recoat-devices.$$)
fi
rm -f /tmp/recoat-devices.$$
if [ "${#gpus[@]}" -eq 0 ]; then
  echo "no GPU found: timing the CPU"
  lists="cpu"
  config="${RECOAT_GPU_CHECK_CONFIG:-tiny}"
else
  lists="${gpus[0]}"
  if [ "${#gpus[@]}" -ge 2 ]; then
    lists="$lists;$(IFS=,; echo "${gpus[*]}")"
  fi
  config="${RECOAT_GPU_CHECK_CONFIG:-paper}"
fi

echo "== training throughput: config $config, devices $lists"
RECOAT_BENCH_DEVICES="$lists" RECOAT_BENCH_CONFIG="$config" \
  RECOAT_BENCH_BATCH="${RECOAT_GPU_CHECK_BATCH:-32}" \
  cargo_with_features bench --bench scale -- train

# The same network in PyTorch on CUDA (scripts/torch_reference.py), so the first GPU run gives
# recoat's training-throughput ratio there too.
torch_python=${RECOAT_TORCH_PYTHON:-python3}
case "$config" in
  paper) torch_config=configs/vehicle.toml ;;
  tiny) torch_config=configs/tiny.toml ;;
  *) torch_config=$config ;;
esac
if [ "${#features[@]}" -gt 0 ] &&
  "$torch_python" -c 'import sys, torch; sys.exit(not torch.cuda.is_available())' 2>/dev/null; then
  echo "== PyTorch on CUDA: $torch_config, batch ${RECOAT_GPU_CHECK_BATCH:-32}"
  "$torch_python" scripts/torch_reference.py --config "$torch_config" --device cuda \
    --batches "${RECOAT_GPU_CHECK_BATCH:-32}" --runs 5 --label torch-cuda
else
  echo "skipped PyTorch on CUDA: no NVIDIA GPU, or no PyTorch with CUDA in $torch_python (pip install torch into a venv, then RECOAT_TORCH_PYTHON=venv/bin/python)"
fi

echo "== figures"
# Read in full before printing: the output goes to the log being read. The test harness may
# print its own words first on the same line.
figures=$(grep -oE '(scale: .*|parity [a-z]+ vs .*|loss .* gradients .*|(AllReduce|Gather): weights .*|skipped.*|result side=torch-cuda .*)' "$log" || true)
echo "$figures"
# recoat on one device against PyTorch's training step, both in examples per second.
echo "$figures" | awk '
  /^scale: train devices=[^ ,;]+ / { sub(/.*: /, ""); recoat = $1 + 0 }
  /^result side=torch-cuda what=train_step/ {
    for (i = 1; i <= NF; i++) { split($i, kv, "="); f[kv[1]] = kv[2] }
    torch = f["batch"] * 1000 / f["median_ms"]
  }
  END {
    if (recoat > 0 && torch > 0)
      printf "training throughput, one GPU: recoat %.1f examples/s, PyTorch %.1f: recoat/PyTorch %.2f\n", recoat, torch, recoat / torch
  }'

