#!/usr/bin/env bash
# Fault injection: kills `recoat train` at random moments, with SIGKILL (a crash) and SIGTERM (a
# preemption, what Slurm and Kubernetes send first), and resumes it; then a run whose kills all
# fall inside one epoch, saving every few steps; then fills the disk under a checkpoint and a
# submission write. Checks that every resume succeeds, that no checkpoint is ever corrupt (each
# one loads and predicts), that a SIGTERM exits with 143 and a checkpoint at the step it stopped
# at (nothing lost), that a requeued job started while the old one saves waits for it (the run
# folder's lock), that a SIGKILL loses at most the steps since the last checkpoint (the step
# log stays one unbroken sequence) and, inside an epoch, at most the steps since the last
# scheduled save, and that a full disk gives an error and leaves the previous files intact.
#
#   scripts/fault-injection.sh [--trials N] [--epoch-trials N] [--requeue-trials N]
#                              [--recoat PATH] [--work DIR] [--seed S]
#
# Defaults: 20 trials, 8 trials inside one epoch, 4 requeued jobs started while the old one
# saves, target/release/recoat, a temporary directory, seed 1. The disk-full part mounts small tmpfs file systems, which needs root (or an unprivileged
# user namespace); without either it is skipped with a message. Exit status 0 when every check
# held.
set -euo pipefail

trials=20
epoch_trials=8
requeue_trials=4
recoat="$(cd "$(dirname "$0")/.." && pwd)/target/release/recoat"
work=""
seed=1
while [ $# -gt 0 ]; do
  case "$1" in
    --trials) trials=$2; shift 2 ;;
    --epoch-trials) epoch_trials=$2; shift 2 ;;
    --requeue-trials) requeue_trials=$2; shift 2 ;;
    --recoat) recoat=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
[ -x "$recoat" ] || { echo "no recoat binary at $recoat (cargo build --release)" >&2; exit 2; }
if [ -z "$work" ]; then
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
fi
RANDOM=$seed
fail() { echo "FAIL: $*" >&2; exit 1; }

cd "$work"
"$recoat" synth --out data/training --scenarios 24 --seed 3 >/dev/null
"$recoat" synth --out data/check --scenarios 2 --seed 4 >/dev/null
"$recoat" config show tiny \
  | sed -e 's|^train = .*|train = ["data/training"]|' -e 's|^validation = .*|validation = []|' \
        -e 's|^epochs = .*|epochs = 1000000|' -e 's|^batch_size = .*|batch_size = 8|' \
        -e 's|^out = .*|out = "run"|' > tiny.toml

# The step log must be 0, 1, 2, ... with nothing lost or repeated beyond the last checkpoint.
check_steps() {
  awk -F, 'NR > 1 { if ($1 != NR - 2) { print "step " $1 " at line " NR; bad = 1; exit } }
           END { exit bad }' run/steps.csv || fail "the step log is broken after trial $1"
}

# A checkpoint is whole when recoat can load it and predict with it.
check_checkpoint() {
  [ -d run/last ] || return 0
  "$recoat" predict data/check --models run --fallback constant-velocity \
    --out check.jsonl >/dev/null 2>check.err || { cat check.err >&2; fail "checkpoint unreadable after trial $1"; }
}

# A field of run/last/progress.json (0 without a checkpoint).
saved() {
  [ -f run/last/progress.json ] || { echo 0; return; }
  sed -n "s/.*\"$1\": *\([0-9]*\).*/\1/p" run/last/progress.json
}

# Steps logged (started) so far.
logged() {
  [ -f run/steps.csv ] || { echo 0; return; }
  awk 'END { print (NR > 0 ? NR - 1 : 0) }' run/steps.csv
}

# Starts training in the background (resuming where there is a checkpoint), sets $pid.
start() {
  if [ -d run/last ] || [ -d run/.last.old ]; then
    command=(train --resume run)
  else
    rm -rf run
    command=(train --config "$1" "${@:2}")
  fi
  "$recoat" "${command[@]}" >train.log 2>&1 &
  pid=$!
}

# Sends $1 (KILL or TERM) to the training in $pid, sets $status to its exit status.
stop() {
  if ! kill -0 "$pid" 2>/dev/null; then
    wait "$pid" || { cat train.log >&2; fail "trial $trial: recoat ${command[*]} failed by itself"; }
  fi
  kill -"$1" "$pid" 2>/dev/null || true
  status=0
  wait "$pid" 2>/dev/null || status=$?
}

# After a SIGTERM: status 143 and, once training had begun, a checkpoint at the last step.
check_terminated() {
  [ "$status" -eq 143 ] || { cat train.log >&2; fail "trial $trial: SIGTERM gave status $status, not 143"; }
  if grep -q "interrupted by SIGTERM; the checkpoint is in run/last" train.log; then
    grep -q "recoat train --resume run" train.log || fail "trial $trial: no --resume command"
    [ "$(saved global_step)" -eq "$(logged)" ] \
      || fail "trial $trial: SIGTERM saved step $(saved global_step) of $(logged) logged"
    how="SIGTERM, saved at once"
  else
    # Before training began (reading the data): it ends at once, with nothing to save.
    grep -q "stopped at once by SIGTERM" train.log || { cat train.log >&2; fail "trial $trial: SIGTERM said nothing"; }
    how="SIGTERM before training"
  fi
}

# Ends trial $trial with SIGTERM (a preemption) if it is a multiple of $1, else with SIGKILL; sets
# $how and $step (the checkpoint's), which must not be before the last trial's ($previous).
end_trial() {
  if [ $((trial % $1)) -eq 0 ]; then
    stop TERM
    check_terminated
  else
    stop KILL
    how=SIGKILL
  fi
  step=$(saved global_step)
  [ "$step" -ge "$previous" ] || fail "trial $trial: the checkpoint went back from step $previous to $step"
  previous=$step
}

previous=0
for trial in $(seq 1 "$trials"); do
  start tiny.toml
  # Between 0.5 and 6 s: before the first checkpoint, mid-epoch, or during a save.
  sleep "$(awk -v r=$RANDOM 'BEGIN { printf "%.2f", 0.5 + 5.5 * r / 32768 }')"
  end_trial 3
  check_checkpoint "$trial"
  echo "trial $trial: $how, ${command[*]}; checkpoint at step $step"
done

# One last resume runs to a step limit: it must end cleanly, its log one unbroken sequence (the
# steps a kill cut off were dropped from it and run again).
"$recoat" train --resume run --max-steps $((previous + 5)) >train.log 2>&1 \
  || { cat train.log >&2; fail "the final resume failed"; }
check_steps final
check_checkpoint final
echo "kill/resume: $trials trials, every resume succeeded, every checkpoint loaded, no step lost beyond the last checkpoint, nothing lost on SIGTERM"

# A requeued job: the scheduler sends the old allocation SIGTERM and starts the new one while
# the old is still saving. The new one must be refused (the old one's lock, naming its pid)
# until the old has exited, and then resume; the log stays one unbroken sequence.
for trial in $(seq 1 "$requeue_trials"); do
  start tiny.toml
  sleep "$(awk -v r=$RANDOM 'BEGIN { printf "%.2f", 1 + 3 * r / 32768 }')"
  kill -TERM "$pid" 2>/dev/null || true
  refused=0
  until "$recoat" train --resume run --max-steps $(($(logged) + 3)) >requeue.log 2>&1; do
    grep -q "run: in use by another recoat (pid $pid on " requeue.log \
      || { cat requeue.log >&2; fail "requeue trial $trial: the new job failed, not for the lock"; }
    refused=$((refused + 1))
    [ "$refused" -lt 600 ] || fail "requeue trial $trial: refused for 30 s after the old job's SIGTERM"
    sleep 0.05
  done
  status=0
  wait "$pid" 2>/dev/null || status=$?
  check_terminated
  check_steps "requeue $trial"
  check_checkpoint "requeue $trial"
  previous=$(saved global_step)
  echo "requeue trial $trial: $how; the new job refused $refused time(s) while the old one lived, then resumed to step $previous"
done

# Inside one epoch: more scenarios and batches of 2 make an epoch (about 130 steps) longer than
# all the trials' steps, and `last/` is saved every $every steps, so a SIGKILL loses at most
# $every steps, wherever it falls.
every=4
rm -rf run
"$recoat" synth --out data/epoch --scenarios 96 --seed 6 >/dev/null
sed -e 's|^train = .*|train = ["data/epoch"]|' -e 's|^batch_size = .*|batch_size = 2|' tiny.toml > epoch.toml
previous=0
for trial in $(seq 1 "$epoch_trials"); do
  start epoch.toml --checkpoint-every-steps $every
  # Once training has begun (the log trimmed to the checkpoint), until 1 to 10 more steps are
  # logged, then up to 0.2 s more: mid-step, between steps or during a save.
  until grep -q "steps per epoch" train.log || ! kill -0 "$pid" 2>/dev/null; do sleep 0.02; done
  target=$(( $(saved global_step) + 1 + RANDOM % 10 ))
  while [ "$(logged)" -lt "$target" ] && kill -0 "$pid" 2>/dev/null; do sleep 0.02; done
  sleep "$(awk -v r=$RANDOM 'BEGIN { printf "%.2f", 0.2 * r / 32768 }')"
  end_trial 4
  lines=$(logged)
  [ "$(saved epoch)" -eq 0 ] && [ "$(saved step_in_epoch)" -eq "$step" ] \
    || fail "epoch trial $trial: the run left its first epoch (make it longer)"
  [ $((lines - step)) -le $every ] \
    || fail "epoch trial $trial: $((lines - step)) steps lost, more than the $every since the last scheduled save"
  check_checkpoint "epoch $trial"
  echo "epoch trial $trial: $how at step $lines of epoch 0; checkpoint at step $step (lost $((lines - step)), at most $every)"
done
per_epoch=$(sed -n 's/.*, \([0-9]*\) steps per epoch,.*/\1/p' train.log | head -1)
"$recoat" train --resume run --max-steps $((previous + 3)) >train.log 2>&1 \
  || { cat train.log >&2; fail "the final resume inside the epoch failed"; }
check_steps "epoch final"
check_checkpoint "epoch final"
echo "one epoch: $epoch_trials kills inside the first epoch (${per_epoch:-?} steps), saved every $every steps, never more than $every steps lost"

# Disk full: a small file system that holds the run but not one more checkpoint.
full=$work/full
mkdir -p "$full"
mount_small() { # size in KiB
  mount -t tmpfs -o "size=$1k" tmpfs "$full" 2>/dev/null
}
if ! mount_small 64; then
  echo "disk full: skipped (mounting a tmpfs needs root)"
  exit 0
fi
umount "$full"
used=$(du -sk run | cut -f1)
mount_small $((used + 200))
trap 'umount "$full" 2>/dev/null || true; rm -rf "$work"' EXIT
cp -a run "$full/run"
before=$(cat "$full/run/last/progress.json")
if "$recoat" train --resume "$full/run" --max-steps $((previous + 50)) >train.log 2>&1; then
  fail "training into a full disk reported success"
fi
grep -qi "no space left" train.log || { cat train.log >&2; fail "the full-disk error does not say so"; }
[ "$(cat "$full/run/last/progress.json")" = "$before" ] || fail "the previous checkpoint changed on a full disk"
ls -a "$full/run" | grep -q '\.last\.tmp' && fail "a temporary checkpoint was left on the full disk"
"$recoat" predict data/check --models "$full/run" --fallback constant-velocity --out check.jsonl \
  >/dev/null 2>&1 || fail "the previous checkpoint does not load after the full disk"
echo "disk full, checkpoint: error '$(grep -oi 'no space left[^;]*' train.log | head -1)', previous checkpoint intact"
umount "$full"

# A submission over an earlier one on a disk with room for the first only.
mount_small 48
"$recoat" predict data/check --baseline constant-velocity --out "$full/p.jsonl" \
  --submission "$full/s.binproto" >/dev/null 2>&1 || fail "the first submission did not fit"
rm "$full/p.jsonl" "$full/p.manifest.json"
head -c $(( $(df -k --output=avail "$full" | tail -1) * 1024 - 4096 )) /dev/zero > "$full/filler" 2>/dev/null || true
first=$(md5sum < "$full/s.binproto")
if "$recoat" predict data/training --baseline constant-velocity --out check.jsonl \
  --submission "$full/s.binproto" >predict.log 2>&1; then
  fail "a submission onto a full disk reported success"
fi
[ "$(md5sum < "$full/s.binproto")" = "$first" ] || fail "the previous submission changed on a full disk"
ls -a "$full" | grep -q '\.recoat-.*\.tmp' && fail "a temporary submission was left on the full disk"
echo "disk full, submission: error '$(grep -oi 'no space left[^;]*' predict.log | head -1)', previous submission intact"
