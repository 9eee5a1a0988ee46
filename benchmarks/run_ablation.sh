#!/usr/bin/env bash
# Ablation at equal budgets: one-hot vs SORD vs SORD + LW (docs/results.md).
# RECIPE=paper (default): width 0.25, input 96×192, gray, Adam without schedule, batches of 8
#   (2 per dataset), 100 steps per epoch, 6 epochs in all (SORD + LW: 4 SORD epochs, then 2 LW
#   epochs from that checkpoint).
# RECIPE=cosine-rgb: the recipe of the shipped model (docs/results.md, "Training campaign"):
#   width 0.25, RGB 120×240, AdamW (weight decay 1e-4), warm-up + cosine, bf16, whole epochs,
#   best.pt by validation RMSE, decoded frames cached in $CACHE (default OUT_DIR/cache);
#   EPOCHS (default 10) epochs in all, SORD + LW: EPOCHS - LW_EPOCHS (default 3) SORD epochs,
#   then LW_EPOCHS LW epochs at lr 1e-4.
# Resumable: rerun the script after a kill and every finished run is skipped.
# Usage: [RECIPE=cosine-rgb] benchmarks/run_ablation.sh DATA_ROOT SYNTHETIC_ROOT OUT_DIR
set -euo pipefail
data=${1:?data root (holds camvid, idd20k_lite, yamaha_v0)}
synth=${2:?synthetic folder dataset (examples/make_examples.py --dataset)}
out=${3:?output folder}
recipe=${RECIPE:-paper}
splits=(--datasets "camvid:$data/camvid:train,idd-lite:$data/idd20k_lite:train,ycor:$data/yamaha_v0:train,folder:$synth:train"
        --val-datasets "camvid:$data/camvid:val,folder:$synth:val" --val-fraction 0.1)
case $recipe in
  paper)
    common=("${splits[@]}" --width 0.25 --input-size 96 192 --batch-size 8 --max-steps-per-epoch 100
            --max-val-frames 40 --seed 0 --workers 1 --threads "${THREADS:-1}" --no-progress)
    epochs=6 lw_epochs=2 ;;
  cosine-rgb)
    common=("${splits[@]}" --width 0.25 --input-size 120 240 --rgb --batch-size 8 --seed 0
            --workers 0 --weight-decay 1e-4 --schedule cosine --warmup-epochs 1 --select rmse
            --bf16 --cache-dir "${CACHE:-$out/cache}" --no-progress)
    epochs=${EPOCHS:-10} lw_epochs=${LW_EPOCHS:-3} ;;
  *) echo "unknown RECIPE=$recipe (paper or cosine-rgb)" >&2; exit 2 ;;
esac
train() {  # train OUT_SUBDIR ARGS... — starts, resumes or skips a finished run
  local dir=$out/$1; shift
  if [ -f "$dir/done" ]; then return; fi
  if [ -f "$dir/config.json" ]; then sevnav train "$@" "${common[@]}" --out "$dir" --resume
  else sevnav train "$@" "${common[@]}" --out "$dir"; fi
  touch "$dir/done"
}

train onehot --stage transfer --loss onehot --lr 1e-3 --epochs "$epochs"
train sord --stage transfer --loss sord --lr 1e-3 --epochs "$epochs"
train sord4 --stage transfer --loss sord --lr 1e-3 --epochs $((epochs - lw_epochs))
train sord-lw --stage finetune-lw --loss sord --init "$out/sord4/best.pt" --lr 1e-4 --epochs "$lw_epochs"
