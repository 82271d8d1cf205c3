#!/usr/bin/env bash
# Reproduces the measurements in docs/stability.md (about 8 minutes on 2 cores) and the
# figures in docs/img/.
# Usage: docs/measure_stability.sh [OUT_DIR]   (default /tmp/radiant-stability)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-/tmp/radiant-stability}"
mkdir -p "$out" docs/img
cargo build --release -q
r=target/release/radiant

secs() { sed -n 's/.* in \([0-9.]*\) s .*/\1/p'; }
relmse() { "$r" compare "$1" "$2" --json | python3 -c 'import json,sys; d={x["layer"]: x for x in json.load(sys.stdin)}; print(d[sys.argv[1]]["rel_mse"], d[sys.argv[1]]["p9999_over_mean_a"])' "$3"; }

echo "== Estimators: direct layer, 128x96, relMSE x seconds (lower is better) =="
for scene in glossy_big_light tiny_light both; do
  f=scenes/stability/$scene.toml
  "$r" render "$f" --spp 16384 --max-depth 1 --seed 99 -o "$out/$scene-ref.exr" 2>/dev/null
  for est in light bsdf mis; do
    t=$("$r" render "$f" --spp 512 --max-depth 1 --estimator "$est" --seed 1 -o "$out/$scene-$est.exr" 2>&1 | secs)
    read -r e p <<<"$(relmse "$out/$scene-$est.exr" "$out/$scene-ref.exr" direct)"
    python3 -c "print(f'$scene {\"$est\":5s} relMSE {$e:.4e} time {$t:.3f} s  relMSE*s {$e*$t:.4e}  p99.99/mean {$p:.1f}')"
    "$r" render "$f" --spp 16 --max-depth 1 --estimator "$est" --seed 1 -o "$out/fig.exr" --png "docs/img/$scene-$est-16spp.png" 2>/dev/null
  done
done

echo "== Russian roulette: default scene 128x128, 256 spp, beauty relMSE x seconds =="
"$r" render --resolution 128x128 --spp 8192 --seed 99 -o "$out/cornell-ref.exr" 2>/dev/null
for rr in "--rr-depth 1" "--rr-depth 3" "--rr-depth 6" "--no-roulette --max-depth 64"; do
  t=$("$r" render --resolution 128x128 --spp 256 $rr --seed 1 -o "$out/cornell-rr.exr" 2>&1 | secs)
  read -r e p <<<"$(relmse "$out/cornell-rr.exr" "$out/cornell-ref.exr" beauty)"
  python3 -c "print(f'{\"$rr\":28s} relMSE {$e:.4e} time {$t:.3f} s  relMSE*s {$e*$t:.4e}')"
done

echo "== Non-planar red wall: measured corner (split into triangles) vs snapped quad =="
sed 's/\[552.8, 548.8, 559.2\], \[556, 548.8, 0\]/[556, 548.8, 559.2], [556, 548.8, 0]/' scenes/cornell_box.toml >"$out/cornell_measured.toml"
"$r" render "$out/cornell_measured.toml" --resolution 128x128 --spp 1024 --seed 5 -o "$out/measured.exr" 2>&1 | grep -i warning || true
"$r" render --resolution 128x128 --spp 1024 --seed 5 -o "$out/snapped.exr" 2>/dev/null
"$r" render --resolution 128x128 --spp 1024 --seed 6 -o "$out/snapped2.exr" 2>/dev/null
echo "measured vs snapped: $(relmse "$out/measured.exr" "$out/snapped.exr" beauty)"
echo "two seeds, snapped:  $(relmse "$out/snapped2.exr" "$out/snapped.exr" beauty)"

echo "== Caustics: glossy point-light box 128x128, 256 spp, beauty relMSE x seconds, with and without mirror sampling =="
f=scenes/cornell_glossy_point.toml
"$r" render "$f" --resolution 128x128 --spp 8192 --seed 99 --checkpoint 0 -o "$out/glossy-point-ref.exr" 2>/dev/null
for ms in "" "--no-mirror-sampling"; do
  for run in 1 2 3; do
    "$r" render "$f" --resolution 128x128 --spp 256 $ms --seed $run --checkpoint 0 -o "$out/glossy-point-$run.exr" 2>&1 | secs
  done >"$out/times.txt"
  t=$(sort -g "$out/times.txt" | sed -n 2p)
  read -r e p <<<"$(relmse "$out/glossy-point-1.exr" "$out/glossy-point-ref.exr" beauty)"
  python3 -c "print(f'{\"${ms:-mirror sampling}\":22s} relMSE {$e:.4e} time {$t:.3f} s (median of 3)  relMSE*s {$e*$t:.4e}  p99.99/mean {$p:.1f}')"
  "$r" render "$f" --resolution 128x128 --spp 64 $ms --seed 1 -o "$out/fig.exr" --png "docs/img/caustics${ms:+-off}-64spp.png" 2>/dev/null
done
