#!/usr/bin/env bash
# End to end through the real program and real files: retarget a fixture into a cache,
# train two steps, blend and evaluate the checkpoint, check the JSON has every documented key.
set -euo pipefail
bin="$1"
data="$2"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# (output goes to files first: grep -q closing a pipe early would fail under pipefail)
"$bin" --help > "$work/help.txt"
grep -q "bench-model" "$work/help.txt"
for c in demo retarget train eval bench-model blend-weights; do
  "$bin" "$c" --help > "$work/help-$c.txt"
  grep -q -- "--help" "$work/help-$c.txt"
done

# Relative inputs: clip names (which the split hashes) must not depend on the checkout's path.
(cd "$data" && "$bin" retarget --input bandai_walk_active_024_first30.bvh cmu_131_02_first60.bvh \
  cmu_02_01_first40.amc --out "$work/cache.fpmc" --bvh-dir "$work/bvh") | tee "$work/retarget.log"
grep -q "3 clips" "$work/retarget.log"
test -s "$work/bvh/bandai_walk_active_024_first30.smpl.bvh"

"$bin" train --data "$work/cache.fpmc" --state "$work/state.fpts" --out "$work/model.fpck" \
  --batch 2 --max-steps 2 --clip-frames 20 --holdout cmu_131_02 --validate-every 1 --log-every 1 | tee "$work/train.log"
grep -q "finished at step 2/2" "$work/train.log"
test -s "$work/model.fpck"
# Resuming a finished run is a no-op that still reports the step.
"$bin" train --data "$work/cache.fpmc" --state "$work/state.fpts" --out "$work/model.fpck" \
  --batch 2 --max-steps 2 --clip-frames 20 --holdout cmu_131_02 --validate-every 1 > "$work/resume.log"
grep -q "resumed" "$work/resume.log"

# A blend of two checkpoints of one architecture is a checkpoint eval runs; a weight outside
# [0, 1] is refused.
"$bin" blend-weights --from "$work/model.fpck" --to "$work/model.fpck" --weight 0.3 --out "$work/blend.fpck" > "$work/blend.log"
grep -aq "weight_interpolation" "$work/blend.fpck"
"$bin" eval --data "$work/cache.fpmc" --split all --model "$work/blend.fpck" > "$work/blend-eval.log" 2>&1
if "$bin" blend-weights --from "$work/model.fpck" --to "$work/model.fpck" --weight 1.2 --out "$work/x.fpck" 2> "$work/err5.txt"; then exit 1; fi
grep -q "must be in \[0, 1\]" "$work/err5.txt"

"$bin" eval --data "$work/cache.fpmc" --split all --model "$work/model.fpck" --json "$work/m.json" \
  --plot "$work/box.svg" --markdown "$work/m.md" --trace "$work/trace.csv"
for key in mpjre_deg mpjre_geodesic_deg mpjpe_cm mpjve_cm_s jitter hand_pe_cm upper_pe_cm lower_pe_cm \
           root_pe_cm sequences frames spearman_per_joint calibration_deg; do
  grep -q "\"$key\"" "$work/m.json" || { echo "missing key $key"; cat "$work/m.json"; exit 1; }
done
grep -q '"sequences": 3' "$work/m.json"
grep -q "<svg" "$work/box.svg"
# The trace: a header, then one line per frame of every sequence (one row: refine on).
head -1 "$work/trace.csv" | grep -qx "row,sequence,frame,mpjpe_cm,pelvis_cm,left_wrist_cm,right_wrist_cm"
frames=$(sed -nE 's/.*"frames": ([0-9]+).*/\1/p' "$work/m.json")
[ "$(($(wc -l < "$work/trace.csv") - 1))" -eq "$frames" ] || { echo "trace lines != $frames frames"; exit 1; }
grep -q ',"cmu_131_02_first60.bvh",0,' "$work/trace.csv"
grep -q "| MPJPE (cm) |" "$work/m.md" || grep -q "MPJPE (cm)" "$work/m.md"

# Bad input is a clear error, not a crash.
if "$bin" eval --data "$work/nothing-here" --model "$work/model.fpck" 2> "$work/err.txt"; then exit 1; fi
grep -q "no such file or folder" "$work/err.txt"
echo "truncated" > "$work/bad.fpck"
if "$bin" bench-model --model "$work/bad.fpck" 2> "$work/err2.txt"; then exit 1; fi
grep -q "not a FisherPoser checkpoint" "$work/err2.txt"
if "$bin" bench-model --device nonsense --batches 1 --iterations 1 2> "$work/err3.txt"; then exit 1; fi
grep -q "device must be cpu, cuda or cuda:N" "$work/err3.txt"
# A CPU-only LibTorch (Debian's) says so instead of failing deep inside LibTorch.
if "$bin" bench-model --device cuda --batches 1 --iterations 1 2> "$work/err4.txt"; then
  nvidia-smi -L >/dev/null 2>&1 || exit 1
else
  grep -q "this LibTorch sees no CUDA device" "$work/err4.txt"
fi
echo OK
