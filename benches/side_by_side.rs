//! Embree against the BVH, measured side by side: on a shared host whose speed drifts by ±20%
//! between criterion's groups, alternate the two backends over the same rays round by round
//! and report the median of the per-round ratios.
//!
//! `cargo bench --bench side_by_side` (about a minute). Prints, per ray set, each backend's
//! median rays/s and the median ratio with its range over the rounds.

use radiant::accel::bvh::Bvh;
use radiant::accel::Intersector;
use radiant::geometry::{Hit, Ray};
use radiant::scene::Scene;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;

const RAYS: usize = 1 << 16;
const ROUNDS: usize = 21;

fn rays_per_s(acc: &dyn Intersector, rays: &[Ray], hits: &mut [Option<Hit>]) -> f64 {
    let t = Instant::now();
    common::trace_single(acc, rays, hits);
    std::hint::black_box(&hits);
    rays.len() as f64 / t.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn compare(label: &str, scene: &Scene) {
    use radiant::accel::{build, Backend, BuildOptions};
    let bvh = Bvh::build(scene);
    let (embree, _) = build(scene, &BuildOptions::new(Backend::Embree)).expect("embree builds");
    let embree = embree.as_ref();
    let mut hits = vec![None; RAYS];
    for (kind, rays) in
        [("random", common::random_rays(scene, RAYS, 5)), ("bounce", common::bounce_rays(scene, &bvh, RAYS, 6))]
    {
        // One warm-up round each, then alternate.
        rays_per_s(&bvh, &rays, &mut hits);
        rays_per_s(embree, &rays, &mut hits);
        let (mut b, mut e, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
        for round in 0..ROUNDS {
            // Alternate which goes first, so a drift inside a round favours neither.
            let (x, y) = if round % 2 == 0 {
                let x = rays_per_s(&bvh, &rays, &mut hits);
                (x, rays_per_s(embree, &rays, &mut hits))
            } else {
                let y = rays_per_s(embree, &rays, &mut hits);
                (rays_per_s(&bvh, &rays, &mut hits), y)
            };
            b.push(x / 1e6);
            e.push(y / 1e6);
            ratio.push(y / x);
        }
        let (lo, hi) = (ratio.iter().copied().fold(f64::INFINITY, f64::min), ratio.iter().copied().fold(0.0, f64::max));
        println!(
            "{label:8} {kind:7} bvh {:6.3} M rays/s  embree {:6.3} M rays/s  embree/bvh median {:.2}x (range {lo:.2}-{hi:.2}, {ROUNDS} rounds)",
            median(b),
            median(e),
            median(ratio)
        );
    }
}

fn main() {
    // As on every rendering thread (both backends).
    radiant::accel::embree::enable_ftz_daz();
    if !radiant::accel::embree::AVAILABLE {
        println!("built without Embree: nothing to compare");
        return;
    }
    compare("cornell", &Scene::cornell_box());
    compare("mesh1M", &common::height_field(708));
}
