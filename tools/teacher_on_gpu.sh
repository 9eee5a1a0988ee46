#!/bin/bash
# Train the paper-width teacher (width 1, 240x480, RGB) from a packed folder dataset
# (tools/pack_frames.py) on a CUDA machine, and write it as float16 parts of at most 15 MiB.
#
# usage: tools/teacher_on_gpu.sh PACK OUT [EPOCHS]
#   every split of PACK named *_train is trained on; every other split validates.
#   env: WIDTH (1), SIZE ("240 480"), BATCH (32), WORKERS (12), DEVICE (cuda), LR (1e-3),
#        WHEELS (a folder of wheels to install first, e.g. albumentations and its needs),
#        EXTRA (more `sevnav train` arguments)
# Back here: cat OUT/teacher.pt.part* > teacher.pt, then `sevnav train --teacher teacher.pt`.
set -euo pipefail
PACK=$(cd "$1" && pwd); OUT=$2; EPOCHS=${3:-40}
WIDTH=${WIDTH:-1}; SIZE=${SIZE:-"240 480"}; BATCH=${BATCH:-32}; WORKERS=${WORKERS:-12}
DEVICE=${DEVICE:-cuda}; LR=${LR:-1e-3}
REPO=$(cd "$(dirname "$0")/.." && pwd)
export PYTHONPATH=$REPO${PYTHONPATH:+:$PYTHONPATH} PYTHONUNBUFFERED=1
if [ -n "${WHEELS:-}" ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/teacher-site "$WHEELS"/*.whl
  export PYTHONPATH=/tmp/teacher-site:$PYTHONPATH
fi
TRAIN=""; VAL=""
for dir in "$PACK"/images/*/; do
  split=$(basename "$dir")
  case $split in
    *_train) TRAIN=${TRAIN:+$TRAIN,}folder:$PACK:$split ;;
    *) VAL=${VAL:+$VAL,}folder:$PACK:$split ;;
  esac
done
if [ -z "$TRAIN" ] || [ -z "$VAL" ]; then
  echo "teacher_on_gpu: error: $PACK needs *_train splits and at least one other split" >&2
  exit 2
fi
RUN=$(mktemp -d)
# shellcheck disable=SC2086  # SIZE and EXTRA are word lists
python3 -m sevnav.cli.main train --stage transfer --loss sord --lr "$LR" --width "$WIDTH" \
  --input-size $SIZE --rgb --datasets "$TRAIN" --val-datasets "$VAL" --val-fraction 0 \
  --epochs "$EPOCHS" --batch-size "$BATCH" --workers "$WORKERS" --weight-decay 1e-4 \
  --schedule cosine --warmup-epochs 1 --select rmse --bf16 --batchnorm-frames 256 \
  --device "$DEVICE" --cache-dir "$RUN/cache" --no-progress --out "$RUN/teacher" ${EXTRA:-}
python3 - "$RUN/teacher/best.pt" "$RUN/teacher.pt" <<'PY'
import sys

from sevnav.perception.checkpoint import load_model, save_model

model, info = load_model(sys.argv[1])
size = tuple(info["config"]["input_size"])
save_model(sys.argv[2], model, input_size=size, meta=info.get("meta"), half_weights=True)
PY
mkdir -p "$OUT"
cp "$RUN/teacher/metrics.jsonl" "$OUT/teacher_metrics.jsonl"
split -b 15M -d "$RUN/teacher.pt" "$OUT/teacher.pt.part"
ls -l "$OUT"
