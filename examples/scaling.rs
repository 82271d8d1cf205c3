//! How cost grows with the work, one configuration per process (so peak memory is its own):
//!   cargo run --release --example scaling -- mesh TRIANGLES BACKEND
//!   cargo run --release --example scaling -- image
//! docs/measure_scaling.sh runs the set that docs/performance.md reports.

#[path = "../tests/common/mod.rs"]
mod common;

use radiant::accel::{build, Backend, BuildOptions};
use radiant::render::{render, RenderOptions};
use radiant::scene::Scene;
use std::time::Instant;

/// VmRSS and VmHWM (peak) of this process in MiB.
fn memory() -> (f64, f64) {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |k: &str| {
        s.lines()
            .find(|l| l.starts_with(k))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
            / 1024.0
    };
    (field("VmRSS:"), field("VmHWM:"))
}

fn time_render(scene: &Scene, backend: Backend, w: u32, h: u32, spp: u32) -> f64 {
    let (acc, _) = build(scene, &BuildOptions::new(backend)).unwrap();
    let opts = RenderOptions { width: w, height: h, spp, ..Default::default() };
    let t = Instant::now();
    render(scene, acc.as_ref(), &opts).unwrap();
    t.elapsed().as_secs_f64()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("mesh") => {
            let tris: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
            let backend = if args.get(2).map(String::as_str) == Some("bvh") { Backend::Bvh } else { Backend::Embree };
            let n = ((tris / 2) as f64).sqrt().round() as usize;
            let scene = common::height_field(n);
            let before = memory().0;
            let t = Instant::now();
            let (acc, _) = build(&scene, &BuildOptions::new(backend)).unwrap();
            let build_s = t.elapsed().as_secs_f64();
            let after = memory().0;
            let opts = RenderOptions { width: 64, height: 64, spp: 64, ..Default::default() };
            let t = Instant::now();
            render(&scene, acc.as_ref(), &opts).unwrap();
            let per_sample = t.elapsed().as_secs_f64() / (64.0 * 64.0 * 64.0);
            let peak = memory().1;
            println!(
                "mesh {:>9} triangles {:<6} build {:>8.1} ms  accel {:>7.1} MiB  peak {:>7.1} MiB  {:>6.2} µs/sample (2 threads)",
                scene.triangles.len(),
                format!("{backend:?}").to_lowercase(),
                build_s * 1e3,
                after - before,
                peak,
                per_sample * 1e6
            );
        }
        Some("image") => {
            let scene = Scene::cornell_box();
            for b in [Backend::Bvh, Backend::Embree] {
                for (w, spp) in [(64, 64), (128, 64), (256, 64), (128, 16), (128, 256)] {
                    let s = time_render(&scene, b, w, w, spp);
                    let per = s / (w as f64 * w as f64 * spp as f64) * 1e6;
                    println!(
                        "image {:<6} {w:>4}x{w:<4} {spp:>4} spp  {s:>7.3} s  {per:.3} µs/sample",
                        format!("{b:?}").to_lowercase()
                    );
                }
            }
        }
        _ => eprintln!("usage: scaling mesh TRIANGLES embree|bvh | scaling image"),
    }
}
