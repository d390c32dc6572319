#!/usr/bin/env bash
# Versions side by side on the GPU, each workload of each version in its own process, into $OUT.
# Each argument is one stage, "TAG|VERSIONS|WORKLOADS|SIZES" (SIZES empty: the GPU sizes below):
#   OUT=/tmp/out bash experiments/gpu_versions.sh "big|.gpu/v_base .|ime2,ime3,ime3d|" \
#     "small|.gpu/v_base .|ime3|ime3=32768"
# (version folders made with `git archive REV jaxime | tar -x -C .gpu/v_REV`). TESTS="tests/..."
# then runs those test files on the GPU (pytest -n 8), into $OUT/tests.log. Everything ends up
# in $OUT/gpu_versions.tar.xz.
set -u -o pipefail
OUT=${OUT:-/tmp/jaxime_gpu}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
GPU_SIZES=p2=268435456,p2s=268435456,ime2=268435456,ime3=56623104,ime3s=67108864,ime3d=56623104,grad2=67108864,grad3=16777216,poly3=1048576
nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv 2>&1 | tee "$OUT/device.txt"
python3 -c "import jax; print('jax', jax.__version__, jax.devices())" 2>&1 | tee -a "$OUT/device.txt"
for stage in "$@"; do
  IFS='|' read -r tag versions only sizes <<<"$stage"
  timeout "${STAGE_TIMEOUT:-420}" python3 experiments/versions_side_by_side.py $versions --only "$only" \
    --sizes "$GPU_SIZES${sizes:+,$sizes}" --repeat "${REPEAT:-5}" --timeout "${CHILD_TIMEOUT:-150}" \
    --hlo "$OUT/hlo_$tag" --json "$OUT/versions_$tag.json" 2>&1 | grep -v "Failed to import" | tee "$OUT/versions_$tag.log"
done
if [ -n "${TESTS:-}" ]; then
  # Several workers share the one GPU: none may take most of its memory up front.
  XLA_PYTHON_CLIENT_PREALLOCATE=false timeout "${TEST_TIMEOUT:-240}" python3 -m pytest -q -n 8 \
    -p no:cacheprovider $TESTS 2>&1 | tail -40 >"$OUT/tests.log"
  echo "tests exit ${PIPESTATUS[0]}" >>"$OUT/tests.log"
  tail -3 "$OUT/tests.log"
fi
# What comes back from a lent machine is a few files: everything in one archive.
(cd "$OUT" && tar cJf ../gpu_versions.tar.xz . && rm -rf ./* && mv ../gpu_versions.tar.xz .)
exit 0
