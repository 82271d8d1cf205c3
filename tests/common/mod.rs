//! Helpers shared by the integration tests.
#![allow(dead_code)]

use radiant::accel::{self, Backend};
use radiant::film::Film;
use radiant::render::{render, RenderOptions};
use radiant::scene::Scene;

/// The backends this build has: every render test runs on each.
pub fn backends() -> Vec<Backend> {
    let mut b = vec![Backend::Bvh];
    if accel::embree::AVAILABLE {
        b.push(Backend::Embree);
    }
    b
}

#[allow(clippy::too_many_arguments)]
pub fn render_with(
    scene: &Scene,
    backend: Backend,
    width: u32,
    height: u32,
    spp: u32,
    seed: u64,
    threads: usize,
    max_depth: u32,
) -> Film {
    let (accel, _) = accel::build(scene, &accel::BuildOptions::new(backend)).expect("accelerator");
    let opts = RenderOptions { width, height, spp, seed, max_depth, threads, ..Default::default() };
    render(scene, accel.as_ref(), &opts).expect("render")
}

/// A closed axis-aligned box [0, s]³ whose six walls face inward, all of `material`.
pub fn closed_box_toml(s: f32, material_toml: &str, camera: &str) -> String {
    let mut out = format!("{camera}\n{material_toml}\n");
    let c = [s / 2.0; 3];
    for axis in 0..3 {
        for side in [0.0, s] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut corners = Vec::new();
            for (a, b) in [(0.0, 0.0), (s, 0.0), (s, s), (0.0, s)] {
                let mut p = [0.0f32; 3];
                p[axis] = side;
                p[u] = a;
                p[v] = b;
                corners.push(p);
            }
            // Normal (p1−p0)×(p3−p0) points along +axis; flip the loop where that faces out.
            let normal_sign = if side == 0.0 { 1.0 } else { -1.0 };
            if normal_sign < 0.0 {
                corners.reverse();
            }
            let _ = c;
            let verts: Vec<String> = corners.iter().map(|p| format!("[{}, {}, {}]", p[0], p[1], p[2])).collect();
            out += &format!("[[quads]]\nmaterial = \"wall\"\nvertices = [{}]\n", verts.join(", "));
        }
    }
    out
}
