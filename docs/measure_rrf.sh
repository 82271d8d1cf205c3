#!/usr/bin/env bash
# Reproduces the measurements in docs/rrf.md (about 20 minutes on 2 cores) and its figures.
# For each scene: train a model with the defaults, then for 10 held-out light positions (and
# three where it is expected to fail) compare the RRF render with a converged path-traced
# reference, and time the path tracer to the same error.
# The models are trained through the scene's camera alone (--fixed-camera): these are the
# moving-light measurements; docs/measure_rrf_walk.sh measures models of moving cameras.
# Usage: docs/measure_rrf.sh [OUT_DIR]   (default /tmp/radiant-rrf)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-/tmp/radiant-rrf}"
mkdir -p "$out" docs/img
cargo build --release -q
r=target/release/radiant
res=128x128
secs() { sed -n 's/.* in \([0-9.]*\) s .*/\1/p'; }
rel() { "$r" compare "$1" "$2" --json | python3 -c 'import json,sys; d={x["layer"]: x for x in json.load(sys.stdin)}; print(d[sys.argv[1]]["rel_mse"])' "$3"; }

# Held-out lights: a Latin hypercube of 10 in the training box with another seed than
# training's, then the failure cases: 20 mm from the green wall, and just under the ceiling
# (both outside the box), the box's corner nearest the red wall, and 42 mm above the box.
held_out=$(python3 - <<'PY'
import random
random.seed(2026)
lo, hi, n = [80, 360, 80], [476, 468, 480], 10
axes = []
for d in range(3):
    p = list(range(n)); random.shuffle(p)
    axes.append([lo[d] + (hi[d] - lo[d]) * (k + random.random()) / n for k in p])
for i in range(n):
    print("held-out %.0f,%.0f,%.0f" % (axes[0][i], axes[1][i], axes[2][i]))
print("near-wall 20,440,280")
print("ceiling 278,545,280")
print("corner 476,360,80")
print("high 278,510,280")
PY
)

# Training light positions: the scene's `[rrf] lights` (the glossy box asks for 128), or
# LIGHTS=N to override.
scenes="${SCENES:-cornell_point cornell_glossy_point}"
for scene in $scenes; do
  f=scenes/$scene.toml
  paths=${PATHS:-512}
  echo "== $scene: training (--paths $paths${LIGHTS:+ --lights $LIGHTS}) =="
  "$r" rrf train "$f" --fixed-camera --paths $paths --lights ${LIGHTS:-$([ $scene = cornell_point ] && echo 64 || echo 128)} -o "$out/$scene.rrf" 2>&1 | grep -v '^  quad\|^  triangles' | tee "$out/$scene-train.log"
  ls -l "$out/$scene.rrf" | awk '{print "model file: " $5 " bytes"}'
  echo "== $scene: held-out lights at $res (reference: path tracer, 4096 spp) =="
  echo "| case | light | image relMSE | indirect relMSE | ref noise | rrf s | pt s | speedup |"
  echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
  while read -r kind light; do
    tag="$scene-${light//,/_}"
    # References are kept between runs (they depend only on the path tracer).
    [ -f "$out/$tag-ref.exr" ] ||
      "$r" render "$f" --light "$light" --resolution $res --spp 4096 --seed 99 --checkpoint 0 -o "$out/$tag-ref.exr" 2>/dev/null
    # Frame times: medians of 5 RRF frames and 3 path-traced 64-spp renders, side by side.
    t_rrf=$(for i in 1 2 3 4 5; do "$r" rrf render "$f" --model "$out/$scene.rrf" --light "$light" --resolution $res --spp 16 -o "$out/$tag-rrf.exr" 2>&1 | secs; done | sort -g | sed -n 3p)
    t_pt=$(for i in 1 2 3; do "$r" render "$f" --light "$light" --resolution $res --spp 64 --seed 1 --checkpoint 0 -o "$out/$tag-pt64.exr" 2>&1 | secs; done | sort -g | sed -n 2p)
    e_img=$(rel "$out/$tag-rrf.exr" "$out/$tag-ref.exr" beauty)
    e_ind=$(rel "$out/$tag-rrf.exr" "$out/$tag-ref.exr" indirect)
    e_pt=$(rel "$out/$tag-pt64.exr" "$out/$tag-ref.exr" beauty)
    # relMSE falls as 1/time for the path tracer (docs/performance.md: slope -1.00), so it
    # reaches the RRF's error after t64 * e64 / e_rrf seconds; the reference's own error is
    # e64 * 64 / 4096. Rows are markdown, as docs/rrf.md shows them.
    python3 -c "
e_img, e_ind, e_pt, t_rrf, t_pt = $e_img, $e_ind, $e_pt, $t_rrf, $t_pt
t_same = t_pt * e_pt / e_img
print(f'| $kind | $light | {e_img:.2e} | {e_ind:.2e} | {e_pt * 64 / 4096:.1e} | {t_rrf:.3f} | {t_same:.2f} | {t_same / t_rrf:.0f}x |')"
  done <<<"$held_out" | tee "$out/$scene-table.txt"
  # Side-by-side figures: the worst held-out light, and the light under the ceiling.
  worst=$(grep '^| held-out' "$out/$scene-table.txt" | sort -t'|' -g -k4 | tail -1 | awk -F'|' '{gsub(/ /, "", $3); print $3}')
  for pick in "worst $worst" "ceiling 278,545,280"; do
    read -r name light <<<"$pick"
    tag="$scene-${light//,/_}"
    cp "$out/$tag-rrf.png" "docs/img/rrf-$scene-$name-rrf.png"
    cp "$out/$tag-ref.png" "docs/img/rrf-$scene-$name-reference.png"
  done
  echo "worst held-out light: $worst"
done
