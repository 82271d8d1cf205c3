//! The wavefront schedule of the path tracer: a batch of paths (a tile's pixels at one sample
//! index, or two with Sobol numbers) advanced stage by stage, each stage run over every live
//! path before the next, and each stage's rays handed to the backend as one batch.
//!
//! The stages are the scalar loop's (`PathTracer::arrive`, `light_sample`, `point_lights`,
//! `sample_bounce`, `continue_path`), and each path draws its numbers in the scalar order
//! (light, point light, bounce, roulette, vertex after vertex), so with the Sobol sampler a
//! path gets the same bits either way; the independent sampler's shared stream is drawn stage
//! by stage instead. What the schedule adds: a stage draws its Sobol numbers for every path in
//! one pass; light samples and bounces at Lambertian vertices run `simd::W` lanes at a time
//! (the same operations, so the same bits); the first vertex's shadow rays, coherent in pixel
//! order, go to the backend as packets.
//!
//! One turn of `wavefront` is one vertex of every live path: `arrive_all`, `light_samples`,
//! `trace_shadows`, `point_lights_all`, `bounces`, `trace_bounces`. A plain batch (Lambertian,
//! flat, lit by parallelograms: `fused`) runs `arrive`, the light sample and the
//! bounce of W lanes in one pass instead (`fused_turn`), its values kept in registers from
//! stage to stage rather than written to each stage's records and gathered back.

use super::simd::{self, Vf, V3, W};
use super::{layer, Estimator, Layers, Path, PathTracer, PrimInfo, ShadowRay, Vertex};
use crate::accel::Intersector;
use crate::bsdf::{Bsdf, BsdfSample};
use crate::geometry::{Hit, Ray};
use crate::light::mirror::Active;
use crate::light::{Emitter, Lights};
use crate::sampler::Lanes;
use crate::scene::{Material, Scene, FLAT};
use crate::Color;
use glam::Vec3A;
use std::f32::consts::FRAC_1_PI;

/// A batch of paths between stages: what the stages hand each other. Its buffers are kept
/// from batch to batch (one per thread), so they are allocated once. Public so that a bench
/// can run one stage on a fixed batch (benches/integrator.rs).
#[derive(Clone, Default)]
pub struct Batch {
    paths: Vec<Path>,
    /// Whether the live paths are at their first vertex (their shadow rays are coherent).
    first: bool,
    /// The live paths (their lanes) and the hits their rays reached.
    live: Vec<u32>,
    hits: Vec<Hit>,
    /// Each live path's vertex, and its mirror lobes where the scene has them.
    verts: Vec<Vertex>,
    lobes: Vec<Option<Active>>,
    /// Shadow rays of next-event estimation, with their lanes.
    shadow_lanes: Vec<u32>,
    shadows: Vec<ShadowRay>,
    /// The lanes a stage runs W at a time in SIMD (place in the batch, and a stage's choice).
    simple: Vec<(u32, u32)>,
    /// Each live path's bounce, and whether it aimed at the mirror lobes.
    samples: Vec<(BsdfSample, bool)>,
    /// The numbers of the current stage, one triple a live path (and the bounces' beside the
    /// light samples' in a fused turn).
    nums: Vec<(f32, f32, f32)>,
    bounce_nums: Vec<(f32, f32, f32)>,
    shadow_rays: Vec<Ray>,
    shadow_dist: Vec<f32>,
    blocked: Vec<bool>,
    /// Bounce rays, and what they hit.
    next: Vec<u32>,
    next_rays: Vec<Ray>,
    next_hits: Vec<Option<Hit>>,
}

thread_local! {
    static BATCH: std::cell::RefCell<Batch> = std::cell::RefCell::default();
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
        BATCH.with_borrow_mut(|st| {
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
        st: &mut Batch,
    ) {
        st.begin(rays, hits);
        if !MIRRORS && self.fused(lights) {
            while !st.live.is_empty() {
                self.fused_turn_any(scene, lights, rng, st);
                trace_shadows(accel, st);
                trace_bounces(accel, st);
            }
            st.end(out);
            return;
        }
        while !st.live.is_empty() {
            self.arrive_all::<MIRRORS>(scene, lights, st);
            self.light_samples(scene, lights, rng, st);
            trace_shadows(accel, st);
            self.point_lights_all(scene, lights, accel, rng, st);
            self.bounces::<MIRRORS>(scene, rng, st);
            trace_bounces(accel, st);
        }
        st.end(out);
    }

    /// Whether the batches take `fused_turn`: every material Lambertian, every light a
    /// parallelogram (and no point lights), and light samples taken (not
    /// `--estimator bsdf`). A turn draws its numbers before `arrive` decides which paths go
    /// on: a Sobol lane's depend on its pixel and index alone, so nothing changes; the
    /// independent sampler's shared stream is then drawn for the paths that end at their hit
    /// too (its order is the wavefront's own either way, tested against the scalar loop in
    /// expectation).
    fn fused(&self, lights: &Lights) -> bool {
        self.fuse
            && !self.phong
            && self.estimator != Estimator::Bsdf
            && !lights.emitters().is_empty()
            && lights.all_parallelograms()
            && lights.points().is_empty()
    }

    /// `fused_turn` for this scene: with the shading-normal steps where it has meshes with
    /// vertex normals, without them (the flat scenes' turn unchanged) where not.
    fn fused_turn_any(&self, scene: &Scene, lights: &Lights, rng: &mut Lanes, st: &mut Batch) {
        match self.smooth.is_empty() {
            true => self.fused_turn::<false>(scene, lights, rng, st),
            false => self.fused_turn::<true>(scene, lights, rng, st),
        }
    }

    /// One vertex of every live path, W lanes at a time, from its hit to its next ray:
    /// `arrive`, `light_sample`, `Lambert::sample` and `continue_path` one after the other on
    /// the lanes' registers, the same operations as theirs (the same bits), with no vertex or
    /// bounce records between them. Emission, rare, is added lane by lane.
    fn fused_turn<const SMOOTH: bool>(&self, scene: &Scene, lights: &Lights, rng: &mut Lanes, st: &mut Batch) {
        let Batch { paths, live, hits, shadow_lanes, shadows, nums, bounce_nums, next, next_rays, .. } = st;
        shadow_lanes.clear();
        shadows.clear();
        next.clear();
        next_rays.clear();
        let Some(&first) = live.first() else { return };
        let vertex = paths[first as usize].scatters;
        debug_assert!(live.iter().all(|&l| paths[l as usize].scatters == vertex));
        self.touch_prims(hits);
        rng.light_all(live, vertex, self.light_choice(lights), nums);
        rng.bounce_all(live, vertex, false, bounce_nums);
        let ends = self.max_depth != 0 && vertex >= self.max_depth;
        let roulette = self.rr_depth.is_some_and(|d| vertex + 1 >= d);
        for start in (0..live.len()).step_by(W) {
            let m = W.min(live.len() - start);
            // The chunk's records, each array one range check rather than one a lane.
            let (lane, hit, num, bounce_num) =
                (chunk(live, start), chunk(hits, start), chunk(nums, start), chunk(bounce_nums, start));
            let lane = lane.map(|l| l as usize);
            let info: [PrimInfo; W] = std::array::from_fn(|j| self.prims[hit[j].prim as usize]);
            let mats: [&Material; W] = std::array::from_fn(|j| &scene.materials[info[j].material as usize]);
            let kd = |j: usize| match mats[j].bsdf {
                Bsdf::Lambert(l) => l.kd,
                _ => unreachable!("fused turns take Lambertian scenes"),
            };

            // arrive: the hit point, emission (lane by lane), the vertex.
            let o = V3::gather(|j| paths[lane[j]].ray.o);
            let d = V3::gather(|j| paths[lane[j]].ray.d);
            let x = o.add(d.scale(simd::gather(|j| hit[j].t)));
            let wo = d.neg();
            let ng = V3::gather(|j| info[j].normal);
            let front = simd::positive(ng.dot(wo));
            let xs = x.lanes();
            for j in 0..m {
                if info[j].emits && simd::lane_set(front, j) {
                    self.add_emission(lights, &mut paths[lane[j]], mats[j], hit[j].prim, xs[j]);
                }
            }
            if ends {
                continue;
            }
            // A one-sided BSDF seen from behind absorbs: those lanes end here.
            let alive: [bool; W] = std::array::from_fn(|j| mats[j].reflects(simd::lane_set(front, j)));
            let n = V3::select(front, ng, ng.neg());
            let origin = simd::offset_origin(x, n, simd::gather(|j| info[j].scale));
            // The shading normal and where shadow rays leave from: at a flat vertex `n` and
            // `origin`, on a mesh with vertex normals `shading`'s, lane by lane.
            // (`SMOOTH`: the scene has such meshes; without, none of this is compiled in.)
            let smooth: [bool; W] = std::array::from_fn(|j| SMOOTH && info[j].smooth != FLAT);
            let smooth_lanes = simd::positive(simd::gather(|j| if smooth[j] { 1.0 } else { 0.0 }));
            let (ns, shadow_origin) = if SMOOTH && smooth.iter().any(|&s| s) {
                let (nl, ol, wl) = (n.lanes(), origin.lanes(), wo.lanes());
                let shaded: [(Vec3A, Vec3A); W] =
                    std::array::from_fn(|j| self.shading(scene, hit[j].prim, info[j], xs[j], nl[j], ol[j], wl[j]));
                (V3::gather(|j| shaded[j].0), V3::gather(|j| shaded[j].1))
            } else {
                (n, origin)
            };

            // light_sample, as `light_samples_simd`.
            let chosen: [usize; W] = std::array::from_fn(|j| lights.choose(num[j].0));
            let (u, v) = (simd::gather(|j| num[j].1), simd::gather(|j| num[j].2));
            let LightLanes { wi, pdf, mut ok, target, le } = self.parallelogram_samples(lights, chosen, x, u, v);
            let cos = ns.dot(wi);
            let wo_up = simd::positive(ns.dot(wo));
            let kd_v = V3::gather(kd);
            let f = V3::select(simd::positive(cos) & wo_up, kd_v.scale(Vf::splat(FRAC_1_PI)), V3::splat(Vec3A::ZERO));
            ok = ok & simd::not_le_zero(cos) & simd::positive(f.max_element());
            let to = target.sub(shadow_origin);
            let sdist = to.dot(to).sqrt();
            let w = match self.estimator {
                Estimator::Mis => {
                    let w = simd::power_heuristic(pdf, cos.max(Vf::ZERO) * FRAC_1_PI);
                    // Bounces never leave below the surface: there light sampling is alone.
                    let reachable = !smooth_lanes | simd::positive(n.dot(wi));
                    if SMOOTH {
                        reachable.blend(w, Vf::ONE)
                    } else {
                        w
                    }
                }
                _ => Vf::ONE,
            };
            let beta = V3::gather(|j| paths[lane[j]].beta);
            let value = beta.mul(f).mul(le).scale(cos * w / pdf);
            let (so, sd, value) = (shadow_origin.lanes(), to.div(sdist).lanes(), value.lanes());
            for j in 0..m {
                if alive[j] && simd::lane_set(ok, j) {
                    shadow_lanes.push(lane[j] as u32);
                    shadows.push(ShadowRay {
                        ray: Ray { o: so[j], d: sd[j] },
                        dist: sdist.as_array_ref()[j],
                        value: value[j],
                        layer: layer(vertex + 1),
                    });
                }
            }

            // Lambert::sample with the bounce numbers, then continue_path.
            let (u, v) = (simd::gather(|j| bounce_num[j].1), simd::gather(|j| bounce_num[j].2));
            let (wi, up, bsdf_pdf) = simd::lambert_sample(ns, wo_up, u, v);
            let weight = V3::select(up, kd_v, V3::splat(Vec3A::ZERO));
            // Around a shading normal a sample can point into the surface: it ends the path.
            let goes = simd::not_le_zero(weight.max_element());
            let goes = if SMOOTH { goes & !(smooth_lanes & !simd::not_le_zero(n.dot(wi))) } else { goes };
            let beta = beta.mul(weight);
            let q = beta.max_element().min(Vf::ONE);
            let (bs, bq, wis) = (beta.lanes(), beta.div(q).lanes(), wi.lanes());
            // Bounces leave from `origin`; shadow rays left from the same point unless smooth.
            let origins = if SMOOTH { origin.lanes() } else { so };
            for j in 0..m {
                if !alive[j] || !simd::lane_set(goes, j) {
                    continue;
                }
                let l = lane[j];
                let mut b = bs[j];
                if roulette {
                    let qj = q.as_array_ref()[j];
                    if rng.with(l, |r| r.roulette(vertex)) >= qj {
                        continue;
                    }
                    b = bq[j];
                }
                // Without roulette only the depth bound ends a path, or a throughput of zero.
                if self.rr_depth.is_none() && b == Color::ZERO {
                    continue;
                }
                let path = &mut paths[l];
                path.beta = b;
                path.scatters = vertex + 1;
                path.prev_pdf = bsdf_pdf.as_array_ref()[j];
                path.prev_x = xs[j];
                path.ray = Ray { o: origins[j], d: wis[j] };
                next.push(l as u32);
                next_rays.push(path.ray);
            }
        }
    }

    /// Reads the hits' primitive records in one tight pass before a turn shades them: on a
    /// large mesh each is a cache miss, and here the misses overlap instead of stalling the
    /// shading lane by lane.
    #[inline(always)]
    fn touch_prims(&self, hits: &[Hit]) {
        // A table that fits in a core's L2 (256 KiB of 32-byte records) misses nothing.
        if self.prims.len() > 1 << 13 {
            std::hint::black_box(hits.iter().fold(0, |a, h| a ^ self.prims[h.prim as usize].material));
        }
    }

    /// Stage 1 for every live path: emission, then the vertex and its mirror lobes; paths
    /// that end here leave the batch.
    fn arrive_all<const MIRRORS: bool>(&self, scene: &Scene, lights: &Lights, st: &mut Batch) {
        let Batch { paths, live, hits, verts, lobes, .. } = st;
        verts.clear();
        self.touch_prims(hits);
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
        lobes.clear();
        if MIRRORS {
            lobes.extend(verts.iter().map(|v| super::lobes::<true>(lights, v)));
        }
    }

    /// Stage 2 for every live path: a light sample and its shadow ray.
    fn light_samples(&self, scene: &Scene, lights: &Lights, rng: &mut Lanes, st: &mut Batch) {
        let Batch { paths, live, verts, lobes, shadow_lanes, shadows, nums, simple, .. } = st;
        shadow_lanes.clear();
        shadows.clear();
        // Every live path is at the same vertex: each turn of the loop bounces them all once.
        let Some(&first) = live.first() else { return };
        let vertex = paths[first as usize].scatters;
        debug_assert!(live.iter().all(|&l| paths[l as usize].scatters == vertex));
        rng.light_all(live, vertex, self.light_choice(lights), nums);
        // Lanes whose sample is arithmetic alone go W at a time; the rest one by one.
        let vectorised = self.estimator != Estimator::Bsdf && !lights.emitters().is_empty();
        simple.clear();
        // Every material Lambertian, every light a parallelogram, no mirror lobes: every
        // lane is simple, and the per-lane sorting below (a third of its cost) is skipped.
        if vectorised && lobes.is_empty() && !self.phong && lights.all_parallelograms() {
            simple.extend((0..live.len()).map(|k| (k as u32, lights.choose(nums[k].0) as u32)));
        }
        for (k, &lane) in live.iter().enumerate().skip(simple.len()) {
            let path = &paths[lane as usize];
            let lobe = lobes.get(k).and_then(Option::as_ref);
            if vectorised && lobe.is_none() {
                let e = lights.choose(nums[k].0);
                let lambert = matches!(verts[k].material(scene).bsdf, Bsdf::Lambert(_));
                if lambert && lights.emitters()[e].parallelogram().is_some() {
                    simple.push((k as u32, e as u32));
                    continue;
                }
            }
            if let Some(s) = self.light_sample(scene, lights, &verts[k], lobe, path, nums[k]) {
                shadow_lanes.push(lane);
                shadows.push(s);
            }
        }
        for chunk in simple.chunks(W) {
            self.light_samples_simd(scene, lights, chunk, paths, live, verts, nums, shadow_lanes, shadows);
        }
    }

    /// `light_sample` for up to W lanes (`chunk`: each lane's place in the batch and its
    /// chosen light) on Lambertian surfaces, lit by parallelograms, without mirror lobes: the
    /// same operations on W lanes at once (`simd`), so the same bits.
    #[allow(clippy::too_many_arguments)]
    fn light_samples_simd(
        &self,
        scene: &Scene,
        lights: &Lights,
        chunk: &[(u32, u32)],
        paths: &[Path],
        live: &[u32],
        verts: &[Vertex],
        nums: &[(f32, f32, f32)],
        shadow_lanes: &mut Vec<u32>,
        shadows: &mut Vec<ShadowRay>,
    ) {
        // A short chunk repeats its last lane; the copies are dropped at the end.
        let at: [(u32, u32); W] = std::array::from_fn(|j| chunk[j.min(chunk.len() - 1)]);
        // Each lane's records, looked up once (the gathers below index these arrays).
        // `from_fn`, not `array::map`, whose calls were left out of line (2% of a sample).
        let vs: [&Vertex; W] = std::array::from_fn(|j| &verts[at[j].0 as usize]);
        let ps: [&Path; W] = std::array::from_fn(|j| &paths[live[at[j].0 as usize] as usize]);
        let lane_nums: [(f32, f32, f32); W] = std::array::from_fn(|j| nums[at[j].0 as usize]);
        let kd = |j: usize| match vs[j].material(scene).bsdf {
            Bsdf::Lambert(l) => l.kd,
            _ => unreachable!("light_samples_simd takes Lambertian lanes"),
        };

        let x = V3::gather(|j| vs[j].x);
        let ns = V3::gather(|j| vs[j].ns);
        let (u, v) = (simd::gather(|j| lane_nums[j].1), simd::gather(|j| lane_nums[j].2));
        let chosen: [usize; W] = std::array::from_fn(|j| at[j].1 as usize);
        let LightLanes { wi, pdf, mut ok, target, le } = self.parallelogram_samples(lights, chosen, x, u, v);
        // light_sample: the Lambertian BRDF toward the light.
        let cos = ns.dot(wi);
        let wo_up = simd::gather(|j| if vs[j].ns.dot(vs[j].wo) > 0.0 { 1.0 } else { 0.0 });
        let f = V3::gather(|j| kd(j) * FRAC_1_PI);
        let f = V3::select(simd::positive(cos) & simd::positive(wo_up), f, V3::splat(Vec3A::ZERO));
        ok = ok & simd::not_le_zero(cos) & simd::positive(f.max_element());
        let so = V3::gather(|j| vs[j].shadow_origin);
        let to = target.sub(so);
        let sdist = to.dot(to).sqrt();
        let w = match self.estimator {
            Estimator::Mis => {
                let n = V3::gather(|j| vs[j].n);
                let flat = simd::gather(|j| if vs[j].smooth { 0.0 } else { 1.0 });
                let reachable = simd::positive(flat) | simd::positive(n.dot(wi));
                let bsdf_pdf = cos.max(Vf::ZERO) * FRAC_1_PI;
                reachable.blend(simd::power_heuristic(pdf, bsdf_pdf), Vf::ONE)
            }
            _ => Vf::ONE,
        };
        let beta = V3::gather(|j| ps[j].beta);
        let value = beta.mul(f).mul(le).scale(cos * w / pdf);
        let (so, d, value) = (so.lanes(), to.div(sdist).lanes(), value.lanes());
        for (j, &(k, _)) in chunk.iter().enumerate() {
            if simd::lane_set(ok, j) {
                shadow_lanes.push(live[k as usize]);
                shadows.push(ShadowRay {
                    ray: Ray { o: so[j], d: d[j] },
                    dist: sdist.as_array_ref()[j],
                    value: value[j],
                    layer: layer(ps[j].scatters + 1),
                });
            }
        }
    }

    /// `Lights::sample` on W lanes: a point on lane j's parallelogram light `chosen[j]` at
    /// (u, v), seen from x, with the shadow ray's target just off the light (`offset_origin`).
    #[inline(always)]
    fn parallelogram_samples(&self, lights: &Lights, chosen: [usize; W], x: V3, u: Vf, v: Vf) -> LightLanes {
        // One light (a Cornell box's): its values once for every lane, not gathered lane by lane.
        // Written out apart from the gathered form below (the same operations): merged into one
        // path through the light's values, the turn ran 0.4% more instructions (callgrind).
        if let [e] = lights.emitters() {
            let [c0, c1, c2] = e.parallelogram().expect("a parallelogram light");
            let p = V3::splat(c0).add(V3::splat(c1).scale(u)).add(V3::splat(c2).scale(v));
            let to = p.sub(x);
            let d2 = to.dot(to);
            let dist = d2.sqrt();
            let wi = to.div(dist);
            let ne = V3::splat(e.normal);
            let cos_l = -ne.dot(wi);
            let pdf = Vf::splat(lights.pmf(0) / e.area) * d2 / cos_l;
            let ok = simd::not_le_zero(cos_l) & simd::nonzero(dist) & pdf.is_finite();
            let target = simd::offset_origin(p, ne, Vf::splat(self.prims[e.prim as usize].scale));
            return LightLanes { wi, pdf, ok, target, le: V3::splat(e.le) };
        }
        let es: [&Emitter; W] = std::array::from_fn(|j| &lights.emitters()[chosen[j]]);
        let corners: [[Vec3A; 3]; W] = std::array::from_fn(|j| es[j].parallelogram().expect("a parallelogram light"));
        let p = V3::gather(|j| corners[j][0])
            .add(V3::gather(|j| corners[j][1]).scale(u))
            .add(V3::gather(|j| corners[j][2]).scale(v));
        let to = p.sub(x);
        let d2 = to.dot(to);
        let dist = d2.sqrt();
        let wi = to.div(dist);
        let ne = V3::gather(|j| es[j].normal);
        let cos_l = -ne.dot(wi);
        let pmf_area = simd::gather(|j| lights.pmf(chosen[j]) / es[j].area);
        let pdf = pmf_area * d2 / cos_l;
        let ok = simd::not_le_zero(cos_l) & simd::nonzero(dist) & pdf.is_finite();
        let target = simd::offset_origin(p, ne, simd::gather(|j| self.prims[es[j].prim as usize].scale));
        LightLanes { wi, pdf, ok, target, le: V3::gather(|j| es[j].le) }
    }

    /// Stage 2b for every live path (each point light's shadow ray is traced on its own).
    fn point_lights_all(
        &self,
        scene: &Scene,
        lights: &Lights,
        accel: &dyn Intersector,
        rng: &mut Lanes,
        st: &mut Batch,
    ) {
        if lights.points().is_empty() {
            return;
        }
        let Batch { paths, live, verts, .. } = st;
        for (k, &lane) in live.iter().enumerate() {
            let path = &mut paths[lane as usize];
            rng.with(lane as usize, |r| self.point_lights(scene, lights, accel, &verts[k], path, r));
        }
    }

    /// Stage 3 for every live path: the bounce; the paths that go on make the next batch of
    /// rays.
    fn bounces<const MIRRORS: bool>(&self, scene: &Scene, rng: &mut Lanes, st: &mut Batch) {
        let Batch { paths, live, verts, lobes, next, next_rays, nums, simple, samples, .. } = st;
        next.clear();
        next_rays.clear();
        let Some(&first) = live.first() else { return };
        rng.bounce_all(live, paths[first as usize].scatters, self.lobe_choice::<MIRRORS>(), nums);
        // Lambertian lanes without mirror lobes are sampled W at a time, the rest one by
        // one; then every path continues in batch order.
        simple.clear();
        samples.clear();
        // A SIMD lane's place in `samples`, filled by `lambert_samples_simd` below.
        let unset = (BsdfSample { wi: Vec3A::ZERO, weight: Color::ZERO, pdf: 0.0 }, false);
        // Every material Lambertian and no mirror lobes: every lane is simple.
        if lobes.is_empty() && !self.phong {
            simple.extend((0..verts.len() as u32).map(|k| (k, 0)));
            samples.resize(verts.len(), unset);
        }
        for (k, v) in verts.iter().enumerate().skip(simple.len()) {
            let lobe = lobes.get(k).and_then(Option::as_ref);
            if lobe.is_none() && matches!(v.material(scene).bsdf, Bsdf::Lambert(_)) {
                simple.push((k as u32, 0));
                samples.push(unset);
            } else {
                samples.push(self.sample_bounce::<MIRRORS>(scene, v, lobe, nums[k]));
            }
        }
        for chunk in simple.chunks(W) {
            lambert_samples_simd(scene, chunk, verts, nums, samples);
        }
        for (k, &lane) in live.iter().enumerate() {
            let path = &mut paths[lane as usize];
            let roulette = |v| rng.with(lane as usize, |r| r.roulette(v));
            let (s, from_lobes) = samples[k];
            if self.continue_path(&verts[k], path, s, from_lobes, roulette) {
                next.push(lane);
                next_rays.push(path.ray);
            }
        }
    }
}

/// Lanes `start..start + W` of `v`; a short last chunk repeats its last lane (copies that the
/// caller drops).
#[inline(always)]
fn chunk<T: Copy>(v: &[T], start: usize) -> [T; W] {
    match v.get(start..start + W) {
        Some(s) => std::array::from_fn(|j| s[j]),
        None => std::array::from_fn(|j| v[(start + j).min(v.len() - 1)]),
    }
}

/// W light samples (`PathTracer::parallelogram_samples`): direction, density by solid angle,
/// which lanes have one, the shadow ray's target, and the light's radiance.
struct LightLanes {
    wi: V3,
    pdf: Vf,
    ok: Vf,
    target: V3,
    le: V3,
}

/// `Lambert::sample` at up to W vertices (`chunk`: their places in the batch), each with
/// its bounce numbers: the same operations on W lanes at once (`simd`), so the same bits.
fn lambert_samples_simd(
    scene: &Scene,
    chunk: &[(u32, u32)],
    verts: &[Vertex],
    nums: &[(f32, f32, f32)],
    samples: &mut [(BsdfSample, bool)],
) {
    let at: [usize; W] = std::array::from_fn(|j| chunk[j.min(chunk.len() - 1)].0 as usize);
    let vs: [&Vertex; W] = std::array::from_fn(|j| &verts[at[j]]);
    let (u, v) = (simd::gather(|j| nums[at[j]].1), simd::gather(|j| nums[at[j]].2));
    let n = V3::gather(|j| vs[j].ns);
    let wo_up = simd::gather(|j| if vs[j].ns.dot(vs[j].wo) > 0.0 { 1.0 } else { 0.0 });
    let (wi, up, pdf) = simd::lambert_sample(n, simd::positive(wo_up), u, v);
    let wi = wi.lanes();
    for (j, &(k, _)) in chunk.iter().enumerate() {
        let Bsdf::Lambert(l) = vs[j].material(scene).bsdf else { unreachable!("Lambertian lanes") };
        let weight = if simd::lane_set(up, j) { l.kd } else { Color::ZERO };
        samples[k as usize] = (BsdfSample { wi: wi[j], weight, pdf: pdf.as_array_ref()[j] }, false);
    }
}

/// The batch's shadow rays, traced together; each unblocked one adds its value. At the first
/// vertex they leave neighbouring pixels for the same light, in pixel order: coherent enough
/// for packets (1.7× single rays, docs/performance.md), unlike every later batch.
fn trace_shadows(accel: &dyn Intersector, st: &mut Batch) {
    let Batch { paths, first, shadow_lanes, shadows, shadow_rays, shadow_dist, blocked, .. } = st;
    shadow_rays.clear();
    shadow_rays.extend(shadows.iter().map(|s| s.ray));
    shadow_dist.clear();
    shadow_dist.extend(shadows.iter().map(|s| s.dist));
    blocked.clear();
    blocked.resize(shadows.len(), false);
    if *first {
        accel.occluded_coherent(shadow_rays, shadow_dist, blocked);
    } else {
        accel.occluded_batch(shadow_rays, shadow_dist, blocked);
    }
    for ((&lane, s), &b) in shadow_lanes.iter().zip(shadows.iter()).zip(blocked.iter()) {
        if !b {
            paths[lane as usize].out[s.layer] += s.value;
        }
    }
}

/// The batch's bounce rays, traced together; paths whose ray leaves the scene end.
fn trace_bounces(accel: &dyn Intersector, st: &mut Batch) {
    let Batch { live, hits, next, next_rays, next_hits, first, .. } = st;
    *first = false;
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

impl Batch {
    /// Camera paths along `rays`; those with a hit (`hits`) are live.
    pub fn begin(&mut self, rays: &[Ray], hits: &[Option<Hit>]) {
        self.paths.clear();
        self.paths.extend(rays.iter().map(|&r| Path::new(r)));
        self.live.clear();
        self.hits.clear();
        for (lane, h) in hits.iter().enumerate() {
            if let Some(h) = h {
                self.live.push(lane as u32);
                self.hits.push(*h);
            }
        }
        self.first = true;
    }

    /// Becomes a copy of `other`, in the buffers it has (a bench's fixed batch, restored
    /// before each run of a stage without allocating).
    pub fn copy_from(&mut self, other: &Batch) {
        self.paths.clone_from(&other.paths);
        self.first = other.first;
        self.live.clone_from(&other.live);
        self.hits.clone_from(&other.hits);
        self.verts.clone_from(&other.verts);
        self.lobes.clone_from(&other.lobes);
        self.shadow_lanes.clone_from(&other.shadow_lanes);
        self.shadows.clone_from(&other.shadows);
        self.simple.clone_from(&other.simple);
        self.samples.clone_from(&other.samples);
        self.nums.clone_from(&other.nums);
        self.bounce_nums.clone_from(&other.bounce_nums);
        self.shadow_rays.clone_from(&other.shadow_rays);
        self.shadow_dist.clone_from(&other.shadow_dist);
        self.blocked.clone_from(&other.blocked);
        self.next.clone_from(&other.next);
        self.next_rays.clone_from(&other.next_rays);
        self.next_hits.clone_from(&other.next_hits);
    }

    /// How many paths are still being traced.
    pub fn live(&self) -> usize {
        self.live.len()
    }

    /// What each path has gathered, by lane.
    pub fn end(&self, out: &mut [Layers]) {
        for (o, p) in out.iter_mut().zip(&self.paths) {
            *o = p.out;
        }
    }
}

/// The stages one at a time, for benches: `li_batch` is `Batch::begin`, then while paths are
/// live `stage_arrive`, `stage_light`, `stage_shadows`, `stage_points`, `stage_bounce`,
/// `stage_trace` (or, for a plain batch, `stage_fused`, `stage_shadows`, `stage_trace`), then
/// `Batch::end`.
impl PathTracer {
    pub fn stage_arrive(&self, scene: &Scene, lights: &Lights, b: &mut Batch) {
        match self.mirrors(lights) {
            true => self.arrive_all::<true>(scene, lights, b),
            false => self.arrive_all::<false>(scene, lights, b),
        }
    }

    pub fn stage_light(&self, scene: &Scene, lights: &Lights, rng: &mut Lanes, b: &mut Batch) {
        self.light_samples(scene, lights, rng, b)
    }

    pub fn stage_shadows(&self, accel: &dyn Intersector, b: &mut Batch) {
        trace_shadows(accel, b)
    }

    pub fn stage_points(
        &self,
        scene: &Scene,
        lights: &Lights,
        accel: &dyn Intersector,
        rng: &mut Lanes,
        b: &mut Batch,
    ) {
        self.point_lights_all(scene, lights, accel, rng, b)
    }

    pub fn stage_bounce(&self, scene: &Scene, lights: &Lights, rng: &mut Lanes, b: &mut Batch) {
        match self.mirrors(lights) {
            true => self.bounces::<true>(scene, rng, b),
            false => self.bounces::<false>(scene, rng, b),
        }
    }

    pub fn stage_trace(&self, accel: &dyn Intersector, b: &mut Batch) {
        trace_bounces(accel, b)
    }

    /// `fused_turn`, the stages from `stage_arrive` to `stage_bounce` in one pass, where the
    /// batch takes it (`fuse`, a plain scene); false (nothing run) elsewhere.
    pub fn stage_fused(&self, scene: &Scene, lights: &Lights, rng: &mut Lanes, b: &mut Batch) -> bool {
        let fused = !self.mirrors(lights) && self.fused(lights);
        if fused {
            self.fused_turn_any(scene, lights, rng, b);
        }
        fused
    }
}
