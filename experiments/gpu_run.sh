#!/usr/bin/env bash
# One GPU session, in stages; everything lands in $OUT.
#
#   STAGE=suite   OUT=/tmp/out bash experiments/gpu_run.sh   # the whole test suite on the GPU (float64)
#   STAGE=bench   OUT=/tmp/out bash experiments/gpu_run.sh   # the benchmark at GPU sizes, then the cost profile
#   STAGE=trace   OUT=/tmp/out bash experiments/gpu_run.sh   # each workload's kernels and their times (JAX's profiler)
#   STAGE=profile OUT=/tmp/out bash experiments/gpu_run.sh   # Nsight Compute on each generic workload's kernels
#   STAGE=versions VERSIONS=".gpu/v_base ." OUT=/tmp/out bash experiments/gpu_run.sh   # versions side by side
#   SITE=none DEVICE=cpu STAGE=bench BENCH_ARGS=--quick OUT=/tmp/out bash experiments/gpu_run.sh   # a dry run on a CPU
#
# Packages the machine lacks (mujoco, mujoco-mjx, the test extra's models and peers) may be put in
# .gpu/site.tar.xz, a tar of a site-packages folder named site312 (made with
# `pip install --no-deps --target site312 --python-version 3.12 --only-binary=:all: ...`), or as wheels in .whl/.
set -u -o pipefail
OUT=${OUT:-/tmp/jaxime_gpu}
DEVICE=${DEVICE:-gpu}
STAGE=${STAGE:-bench}
BENCH_ARGS=${BENCH_ARGS:-}
BENCH_TIMEOUT=${BENCH_TIMEOUT:-420}
TEST_TIMEOUT=${TEST_TIMEOUT:-540}
WORKERS=${WORKERS:-8}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
PY=${PY:-python3}
SITE=${SITE:-.gpu/site.tar.xz}  # SITE=none: use only what the machine has

if [ -f "$SITE" ]; then
  tar xJf "$SITE" -C /tmp && export PYTHONPATH="/tmp/site312:$PYTHONPATH"
elif [ "$SITE" != none ] && compgen -G ".whl/*.whl" >/dev/null; then
  $PY -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site312 .whl/*.whl \
    && export PYTHONPATH="/tmp/site312:$PYTHONPATH" || echo "wheel install failed: MJX workloads will be skipped"
fi

{
  date -u
  nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm,clocks.max.mem --format=csv 2>/dev/null || echo "no nvidia-smi"
  nproc
  $PY - <<'PY'
import jax, numpy, sys
print("python", sys.version.split()[0], "jax", jax.__version__, "numpy", numpy.__version__)
print("devices", jax.devices())
try:
    import mujoco
    from mujoco import mjx  # noqa: F401
    print("mujoco", mujoco.__version__, "with mjx")
except Exception as e:
    print("mujoco/mjx unavailable:", e)
PY
} 2>&1 | tee "$OUT/device_$STAGE.txt"

case "$STAGE" in
suite)
  # Several workers share the one GPU: no worker may take most of its memory up front.
  XLA_PYTHON_CLIENT_PREALLOCATE=false JAX_PLATFORMS= timeout "$TEST_TIMEOUT" \
    $PY -m pytest -q -p no:cacheprovider -n "$WORKERS" --durations=25 2>&1 | tee "$OUT/suite_$DEVICE.log"
  echo "suite exit ${PIPESTATUS[0]}" | tee -a "$OUT/suite_$DEVICE.log"
  ;;
bench)
  timeout "$BENCH_TIMEOUT" $PY experiments/benchmark.py --device "$DEVICE" --json "$OUT/bench_$DEVICE.json" $BENCH_ARGS 2>&1 \
    | grep -v "Failed to import" | tee "$OUT/bench_$DEVICE.log"
  echo "benchmark exit ${PIPESTATUS[0]}" | tee -a "$OUT/bench_$DEVICE.log"
  timeout 150 $PY experiments/gpu_profile.py cost --json "$OUT/cost_$DEVICE.json" 2>&1 | tee "$OUT/cost_$DEVICE.log"
  ;;
trace)
  timeout "$BENCH_TIMEOUT" $PY experiments/gpu_profile.py trace --json "$OUT/trace_$DEVICE.json" 2>&1 \
    | grep -v "Failed to import" | tee "$OUT/trace_$DEVICE.log"
  ;;
versions)
  # Folders that each hold a jaxime package (git archive REV jaxime | tar -x -C .gpu/v_REV), alternating.
  timeout "$BENCH_TIMEOUT" $PY experiments/versions_side_by_side.py ${VERSIONS:-.} --json "$OUT/versions_$DEVICE.json" \
    --sizes "${VERSION_SIZES:-p2=268435456,p2s=268435456,ime2=268435456,ime3=56623104,ime3d=56623104,grad2=67108864,grad3=16777216}" \
    ${VERSION_ARGS:-} 2>&1 | grep -v "Failed to import" | tee "$OUT/versions_$DEVICE.log"
  ;;
profile)
  for w in ime3 ime3s grad2 grad3 poly3; do
    timeout 120 ncu --profile-from-start off --csv --log-file "$OUT/ncu_$w.csv" \
      --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum,sm__throughput.avg.pct_of_peak_sustained_elapsed,gpu__compute_memory_throughput.avg.pct_of_peak_sustained_elapsed,launch__registers_per_thread,sm__warps_active.avg.pct_of_peak_sustained_active,smsp__inst_executed.sum \
      $PY experiments/gpu_profile.py ncu "$w" 2>&1 | tail -5 | tee -a "$OUT/profile.log"
  done
  ;;
esac
