#!/usr/bin/env bash
# recoat (Burn's flex CPU backend, or its LibTorch one) against PyTorch on the same machine, in one go: the paper's
# network of configs/vehicle.toml, inference forward (eval mode, no grad), prediction forward (the
# same with the batch norms folded into the convolutions, as `recoat predict` runs it) and
# training step (forward, loss, backward, Nadam) at batch 8 and 32, then a table of the medians,
# their ratio and the agents (examples) per second they make.
#
#   scripts/compare-torch.sh
#
# PyTorch, once, in a virtual environment outside the repository (PyPI's wheel; on Linux it
# pulls NVIDIA's CUDA libraries too, about 5 GiB, which the CPU run does not use; numpy only
# silences a warning):
#
#   python3 -m venv ~/venv-torch && ~/venv-torch/bin/pip install torch numpy
#   export RECOAT_TORCH_PYTHON=~/venv-torch/bin/python
#
# Environment:
#   RECOAT_TORCH_PYTHON     the Python that has torch (default /work/venv-torch/bin/python if it
#                           exists, else python3)
#   RECOAT_COMPARE_BATCHES  comma-separated batch sizes (default 8,32)
#   RECOAT_COMPARE_RUNS     timed runs per figure, the median is reported (default 3)
#   RECOAT_COMPARE_WARMUP   untimed runs before them (default 1)
#   RECOAT_COMPARE_CONFIG   training config both sides build the network from
#                           (default configs/vehicle.toml)
#   RECOAT_COMPARE_DEVICE   recoat's device: cpu (default, flex) or libtorch, which builds the
#                           benchmark with the `libtorch` feature and so needs the PyTorch that
#                           tch expects (`source scripts/libtorch-env.sh VENV` first; the PyTorch
#                           side then defaults to that venv's Python, the same libtorch)
#   RECOAT_COMPARE_PASSIVE  1 (default): also time PyTorch with OMP_WAIT_POLICY=PASSIVE, a column
#                           of its own; 0: only with libgomp's default (spinning idle threads)
#   RECOAT_ORT_PYTHON       a Python that has onnxruntime (default: RECOAT_TORCH_PYTHON's, if it
#                           has): the prediction network, exported by recoat to ONNX, timed
#                           in ONNX Runtime too, a column of its own on the predict rows (the
#                           same network, random weights; `pip install onnxruntime` in the venv)
#   RECOAT_COMPARE_CRITERION=1  also run `cargo bench --bench model -- paper` (criterion; the
#                           paper's network at batch 8 only, with Adam) as a cross-check
#   CARGO_TARGET_DIR        as for cargo
#
# Both sides use every core this process may use: flex through rayon's default pool, PyTorch
# through torch.set_num_threads. PyTorch runs twice: with OMP_WAIT_POLICY unset, as a user gets
# it, and with OMP_WAIT_POLICY=PASSIVE (idle OpenMP threads sleep at once instead of spinning):
# on a 2-core machine that other processes keep busy, that alone made PyTorch's batch-8 figures
# two to three times faster, presumably because spinning threads compete for the cores with the
# threads that have work. The sides alternate per batch size
# (recoat, PyTorch, PyTorch passive), so that the figures compared were taken minutes apart;
# the load average is printed with each, since another process slows every side down. Nothing
# in `cargo test` uses this.
set -euo pipefail
cd "$(dirname "$0")/.."

python=${RECOAT_TORCH_PYTHON:-}
[[ -z $python && ${RECOAT_COMPARE_DEVICE:-cpu} = libtorch ]] && python=$(command -v python3)
if [[ -z $python ]]; then
  python=/work/venv-torch/bin/python
  [[ -x $python ]] || python=python3
fi
if ! "$python" -c 'import torch' 2>/dev/null; then
  echo "error: $python cannot import torch; see the top of $0 for the install" >&2
  exit 2
fi

ort_python=${RECOAT_ORT_PYTHON:-$python}
if ! "$ort_python" -c 'import onnxruntime' 2>/dev/null; then
  echo "note: $ort_python cannot import onnxruntime: no ONNX Runtime column" >&2
  ort_python=
fi

batches=${RECOAT_COMPARE_BATCHES:-8,32}
export RECOAT_COMPARE_RUNS=${RECOAT_COMPARE_RUNS:-3}
export RECOAT_COMPARE_WARMUP=${RECOAT_COMPARE_WARMUP:-1}
config=${RECOAT_COMPARE_CONFIG:-configs/vehicle.toml}
export RECOAT_COMPARE_CONFIG=$PWD/$config
[[ $config = /* ]] && RECOAT_COMPARE_CONFIG=$config

log=$(mktemp -d)
trap 'rm -rf "$log"' EXIT
load() { cut -d' ' -f1-3 /proc/loadavg; }

export RECOAT_COMPARE_DEVICE=${RECOAT_COMPARE_DEVICE:-cpu}
features=()
[[ $RECOAT_COMPARE_DEVICE = libtorch ]] && features=(-p recoat-benches --features libtorch)
bench() { cargo bench "${features[@]}" --bench torch_compare "$@"; }

echo "building the benchmark (not timed)..." >&2
bench --no-run 2>"$log/build" || { cat "$log/build" >&2; exit 1; }

for batch in ${batches//,/ }; do
  echo "batch $batch: recoat (load $(load))..." >&2
  echo "load side=recoat batch=$batch before=\"$(load)\"" >>"$log/results"
  RECOAT_COMPARE_BATCHES=$batch RECOAT_COMPARE_ONNX=${ort_python:+$log/network.onnx} \
    bench 2>>"$log/build" | tee -a "$log/results" | grep '^result' >&2
  if [[ -n $ort_python ]]; then
    echo "batch $batch: ONNX Runtime (load $(load))..." >&2
    echo "load side=onnxruntime batch=$batch before=\"$(load)\"" >>"$log/results"
    "$ort_python" scripts/onnx-bench.py "$log/network.onnx" --batches "$batch" --result-lines \
      --runs "$RECOAT_COMPARE_RUNS" --warmup "$RECOAT_COMPARE_WARMUP" \
      | tee -a "$log/results" | grep '^result' >&2
  fi
  torch_sides=(torch)
  [[ ${RECOAT_COMPARE_PASSIVE:-1} = 1 ]] && torch_sides+=(torch_passive)
  for side in "${torch_sides[@]}"; do
    policy=(env -u OMP_WAIT_POLICY) what="OMP_WAIT_POLICY unset"
    [[ $side = torch_passive ]] && policy=(env OMP_WAIT_POLICY=PASSIVE) what=${policy[1]}
    echo "batch $batch: PyTorch, $what (load $(load))..." >&2
    echo "load side=$side batch=$batch before=\"$(load)\"" >>"$log/results"
    "${policy[@]}" "$python" -W ignore scripts/torch_reference.py \
      --config "$RECOAT_COMPARE_CONFIG" --batches "$batch" --label "$side" \
      --runs "$RECOAT_COMPARE_RUNS" --warmup "$RECOAT_COMPARE_WARMUP" \
      | tee -a "$log/results" | grep '^result' >&2
  done
done
echo "load side=end batch=0 before=\"$(load)\"" >>"$log/results"

if [[ ${RECOAT_COMPARE_CRITERION:-0} = 1 ]]; then
  echo "criterion cross-check: cargo bench --bench model -- paper (load $(load))..." >&2
  cargo bench --bench model -- paper 2>>"$log/build" \
    | grep -E '^paper|time:' >"$log/criterion" || true
fi

cpu=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
cores=$(nproc)
torch_version=$("$python" -c 'import torch; print(torch.__version__)' 2>/dev/null)
burn_version=$(sed -n '/^name = "burn"$/{n;s/^version = "\(.*\)"/\1/p}' Cargo.lock | head -1)

echo
echo "machine: $cpu, $cores cores ($(uname -m)); config: $config"
backend=flex
[[ $RECOAT_COMPARE_DEVICE = libtorch ]] && backend="LibTorch $(python3 -c 'import torch; print(torch.__version__)' 2>/dev/null)"
echo "recoat: Burn $burn_version, $backend backend; PyTorch $torch_version (CPU)"
[[ -n $ort_python ]] && echo "ONNX Runtime $("$ort_python" -c 'import onnxruntime; print(onnxruntime.__version__)') (CPU provider, its default threads), on the graph \`recoat export\` writes"
echo "runs: median of $RECOAT_COMPARE_RUNS after $RECOAT_COMPARE_WARMUP warm-up, per figure"
awk '
  function field(line, key,    n, parts, i) {
    n = split(line, parts, " ")
    for (i = 1; i <= n; i++)
      if (index(parts[i], key "=") == 1) return substr(parts[i], length(key) + 2)
    return ""
  }
  # Agents (examples) per second of a batch of b taking ms milliseconds.
  function per_second(b, ms) { return (ms != "" && ms > 0) ? sprintf("%.1f", b * 1000 / ms) : "-" }
  /^params side=recoat/ { recoat_params = field($0, "num_params") }
  /^params side=torch/ {
    torch_trainable = field($0, "trainable")
    torch_burn = field($0, "with_bn_running_stats")
  }
  /^load / {
    side = field($0, "side"); b = field($0, "batch")
    sub(/^[^"]*"/, ""); sub(/"$/, ""); loads[side, b] = $0
  }
  /^result / {
    key = field($0, "what") SUBSEP field($0, "batch")
    ms[field($0, "side"), key] = field($0, "median_ms")
    threads[field($0, "side")] = field($0, "threads")
    if (!(key in seen)) { seen[key] = 1; order[++n] = key }
  }
  END {
    printf "threads: recoat %s, PyTorch %s\n", threads["recoat"], threads["torch"]
    same = (torch_burn == recoat_params ? "equal" : "DIFFERENT")
    printf "parameters: recoat %s (Burn num_params: trainable + batch-norm running mean/var);", \
      recoat_params
    printf " PyTorch %s trainable, %s counted as Burn does (%s)\n", torch_trainable, \
      torch_burn, same
    print ""
    passive = ("torch_passive" SUBSEP order[1]) in ms
    header = "| what | batch | recoat ms | PyTorch ms | recoat / PyTorch |"
    rule = "|---|---:|---:|---:|---:|"
    if (passive) {
      header = header " PyTorch passive ms | recoat / PyTorch passive |"
      rule = rule "---:|---:|"
    }
    ort = 0
    for (key in ms) { split(key, parts, SUBSEP); if (parts[1] == "onnxruntime") ort = 1 }
    if (ort) {
      header = header " ONNX Runtime ms | recoat / ONNX Runtime |"
      rule = rule "---:|---:|"
    }
    header = header " recoat agents/s | PyTorch agents/s |"
    rule = rule "---:|---:|"
    if (passive) {
      header = header " PyTorch passive agents/s |"
      rule = rule "---:|"
    }
    print header " load avg (1, 5, 15 min) before each side |"
    print rule "---|"
    for (i = 1; i <= n; i++) {
      split(order[i], k, SUBSEP)
      r = ms["recoat", order[i]]
      row = sprintf("| %s | %s | %s |", k[1], k[2], r)
      lrow = loads["recoat", k[2]]
      rates = sprintf(" %s |", per_second(k[2], r))
      for (s = 1; s <= (passive ? 2 : 1); s++) {
        side = (s == 1 ? "torch" : "torch_passive")
        t = ms[side, order[i]]
        ratio = (r != "" && t != "" && t > 0) ? sprintf("%.2f", r / t) : "-"
        row = row sprintf(" %s | %s |", t, ratio)
        rates = rates sprintf(" %s |", per_second(k[2], t))
        lrow = lrow "; " loads[side, k[2]]
      }
      if (ort) {
        o = ms["onnxruntime", order[i]]
        ratio = (r != "" && o != "" && o > 0) ? sprintf("%.2f", r / o) : "-"
        row = row sprintf(" %s | %s |", (o != "" ? o : "-"), ratio)
        if (o != "") lrow = lrow "; " loads["onnxruntime", k[2]]
      }
      print row rates " " lrow " |"
    }
    printf "\nload average at the end: %s\n", loads["end", 0]
  }
' "$log/results"
if [[ -s $log/criterion ]]; then
  echo
  echo "criterion, benches/model.rs (paper network, batch 8, Adam):"
  sed 's/^/  /' "$log/criterion"
fi
