#!/usr/bin/env bash
# Runs every shell block of the manual marked runnable, so that its commands cannot rot.
#
#   scripts/check-docs.sh [FILE.md...]     (default: README.md and docs/*.md)
#
# A block is runnable when the line before its opening fence is `<!-- runnable -->` (invisible on
# the rendered page). Each runs under `bash -euo pipefail` in a fresh temporary directory, with
# the release binary (`cargo build --release` first) first on PATH, so it must make its own data
# (`recoat synth`). A block that exits non-zero is reported with its file and line and its output;
# the script exits 1 if any did, 2 if it could not start. Run by .ci/run after `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."

BIN_DIR="${CARGO_TARGET_DIR:-$PWD/target}/release"
if [[ ! -x $BIN_DIR/recoat ]]; then
  echo "check-docs: $BIN_DIR/recoat is missing: run cargo build --release first" >&2
  exit 2
fi
if [[ $# -eq 0 ]]; then
  set -- README.md docs/*.md
fi

WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT

# Each runnable block to $WORK/blocks/N.sh, and "N FILE LINE" (the fence's line) to the index.
mkdir "$WORK/blocks"
awk -v out="$WORK/blocks" '
  FNR == 1 { marked = 0; inside = 0 }
  inside && /^```/ { inside = 0; close(block); next }
  inside { print > block; next }
  marked && /^```(sh|bash)[[:space:]]*$/ {
    n++; inside = 1; marked = 0; block = out "/" n ".sh"
    printf "" > block
    print n, FILENAME, FNR > (out "/index")
    next
  }
  marked { printf "%s:%d: <!-- runnable --> is not followed by a ```sh fence\n", FILENAME, FNR - 1 > "/dev/stderr"; bad = 1 }
  { marked = ($0 ~ /^<!-- runnable -->[[:space:]]*$/) }
  END { exit bad }
' "$@" || exit 2
touch "$WORK/blocks/index"

failed=0
total=0
while read -r n file line; do
  total=$((total + 1))
  dir="$WORK/run-$n"
  mkdir "$dir"
  start=$SECONDS
  if (cd "$dir" && PATH="$BIN_DIR:$PATH" bash -euo pipefail "$WORK/blocks/$n.sh") </dev/null >"$WORK/$n.log" 2>&1; then
    echo "ok   $file:$line ($((SECONDS - start)) s)"
  else
    status=$?
    failed=$((failed + 1))
    echo "FAIL $file:$line: the block exited with status $status after $((SECONDS - start)) s; its output:"
    tail -n 40 "$WORK/$n.log" | sed 's/^/     | /'
  fi
done <"$WORK/blocks/index"

echo "check-docs: $((total - failed)) of $total runnable blocks passed"
[[ $failed -eq 0 ]]
