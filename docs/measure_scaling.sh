#!/usr/bin/env bash
# How cost grows with the work (docs/performance.md): meshes of 10K to 4M triangles on both
# backends, one process each so peak memory is that configuration's; then image size and spp.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --example scaling
x=target/release/examples/scaling
for tris in 10000 100000 1000000 4000000; do
  for b in embree bvh; do "$x" mesh "$tris" "$b"; done
done
"$x" image
