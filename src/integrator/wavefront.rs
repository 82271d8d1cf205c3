//! The wavefront schedule of the path tracer: a batch of paths (a tile's pixels at one sample
//! index) advanced stage by stage, each stage run over every live path before the next, and
//! each stage's rays handed to the backend as one batch.
//!
//! The stages are the scalar loop's (`PathTracer::arrive`, `light_sample`, `point_lights`,
//! `bounce`), and each path draws its numbers in the scalar order (light, point light,
//! bounce, roulette, vertex after vertex), so with the Sobol sampler a path gets the same bits
//! either way; the independent sampler's shared stream is drawn stage by stage instead.

use super::{lobes, Layers, Path, PathTracer, ShadowRay, Vertex};
use crate::accel::Intersector;
use crate::geometry::{Hit, Ray};
use crate::light::mirror::Active;
use crate::light::Lights;
use crate::sampler::Lanes;
use crate::scene::Scene;

/// What a batch's stages hand each other, kept between batches so its buffers are allocated
/// once per thread.
#[derive(Default)]
struct Stages {
    paths: Vec<Path>,
    /// The live paths (their lanes) and the hits their rays reached.
    live: Vec<u32>,
    hits: Vec<Hit>,
    /// Each live path's vertex, and its mirror lobes where the scene has them.
    verts: Vec<Vertex>,
    lobes: Vec<Option<Active>>,
    /// Shadow rays of next-event estimation, with their lanes.
    shadow_lanes: Vec<u32>,
    shadows: Vec<ShadowRay>,
    /// The numbers of the current stage, one triple a live path.
    nums: Vec<(f32, f32, f32)>,
    shadow_rays: Vec<Ray>,
    shadow_dist: Vec<f32>,
    blocked: Vec<bool>,
    /// Bounce rays, and what they hit.
    next: Vec<u32>,
    next_rays: Vec<Ray>,
    next_hits: Vec<Option<Hit>>,
}

thread_local! {
    static STAGES: std::cell::RefCell<Stages> = std::cell::RefCell::default();
}

impl PathTracer {
    /// Radiance along a batch of camera rays whose closest hits the caller traced, split into
    /// layers: `out[i]` for `rays[i]`, drawing lane i's numbers from `rng`.
    #[allow(clippy::too_many_arguments)]
    pub fn li_batch(
        &self,
        scene: &Scene,
        lights: &Lights,
        accel: &dyn Intersector,
        rays: &[Ray],
        hits: &[Option<Hit>],
        rng: &mut Lanes,
        out: &mut [Layers],
    ) {
        STAGES.with_borrow_mut(|st| {
            if self.mirrors(lights) {
                self.wavefront::<true>(scene, lights, accel, rays, hits, rng, out, st)
            } else {
                self.wavefront::<false>(scene, lights, accel, rays, hits, rng, out, st)
            }
        })
    }

    /// `li_batch`'s loop: one vertex of every live path per turn.
    #[allow(clippy::too_many_arguments)]
    fn wavefront<const MIRRORS: bool>(
        &self,
        scene: &Scene,
        lights: &Lights,
        accel: &dyn Intersector,
        rays: &[Ray],
        hits: &[Option<Hit>],
        rng: &mut Lanes,
        out: &mut [Layers],
        st: &mut Stages,
    ) {
        st.paths.clear();
        st.paths.extend(rays.iter().map(|&r| Path::new(r)));
        st.live.clear();
        st.hits.clear();
        for (lane, h) in hits.iter().enumerate() {
            if let Some(h) = h {
                st.live.push(lane as u32);
                st.hits.push(*h);
            }
        }
        while !st.live.is_empty() {
            self.arrive_all(scene, lights, st);
            st.lobes.clear();
            if MIRRORS {
                st.lobes.extend(st.verts.iter().map(|v| lobes::<true>(lights, v)));
            }
            self.light_samples(scene, lights, rng, st);
            trace_shadows(accel, st);
            self.point_lights_all(scene, lights, accel, rng, st);
            self.bounces::<MIRRORS>(scene, rng, st);
            trace_bounces(accel, st);
        }
        for (o, p) in out.iter_mut().zip(&st.paths) {
            *o = p.out;
        }
    }

    /// Stage 1 for every live path: emission, then the vertex; paths that end here leave the
    /// batch.
    fn arrive_all(&self, scene: &Scene, lights: &Lights, st: &mut Stages) {
        let Stages { paths, live, hits, verts, .. } = st;
        verts.clear();
        let mut k = 0;
        for i in 0..live.len() {
            let lane = live[i];
            if let Some(v) = self.arrive(scene, lights, &mut paths[lane as usize], hits[i]) {
                live[k] = lane;
                verts.push(v);
                k += 1;
            }
        }
        live.truncate(k);
    }

    /// Stage 2 for every live path: a light sample and its shadow ray.
    fn light_samples(&self, scene: &Scene, lights: &Lights, rng: &mut Lanes, st: &mut Stages) {
        let Stages { paths, live, verts, lobes, shadow_lanes, shadows, nums, .. } = st;
        shadow_lanes.clear();
        shadows.clear();
        // Every live path is at the same vertex: each turn of the loop bounces them all once.
        let Some(&first) = live.first() else { return };
        let vertex = paths[first as usize].scatters;
        debug_assert!(live.iter().all(|&l| paths[l as usize].scatters == vertex));
        rng.light_all(live, vertex, nums);
        for (k, &lane) in live.iter().enumerate() {
            let path = &paths[lane as usize];
            let lobe = lobes.get(k).and_then(Option::as_ref);
            if let Some(s) = self.light_sample(scene, lights, &verts[k], lobe, path, nums[k]) {
                shadow_lanes.push(lane);
                shadows.push(s);
            }
        }
    }

    /// Stage 2b for every live path (each point light's shadow ray is traced on its own).
    fn point_lights_all(
        &self,
        scene: &Scene,
        lights: &Lights,
        accel: &dyn Intersector,
        rng: &mut Lanes,
        st: &mut Stages,
    ) {
        if lights.points().is_empty() {
            return;
        }
        let Stages { paths, live, verts, .. } = st;
        for (k, &lane) in live.iter().enumerate() {
            let path = &mut paths[lane as usize];
            rng.with(lane as usize, |r| self.point_lights(scene, lights, accel, &verts[k], path, r));
        }
    }

    /// Stage 3 for every live path: the bounce; the paths that go on make the next batch of
    /// rays.
    fn bounces<const MIRRORS: bool>(&self, scene: &Scene, rng: &mut Lanes, st: &mut Stages) {
        let Stages { paths, live, verts, lobes, next, next_rays, nums, .. } = st;
        next.clear();
        next_rays.clear();
        let Some(&first) = live.first() else { return };
        rng.bounce_all(live, paths[first as usize].scatters, nums);
        for (k, &lane) in live.iter().enumerate() {
            let path = &mut paths[lane as usize];
            let lobe = lobes.get(k).and_then(Option::as_ref);
            let roulette = |v| rng.with(lane as usize, |r| r.roulette(v));
            if self.bounce::<MIRRORS>(scene, &verts[k], lobe, path, nums[k], roulette) {
                next.push(lane);
                next_rays.push(path.ray);
            }
        }
    }
}

/// The batch's shadow rays, traced together; each unblocked one adds its value.
fn trace_shadows(accel: &dyn Intersector, st: &mut Stages) {
    let Stages { paths, shadow_lanes, shadows, shadow_rays, shadow_dist, blocked, .. } = st;
    shadow_rays.clear();
    shadow_rays.extend(shadows.iter().map(|s| s.ray));
    shadow_dist.clear();
    shadow_dist.extend(shadows.iter().map(|s| s.dist));
    blocked.clear();
    blocked.resize(shadows.len(), false);
    accel.occluded_batch(shadow_rays, shadow_dist, blocked);
    for ((&lane, s), &b) in shadow_lanes.iter().zip(shadows.iter()).zip(blocked.iter()) {
        if !b {
            paths[lane as usize].out[s.layer] += s.value;
        }
    }
}

/// The batch's bounce rays, traced together; paths whose ray leaves the scene end.
fn trace_bounces(accel: &dyn Intersector, st: &mut Stages) {
    let Stages { live, hits, next, next_rays, next_hits, .. } = st;
    next_hits.clear();
    next_hits.resize(next_rays.len(), None);
    accel.intersect_batch(next_rays, next_hits);
    live.clear();
    hits.clear();
    for (&lane, h) in next.iter().zip(next_hits.iter()) {
        if let Some(h) = h {
            live.push(lane);
            hits.push(*h);
        }
    }
}
