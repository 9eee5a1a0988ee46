#!/usr/bin/env bash
# Ablation at equal budgets: one-hot vs SORD vs SORD + LW (docs/results.md).
# Every run: width 0.25, input 96×192, batches of 8 (2 per dataset), 100 steps per epoch,
# 6 epochs in all (SORD + LW: 4 SORD epochs, then 2 LW epochs from that checkpoint).
# Resumable: rerun the script after a kill and every finished run is skipped.
# Usage: benchmarks/run_ablation.sh DATA_ROOT SYNTHETIC_ROOT OUT_DIR
set -euo pipefail
data=${1:?data root (holds camvid, idd20k_lite, yamaha_v0)}
synth=${2:?synthetic folder dataset (examples/make_examples.py --dataset)}
out=${3:?output folder}
common=(--datasets "camvid:$data/camvid:train,idd-lite:$data/idd20k_lite:train,ycor:$data/yamaha_v0:train,folder:$synth:train"
        --val-datasets "camvid:$data/camvid:val,folder:$synth:val" --val-fraction 0.1
        --width 0.25 --input-size 96 192 --batch-size 8 --max-steps-per-epoch 100
        --max-val-frames 40 --seed 0 --workers 1 --threads "${THREADS:-1}" --no-progress)

train() {  # train OUT_SUBDIR ARGS... — starts, resumes or skips a finished run
  local dir=$out/$1; shift
  if [ -f "$dir/done" ]; then return; fi
  if [ -f "$dir/config.json" ]; then sevnav train "$@" "${common[@]}" --out "$dir" --resume
  else sevnav train "$@" "${common[@]}" --out "$dir"; fi
  touch "$dir/done"
}

train onehot --stage transfer --loss onehot --lr 1e-3 --epochs 6
train sord --stage transfer --loss sord --lr 1e-3 --epochs 6
train sord4 --stage transfer --loss sord --lr 1e-3 --epochs 4
train sord-lw --stage finetune-lw --loss sord --init "$out/sord4/best.pt" --lr 1e-4 --epochs 2
