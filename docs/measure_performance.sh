#!/usr/bin/env bash
# Reproduces the convergence measurements in docs/performance.md (about 5 minutes on 2
# cores): a 16384-spp reference of the default scene at 128x128, then error-against-time
# curves for the backends, the estimators and 1 vs 2 threads. Charts go to docs/img/.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-/tmp/radiant-performance}"
mkdir -p "$out" docs/img
cargo build --release -q
r=target/release/radiant
spp=1,2,4,8,16,32,64,128,256,512
"$r" render --resolution 128x128 --spp 16384 --seed 0 -o "$out/ref.exr" 2>&1 | tail -1
echo "== embree vs bvh (2 threads) =="
"$r" converge --reference "$out/ref.exr" --spp $spp --backend embree,bvh --runs 3 -o "$out/backends.csv" --plot docs/img/converge-backends.png 2>/dev/null
echo "== estimators (embree, 2 threads) =="
"$r" converge --reference "$out/ref.exr" --spp $spp --estimator light,bsdf,mis --runs 3 -o "$out/estimators.csv" --plot docs/img/converge-estimators.png 2>/dev/null
echo "== 1 thread (embree) =="
"$r" converge --reference "$out/ref.exr" --spp $spp --threads 1 --runs 3 -o "$out/threads1.csv" --plot docs/img/converge-1-thread.png 2>/dev/null
