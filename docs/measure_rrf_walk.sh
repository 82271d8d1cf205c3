#!/usr/bin/env bash
# Reproduces the walkthrough measurements in docs/rrf.md ("Moving cameras"): for each point-lit
# scene, train with the scene's [rrf] light box and camera region (the defaults), then render
# held-out (camera, light) pairs with `rrf render --frames` and the path tracer's reference
# (4096 spp) with `render --frames`, and time the path tracer to the same error. Then the
# failure cases (outside the region) and a 24-frame walkthrough's frame times.
# Usage: docs/measure_rrf_walk.sh [OUT_DIR]   (default /tmp/radiant-rrf-walk; references and
# models are kept between runs: delete them to make them again)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-/tmp/radiant-rrf-walk}"
mkdir -p "$out"
cargo build --release -q
r=$PWD/target/release/radiant
res=128x128
head="eye_x,eye_y,eye_z,target_x,target_y,target_z,light_x,light_y,light_z"
rel() { "$r" compare "$1" "$2" --json | python3 -c 'import json,sys; d={x["layer"]: x for x in json.load(sys.stdin)}; print(d[sys.argv[1]]["rel_mse"])' "$3"; }
# Per-frame seconds from a --frames run's log, one per line.
frame_secs() { sed -n 's/^frame .* in \([0-9.]*\) s .*/\1/p'; }

# Held-out pairs: a 9-D Latin hypercube of 10 over the light box, the eye box and the target box
# (another seed than training's), then cases outside what was trained: an eye 300 mm behind the
# region, an eye beside it (x = 700), a look at the front half of the floor, a grazing view
# across the floor from 20 mm above it, and a light outside the box (20 mm from the green wall).
python3 - > "$out/pairs.csv" <<'PY'
import random
random.seed(2026)
lo = [80, 360, 80, 128, 123, -950, 0, 0, 280]
hi = [476, 468, 480, 428, 423, -650, 556, 548.8, 559.2]
n = 10
axes = []
for d in range(9):
    p = list(range(n)); random.shuffle(p)
    axes.append([lo[d] + (hi[d] - lo[d]) * (k + random.random()) / n for k in p])
print("eye_x,eye_y,eye_z,target_x,target_y,target_z,light_x,light_y,light_z")
for i in range(n):
    l, e, t = [axes[d][i] for d in range(3)], [axes[d][i] for d in range(3, 6)], [axes[d][i] for d in range(6, 9)]
    print(",".join("%.0f" % v for v in e + t + l))
print("278,273,-1250,278,273,400,278,450,280")   # eye behind the region
print("700,273,-800,278,273,400,278,450,280")    # eye beside it
print("278,273,-800,278,0,100,278,450,280")      # looking at the front of the floor
print("278,20,-300,278,0,500,278,450,280")       # grazing across the floor
print("278,273,-800,278,273,400,20,440,280")     # light by the green wall
PY
cases=(held-out held-out held-out held-out held-out held-out held-out held-out held-out held-out
  eye-behind eye-beside front-floor grazing light-by-wall)

# A walkthrough: 24 frames, the eye on an arc through the region, the target sweeping the back
# wall, the light circling above the blocks.
python3 - > "$out/walk.csv" <<'PY'
import math
print("eye_x,eye_y,eye_z,target_x,target_y,target_z,light_x,light_y,light_z")
for i in range(24):
    a = 2 * math.pi * i / 24
    eye = [278 + 140 * math.sin(a), 273 + 60 * math.cos(a), -800 + 100 * math.cos(a)]
    target = [278 + 200 * math.sin(a / 2), 220, 500]
    light = [278 + 150 * math.cos(a), 420, 280 + 150 * math.sin(a)]
    print(",".join("%.1f" % v for v in eye + target + light))
PY

for scene in ${SCENES:-cornell_point cornell_glossy_point}; do
  f=$PWD/scenes/$scene.toml
  echo "== $scene: training with the defaults =="
  # A kept model is reused (delete it to train again); its log says what training took.
  [ -f "$out/$scene.rrf" ] ||
    /usr/bin/time -f "train wall %e s" "$r" rrf train "$f" -o "$out/$scene.rrf" 2>&1 | grep -v '^  quad\|^  triangles' > "$out/$scene-train.log"
  cat "$out/$scene-train.log"
  [ -f "$out/$scene-ref_0014.exr" ] ||
    "$r" render "$f" --frames "$out/pairs.csv" --resolution $res --spp 4096 --seed 99 --checkpoint 0 -o "$out/$scene-ref.exr" 2>&1 | tail -1
  # Frame times: medians of 5 RRF runs (at 4 spp, rrf render's default, and 16) and 3
  # path-traced runs (64 spp), per frame.
  for k in 1 2 3; do "$r" render "$f" --frames "$out/pairs.csv" --resolution $res --spp 64 --seed 1 --checkpoint 0 -o "$out/$scene-pt64.exr" 2> "$out/$scene-pt-$k.log"; done
  for spp in ${RRF_SPPS:-4 16}; do
  for k in 1 2 3 4 5; do "$r" rrf render "$f" --model "$out/$scene.rrf" --frames "$out/pairs.csv" --resolution $res --spp $spp -o "$out/$scene-rrf$spp.exr" 2> "$out/$scene-rrf$spp-$k.log"; done
  echo "RRF at $spp spp:"
  echo "| case | eye | target | light | image relMSE | indirect relMSE | ref noise | rrf s | pt s | speedup |"
  echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
  for i in $(seq 0 14); do
    n=$(printf %04d $i)
    row=$(sed -n "$((i + 2))p" "$out/pairs.csv")
    t_rrf=$(for k in 1 2 3 4 5; do frame_secs < "$out/$scene-rrf$spp-$k.log" | sed -n "$((i + 1))p"; done | sort -g | sed -n 3p)
    t_pt=$(for k in 1 2 3; do frame_secs < "$out/$scene-pt-$k.log" | sed -n "$((i + 1))p"; done | sort -g | sed -n 2p)
    e_img=$(rel "$out/$scene-rrf${spp}_$n.exr" "$out/$scene-ref_$n.exr" beauty)
    e_ind=$(rel "$out/$scene-rrf${spp}_$n.exr" "$out/$scene-ref_$n.exr" indirect)
    e_pt=$(rel "$out/$scene-pt64_$n.exr" "$out/$scene-ref_$n.exr" beauty)
    python3 -c "
v = '$row'.split(',')
e_img, e_ind, e_pt, t_rrf, t_pt = $e_img, $e_ind, $e_pt, $t_rrf, $t_pt
t_same = t_pt * e_pt / e_img
print(f'| ${cases[$i]} | {\",\".join(v[0:3])} | {\",\".join(v[3:6])} | {\",\".join(v[6:9])} | {e_img:.2e} | {e_ind:.2e} | {e_pt * 64 / 4096:.1e} | {t_rrf:.3f} | {t_same:.2f} | {t_same / t_rrf:.0f}x |')"
  done | tee "$out/$scene-table-$spp.txt"
  done
  grep -h "warning" "$out/$scene-rrf16-1.log" | sort | uniq -c | sed 's/^/  /' || true
  echo "== $scene: walkthrough of 24 frames at $res =="
  for spp in ${RRF_SPPS:-4 16}; do
    echo "rrf render, $spp spp: $("$r" rrf render "$f" --model "$out/$scene.rrf" --frames "$out/walk.csv" --resolution $res --spp $spp -o "$out/$scene-walk-rrf.exr" 2>&1 | tail -1)"
  done
  echo "render, 64 spp: $("$r" render "$f" --frames "$out/walk.csv" --resolution $res --spp 64 --checkpoint 0 -o "$out/$scene-walk-pt.exr" 2>&1 | tail -1)"
done
