#!/usr/bin/env bash
# The GPU benchmarks, as run on the device machine (see results/*_gpu.md for what they gave).
#   bash validation/gpu_benchmarks.sh OUTDIR STEP [STEP ...]
# STEP is one of: parts fit lm wv replications bootstrap backends devcpu. Each step has its own time limit
# and writes <step>.md into OUTDIR (and its console output into <step>.log, kept even when the step
# times out), so one slow step does not cost the figures of the others.
# Wheels: carry .whl (see ../shared/tools/device-wheels.sh); they are installed into .pysite.
set -u
out=$1; shift
mkdir -p "$out"
export PYTHONUNBUFFERED=1
if [ -d .whl ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --target .pysite .whl/*.whl 2>&1 | tail -2
  export PYTHONPATH=$PWD/.pysite:$PWD
fi
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$out/card.txt"
python3 -c "import jax; print('JAX', jax.__version__, jax.devices())" | tee -a "$out/card.txt"
step() {  # name limit_s command...
  local name=$1 limit=$2; shift 2
  echo "== $name ($(date -u +%H:%M:%S), limit ${limit}s): $*"
  local t0=$SECONDS
  timeout "$limit" "$@" 2>&1 | tee "$out/$name.log" | tail -40
  echo "== $name: rc ${PIPESTATUS[0]}, $((SECONDS - t0)) s"
}
for s in "$@"; do
  case $s in
    parts) step parts 150 python3 -m validation.bench_fit_parts --batch 1000 --out "$out/parts.md" ;;
    fit) step fit 300 python3 -m validation.bench_fit --batch 1000 --repeat 2 --out "$out/fit.md" ;;
    lm) step lm 300 python3 -m validation.bench_fit_many_lm --out "$out/lm.md" ;;
    wv) step wv 200 python3 -m validation.bench_wv --sizes 10000000 100000000 --repeat 5 --no-baselines --out "$out/wv.md" ;;
    replications) step replications 200 python3 -m validation.bench_replications --batch 256 --batches 2 --out "$out/replications.md" ;;
    bootstrap) step bootstrap 240 python3 -m validation.bench_bootstrap --out "$out/bootstrap.md" ;;
    backends) step backends 240 python3 -m validation.bench_backends --out "$out/backends.md" ;;
    devcpu) JAX_PLATFORMS=cpu step devcpu 200 python3 -m validation.bench_fit --batch 100 --loop 10 --repeat 1 --n-six 1000000 --out "$out/devcpu.md" ;;
    *) echo "unknown step $s"; exit 2 ;;
  esac
done
