#!/usr/bin/env bash
# Compiles every benchmark and runs each once, at small sizes where it has a knob: a smoke run,
# so that a bench that stops compiling or panics fails CI. It measures nothing.
#
#   scripts/bench-smoke.sh
#
# The criterion benches run in criterion's test mode (`-- --test`: each benchmark once, no
# statistics); step_profile takes 1 step of batch 2; torch_compare the tiny config at batch 2,
# one run (cargo runs benches in benches/, so its path is absolute); scale a batch of 4. Run by
# .ci/run after the tests. Exit status: that of the first bench that failed, else 0.
set -euo pipefail
cd "$(dirname "$0")/.."

bench() { cargo bench --locked -p recoat-benches --bench "$@"; }

cargo bench --locked --no-run
for name in decode raster eval animate model layers train_step predict gemm; do
  echo "== bench $name"
  bench "$name" -- --test
done
echo "== bench scale"
RECOAT_BENCH_BATCH=4 bench scale -- --test
echo "== bench step_profile"
bench step_profile -- full 1 2
echo "== bench torch_compare"
RECOAT_COMPARE_CONFIG="$PWD/configs/tiny.toml" RECOAT_COMPARE_BATCHES=2 RECOAT_COMPARE_RUNS=1 \
  RECOAT_COMPARE_WARMUP=0 bench torch_compare
echo "bench-smoke: every bench compiled and ran"
