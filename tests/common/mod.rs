//! Helpers shared by the integration tests.
#![allow(dead_code)]

use glam::Vec3A;
use radiant::accel::{self, Backend};
use radiant::film::Film;
use radiant::geometry::{Ray, Triangle};
use radiant::render::{render, RenderOptions};
use radiant::rng::Rng;
use radiant::sampler::SamplerKind;
use radiant::scene::Scene;

/// The backends this build has: every render test runs on each (the flat one takes only
/// small scenes, which is what these tests render).
pub fn backends() -> Vec<Backend> {
    let mut b = vec![Backend::Bvh];
    if accel::embree::AVAILABLE {
        b.push(Backend::Embree);
    }
    b.push(Backend::Flat);
    b
}

/// `backends()` that can trace `scene`.
pub fn backends_for(scene: &Scene) -> Vec<Backend> {
    backends().into_iter().filter(|b| b.takes(scene)).collect()
}

/// A scene shipped in scenes/, by file name.
pub fn shipped(name: &str) -> Scene {
    Scene::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)).unwrap()
}

/// Both samplers: every property a render keeps, it keeps for each.
pub const SAMPLERS: [SamplerKind; 2] = [SamplerKind::Sobol, SamplerKind::Independent];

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
    render_sampled(scene, backend, SamplerKind::Sobol, width, height, spp, seed, threads, max_depth)
}

/// `render_with` with the given sampler.
#[allow(clippy::too_many_arguments)]
pub fn render_sampled(
    scene: &Scene,
    backend: Backend,
    sampler: SamplerKind,
    width: u32,
    height: u32,
    spp: u32,
    seed: u64,
    threads: usize,
    max_depth: u32,
) -> Film {
    let (accel, _) = accel::build(scene, &accel::BuildOptions::new(backend)).expect("accelerator");
    let opts = RenderOptions { width, height, spp, seed, max_depth, threads, sampler, ..Default::default() };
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

/// Mean over pixels and channels of (a − b)²/(b² + 0.01), as `radiant compare` reports.
pub fn rel_mse(a: &[Vec3A], b: &[Vec3A]) -> f64 {
    let mut s = 0.0;
    for (x, y) in a.iter().zip(b) {
        for c in 0..3 {
            let (x, y) = (x[c] as f64, y[c] as f64);
            s += (x - y) * (x - y) / (y * y + 0.01);
        }
    }
    s / (3 * a.len()) as f64
}

/// `n` rays from uniform points inside the scene's bounds in uniform directions.
pub fn random_rays(scene: &Scene, n: usize, seed: u64) -> Vec<Ray> {
    let b = scene.bounds();
    let mut rng = Rng::for_stream(seed, 0, 0);
    (0..n)
        .map(|_| {
            let o = b.min + (b.max - b.min) * Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let z = 1.0 - 2.0 * rng.next_f32();
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * std::f32::consts::PI * rng.next_f32();
            Ray { o, d: Vec3A::new(r * phi.cos(), r * phi.sin(), z) }
        })
        .collect()
}

/// Closest hits of `rays`, one `intersect` call each (what the ray benchmarks time).
pub fn trace_single(acc: &dyn radiant::accel::Intersector, rays: &[Ray], hits: &mut [Option<radiant::geometry::Hit>]) {
    for (r, h) in rays.iter().zip(hits.iter_mut()) {
        *h = acc.intersect(r, 0.0, f32::INFINITY);
    }
}

/// Incoherent rays as a path tracer traces them: `random_rays` find surface points (through
/// `accel`), and from each a cosine-distributed direction leaves on the side the ray came from,
/// from the offset origin the path tracer uses.
pub fn bounce_rays(scene: &Scene, accel: &dyn radiant::accel::Intersector, n: usize, seed: u64) -> Vec<Ray> {
    use radiant::sampling::{cosine_hemisphere, Frame};
    let mut rng = Rng::for_stream(seed, 1, 0);
    let mut out = Vec::with_capacity(n);
    let mut k = 0u64;
    while out.len() < n {
        let probes = random_rays(scene, n, seed.wrapping_add(1000 + k));
        k += 1;
        for r in probes {
            let Some(h) = accel.intersect(&r, 0.0, f32::INFINITY) else { continue };
            let x = r.o + r.d * h.t;
            let ng = scene.normal_raw(h.prim).normalize();
            let nf = if ng.dot(r.d) < 0.0 { ng } else { -ng };
            let o = radiant::geometry::offset_origin(x, nf, scene.prim_scale(h.prim));
            out.push(Ray { o, d: Frame::new(nf).to_world(cosine_hemisphere(rng.next_f32(), rng.next_f32())) });
            if out.len() == n {
                break;
            }
        }
    }
    out
}

/// The Cornell box's light and ceiling over an n×n height field of 2n² triangles (708 gives
/// 1,002,528): the procedural mesh of the benchmarks.
pub fn height_field(n: usize) -> Scene {
    let mut scene = Scene::cornell_box();
    let keep: Vec<usize> = (0..scene.quads.len()).filter(|&i| scene.quads[i].v00.y > 548.0).collect();
    scene.quads = keep.iter().map(|&i| scene.quads[i]).collect();
    scene.quad_materials = keep.iter().map(|&i| scene.quad_materials[i]).collect();
    let white = scene.materials.iter().position(|m| m.name == "white").unwrap_or(0) as u32;
    let h = |i: usize, j: usize| {
        let (x, z) = (i as f32 / n as f32, j as f32 / n as f32);
        Vec3A::new(x * 556.0, 100.0 + 60.0 * (x * 40.0).sin() * (z * 31.0).cos(), z * 559.0)
    };
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (h(i, j), h(i + 1, j), h(i + 1, j + 1), h(i, j + 1));
            scene.triangles.push(Triangle::new(a, b, c));
            scene.triangles.push(Triangle::new(a, c, d));
            scene.triangle_materials.extend([white, white]);
        }
    }
    scene
}
