#!/usr/bin/env bash
# Versions side by side on the GPU, each workload of each version in its own process, into $OUT:
#   OUT=/tmp/out A=".gpu/v_base ." A_ONLY=ime3,ime2,grad2 B=".gpu/v_other" B_ONLY=grad2 bash experiments/gpu_versions.sh
# (folders made with `git archive REV jaxime | tar -x -C .gpu/v_REV`; B is optional).
set -u -o pipefail
OUT=${OUT:-/tmp/jaxime_gpu}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
SIZES=${SIZES:-p2=268435456,p2s=268435456,ime2=268435456,ime3=56623104,ime3d=56623104,grad2=67108864,grad3=16777216}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>&1 | tee "$OUT/device.txt"
run() {  # tag, versions, workloads
  timeout "${STAGE_TIMEOUT:-420}" python3 experiments/versions_side_by_side.py $2 --only "$3" --sizes "$SIZES" \
    --repeat "${REPEAT:-5}" --timeout "${CHILD_TIMEOUT:-150}" --hlo "$OUT/hlo" --json "$OUT/versions_$1.json" 2>&1 \
    | grep -v "Failed to import" | tee "$OUT/versions_$1.log"
}
run a "$A" "$A_ONLY"
[ -n "${B:-}" ] && run b "$B" "$B_ONLY"
exit 0
