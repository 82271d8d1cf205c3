//! The path tracer and its split estimators.
//!
//! One camera path is traced with next-event estimation at every vertex, combined with BRDF
//! sampling by the power heuristic. Each contribution goes to the layer given by the number
//! of scattering events on its path: `emitted` (0: the camera sees an emitter), `direct` (1)
//! and `indirect` (≥ 2). The beauty image is their sum, sample by sample.

use crate::accel::Intersector;
use crate::bsdf::BsdfSample;
use crate::geometry::shading::SmoothFace;
use crate::geometry::{offset_origin, Hit, Ray};
use crate::light::mirror::{self, Active};
use crate::light::Lights;
use crate::sampler::Sampler;
use crate::sampling::power_heuristic;
use crate::scene::{Material, Scene, Shape, FLAT};
use crate::Color;
use glam::Vec3A;

mod simd;
pub mod wavefront;

/// The largest f32 below 1.
const ONE_BELOW: f32 = 1.0 - f32::EPSILON / 2.0;

/// The three layers of one sample, in the order `LAYERS` names them.
pub type Layers = crate::film::Sample;
/// The film layers the path tracer fills: light seen directly, light by next-event estimation
/// (and MIS), and light after more than one bounce.
pub const LAYERS: [&str; crate::film::LAYERS] = ["emitted", "direct", "indirect"];

/// Which layer a path with `scatters` scattering events belongs to.
#[inline]
fn layer(scatters: u32) -> usize {
    scatters.min(2) as usize
}

/// How direct light is estimated at each path vertex (the `direct` layer, and likewise at
/// every later vertex so all layers stay unbiased).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Estimator {
    /// Light sampling only: emitters reached by BRDF sampling add nothing.
    Light,
    /// BRDF sampling only: no shadow rays.
    Bsdf,
    /// Both, combined by the power heuristic.
    #[default]
    Mis,
}

/// How the paths of a tile are scheduled; both run the same stages and draw the same numbers
/// per path, so with the Sobol sampler their images are bit-identical.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Integrator {
    /// A tile's paths advanced stage by stage, each stage's rays traced as one batch
    /// (`wavefront.rs`).
    #[default]
    Wavefront,
    /// One path at a time from camera to its end: the readable reference.
    Scalar,
}

/// What the inner loop needs of a primitive, computed once per render rather than per hit.
#[derive(Clone, Copy, Debug)]
pub struct PrimInfo {
    /// Unit geometric normal.
    pub normal: Vec3A,
    /// Largest vertex coordinate magnitude, for the self-intersection offset.
    pub scale: f32,
    /// Its entry in the tracer's smooth faces, or `scene::FLAT`.
    pub smooth: u32,
    /// Its material's index in `Scene::materials` (in what was the record's padding, so a
    /// hit's shading reads one record, not a second array too).
    pub material: u32,
    /// Whether that material emits (a fused turn tests every hit for emission).
    pub emits: bool,
}

// The material index and the emission flag ride in the padding: the record stays 32 bytes.
const _: () = assert!(std::mem::size_of::<PrimInfo>() == 32);

/// Radiance reflected toward `wo` at `x` from one point light chosen with `u_sel`, divided by
/// the probability of the choice; zero when it is shadowed (the shadow ray leaves from
/// `origin`, the offset `x`) or behind the shading normal `n`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn point_light(
    lights: &Lights,
    accel: &dyn Intersector,
    mat: &crate::scene::Material,
    x: Vec3A,
    origin: Vec3A,
    n: Vec3A,
    wo: Vec3A,
    u_sel: f32,
) -> Color {
    let Some(ps) = lights.sample_point(x, u_sel) else { return Color::ZERO };
    let cos = n.dot(ps.wi);
    if cos <= 0.0 {
        return Color::ZERO;
    }
    let f = mat.bsdf.eval(n, wo, ps.wi);
    let to = ps.p - origin;
    let dist = to.length();
    if f.max_element() <= 0.0 || accel.occluded(&Ray { o: origin, d: to / dist }, 0.0, dist) {
        return Color::ZERO;
    }
    f * ps.li * (cos / ps.pmf)
}

#[derive(Clone, Debug)]
pub struct PathTracer {
    /// Maximum number of scattering events on a path; 0 = unbounded.
    pub max_depth: u32,
    /// Russian roulette starts once a path has this many scattering events; `None` = never
    /// (then `max_depth` must be set).
    pub rr_depth: Option<u32>,
    pub estimator: Estimator,
    /// Bounces also aim at point lights' mirror images in glossy quads (`light::mirror`).
    pub mirror_sampling: bool,
    /// The wavefront runs a batch of plain vertices as one fused pass (`wavefront::fused`; on
    /// by default); off, stage by stage, as for every other batch (for benches and tests).
    pub fuse: bool,
    prims: Vec<PrimInfo>,
    smooth: Vec<SmoothFace>,
    /// Some material is Phong, whose bounces choose a lobe.
    phong: bool,
}

impl PathTracer {
    pub fn new(scene: &Scene, max_depth: u32) -> PathTracer {
        let mut smooth = Vec::new();
        let prims = (0..scene.prim_count() as u32)
            .map(|p| {
                let face = scene.vertex_normals_of(p).map(|&ns| match scene.shape(p) {
                    Shape::Quad(q) => SmoothFace::quad(&q, ns),
                    Shape::Triangle(t) => SmoothFace::triangle(t.v, [ns[0], ns[1], ns[2]]),
                });
                let index = face.map_or(FLAT, |f| {
                    smooth.push(f);
                    (smooth.len() - 1) as u32
                });
                PrimInfo {
                    normal: scene.normal_raw(p).normalize(),
                    scale: scene.prim_scale(p),
                    smooth: index,
                    material: scene.material_index(p),
                    emits: scene.materials[scene.material_index(p) as usize].emission.max_element() > 0.0,
                }
            })
            .collect();
        let phong = scene.materials.iter().any(|m| matches!(m.bsdf, crate::bsdf::Bsdf::Phong(_)));
        PathTracer {
            max_depth,
            rr_depth: Some(5),
            estimator: Estimator::Mis,
            mirror_sampling: true,
            fuse: true,
            prims,
            smooth,
            phong,
        }
    }

    /// The normal to shade with at `x` on `prim` (`info`), seen from `wo` on the side of `n`
    /// (the geometric normal facing `wo`), and where shadow rays leave from: the interpolated
    /// vertex normal turned to that side and `x` lifted onto the smooth surface it describes,
    /// or `n` and `origin` themselves where the primitive is flat or where the interpolated
    /// normal would hide the viewer (docs/stability.md: shading normals).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn shading(
        &self,
        scene: &Scene,
        prim: u32,
        info: PrimInfo,
        x: Vec3A,
        n: Vec3A,
        origin: Vec3A,
        wo: Vec3A,
    ) -> (Vec3A, Vec3A) {
        if info.smooth == FLAT {
            return (n, origin);
        }
        let face = &self.smooth[info.smooth as usize];
        let w = face.weights(x, scene.quads.get(prim as usize));
        let Some(s) = face.normal_raw(w).try_normalize() else { return (n, origin) };
        // A file's normals may face either way round its winding: take the shaded side's.
        let side = if s.dot(n) < 0.0 { -1.0 } else { 1.0 };
        let s = side * s;
        if s.dot(wo) <= 0.0 {
            return (n, origin);
        }
        (s, offset_origin(face.lifted(x, w, side), n, info.scale))
    }

    /// The cached normal and offset scale of a primitive.
    #[inline]
    pub fn prim(&self, prim: u32) -> PrimInfo {
        self.prims[prim as usize]
    }

    /// Radiance along a camera ray whose closest hit `first` the caller traced, split into
    /// layers.
    pub fn li(
        &self,
        scene: &Scene,
        lights: &Lights,
        accel: &dyn Intersector,
        ray: Ray,
        first: Option<Hit>,
        rng: &mut Sampler,
    ) -> Layers {
        // Two instances of one loop: scenes without mirror images run none of their code.
        if self.mirrors(lights) {
            self.trace::<true>(scene, lights, accel, ray, first, rng)
        } else {
            self.trace::<false>(scene, lights, accel, ray, first, rng)
        }
    }

    /// Whether bounces also aim at point lights' mirror images in this scene.
    fn mirrors(&self, lights: &Lights) -> bool {
        self.mirror_sampling && !lights.mirrors().is_empty()
    }

    /// Whether light samples choose among area lights (there are several). The sampler draws
    /// no number for a choice with one outcome: a one-light Lambertian box makes none.
    fn light_choice(&self, lights: &Lights) -> bool {
        lights.emitters().len() > 1
    }

    /// Whether bounces choose a lobe: a Phong material's, or between the BRDF and mirror lobes.
    fn lobe_choice<const MIRRORS: bool>(&self) -> bool {
        MIRRORS || self.phong
    }

    /// `li`'s loop, one path from vertex to vertex: the stages below in order, each ray traced
    /// as soon as it is made. `wavefront` runs the same stages over a batch of paths.
    #[inline(always)]
    fn trace<const MIRRORS: bool>(
        &self,
        scene: &Scene,
        lights: &Lights,
        accel: &dyn Intersector,
        ray: Ray,
        first: Option<Hit>,
        rng: &mut Sampler,
    ) -> Layers {
        let mut path = Path::new(ray);
        let Some(mut hit) = first else {
            return path.out;
        };
        let (choose_light, choose_lobe) = (self.light_choice(lights), self.lobe_choice::<MIRRORS>());
        while let Some(v) = self.arrive(scene, lights, &mut path, hit) {
            let lobes = lobes::<MIRRORS>(lights, &v);
            let nums = rng.light(path.scatters, choose_light);
            if let Some(s) = self.light_sample(scene, lights, &v, lobes.as_ref(), &path, nums) {
                if !accel.shadowed(&s.ray, s.dist) {
                    path.out[s.layer] += s.value;
                }
            }
            self.point_lights(scene, lights, accel, &v, &mut path, rng);
            let nums = rng.bounce(path.scatters, choose_lobe);
            if !self.bounce::<MIRRORS>(scene, &v, lobes.as_ref(), &mut path, nums, |k| rng.roulette(k)) {
                break;
            }
            match accel.intersect(&path.ray, 0.0, f32::INFINITY) {
                Some(h) => hit = h,
                None => break,
            }
        }
        path.out
    }

    /// Stage 1, at the hit `hit` of `path.ray`: adds what the surface emits toward the ray,
    /// then says where and how the path scatters, or `None` where it ends (the depth bound,
    /// the back of a one-sided BSDF).
    #[inline(always)]
    pub fn arrive(&self, scene: &Scene, lights: &Lights, path: &mut Path, hit: Hit) -> Option<Vertex> {
        let ray = path.ray;
        let x = ray.o + ray.d * hit.t;
        let info = self.prims[hit.prim as usize];
        let ng = info.normal;
        let wo = -ray.d;
        let mat = &scene.materials[info.material as usize];
        let front = ng.dot(wo) > 0.0;

        // Emission, one-sided.
        if front && mat.emission.max_element() > 0.0 {
            self.add_emission(lights, path, mat, hit.prim, x);
        }
        if self.max_depth != 0 && path.scatters >= self.max_depth {
            return None;
        }
        // A one-sided BSDF seen from behind is black: the path ends, absorbed.
        if !mat.reflects(front) {
            return None;
        }

        // Shading is two-sided: the normal faces the viewer, and every ray leaving x
        // leaves on that side, from a point offset off the surface.
        let n = if front { ng } else { -ng };
        let origin = offset_origin(x, n, info.scale);
        // The BRDF sees the shading normal `ns`; `n` still decides which directions
        // leave the surface (a direction below it would enter the surface).
        let (ns, shadow_origin) = self.shading(scene, hit.prim, info, x, n, origin, wo);
        Some(Vertex {
            x,
            wo,
            n,
            ns,
            origin,
            shadow_origin,
            prim: hit.prim,
            material: info.material,
            smooth: info.smooth != FLAT,
        })
    }

    /// What an emitter's front at `x` (on `prim`) sends back along the path, added to its
    /// layer; a BRDF-sampled hit is weighted against light sampling. Out of line: few hits
    /// are on a light.
    #[inline(never)]
    pub(crate) fn add_emission(&self, lights: &Lights, path: &mut Path, mat: &Material, prim: u32, x: Vec3A) {
        let w = match (path.scatters, self.estimator) {
            (0, _) | (_, Estimator::Bsdf) => 1.0,
            (_, Estimator::Light) => 0.0,
            (_, Estimator::Mis) => power_heuristic(path.prev_pdf, lights.pdf(prim, path.prev_x, x)),
        };
        path.out[layer(path.scatters)] += path.beta * mat.emission * w;
    }

    /// Stage 2, next-event estimation with the numbers `Sampler::light` drew: a point on an
    /// area light and the shadow ray toward it, carrying what the path gains if nothing
    /// blocks it (a path with one more scattering event).
    #[inline(always)]
    pub fn light_sample(
        &self,
        scene: &Scene,
        lights: &Lights,
        v: &Vertex,
        lobes: Option<&Active>,
        path: &Path,
        (u_sel, u, w): (f32, f32, f32),
    ) -> Option<ShadowRay> {
        if self.estimator == Estimator::Bsdf {
            return None;
        }
        let ls = lights.sample(v.x, u_sel, u, w)?;
        let mat = v.material(scene);
        let cos = v.ns.dot(ls.wi);
        let f = mat.bsdf.eval(v.ns, v.wo, ls.wi);
        if cos <= 0.0 || f.max_element() <= 0.0 {
            return None;
        }
        // Aim at a point just off the light, on the side facing x.
        let target = offset_origin(ls.p, ls.n, self.prims[ls.prim as usize].scale);
        let to = target - v.shadow_origin;
        let dist = to.length();
        // Bounces never leave below the surface: there light sampling is alone.
        let reachable = !v.smooth || v.n.dot(ls.wi) > 0.0;
        let w = match self.estimator {
            Estimator::Mis if reachable => {
                let share = share(mat, lobes);
                power_heuristic(ls.pdf, mixture(share, lobes, mat.bsdf.pdf(v.ns, v.wo, ls.wi), ls.wi))
            }
            _ => 1.0,
        };
        Some(ShadowRay {
            ray: Ray { o: v.shadow_origin, d: to / dist },
            dist,
            value: path.beta * f * ls.le * (cos * w / ls.pdf),
            layer: layer(path.scatters + 1),
        })
    }

    /// Stage 2b, point lights: light sampling is the only way to reach them, whatever the
    /// estimator (each traces its own shadow ray: scenes with point lights are few).
    #[inline(always)]
    pub fn point_lights(
        &self,
        scene: &Scene,
        lights: &Lights,
        accel: &dyn Intersector,
        v: &Vertex,
        path: &mut Path,
        rng: &mut Sampler,
    ) {
        if lights.points().is_empty() {
            return;
        }
        let u_sel = if lights.point_dims() > 0 { rng.point_light(path.scatters) } else { 0.0 };
        let mat = v.material(scene);
        path.out[layer(path.scatters + 1)] +=
            path.beta * point_light(lights, accel, mat, v.x, v.shadow_origin, v.ns, v.wo, u_sel);
    }

    /// Stage 3, BRDF sampling with the numbers `Sampler::bounce` drew continues the path: the
    /// next ray in `path.ray`, its throughput, roulette (`roulette(vertex)` draws its number
    /// when it is played); false where the path ends here.
    #[inline(always)]
    pub fn bounce<const MIRRORS: bool>(
        &self,
        scene: &Scene,
        v: &Vertex,
        lobes: Option<&Active>,
        path: &mut Path,
        (u_lobe, u, w): (f32, f32, f32),
        roulette: impl FnOnce(u32) -> f32,
    ) -> bool {
        let (s, from_lobes) = self.sample_bounce::<MIRRORS>(scene, v, lobes, (u_lobe, u, w));
        self.continue_path(v, path, s, from_lobes, roulette)
    }

    /// The bounce direction, its weight f·cos/pdf and density, and whether it was drawn
    /// toward the mirror lobes.
    #[inline(always)]
    pub fn sample_bounce<const MIRRORS: bool>(
        &self,
        scene: &Scene,
        v: &Vertex,
        lobes: Option<&Active>,
        (u_lobe, u, w): (f32, f32, f32),
    ) -> (BsdfSample, bool) {
        let mat = v.material(scene);
        let (ns, wo) = (v.ns, v.wo);
        // The bounce density: the BRDF's, or its mixture with the lobes toward point
        // lights' images in glossy quads; the MIS weights use the same density.
        let share = share(mat, lobes);
        let from_lobes = MIRRORS && u_lobe < share;
        let s = match lobes {
            Some(a) if share > 0.0 => {
                // One-sample mixture: `u_lobe` picks the lobes or the BRDF, rescaled for the pick.
                // A BRDF sample brings its own density (the same bits `pdf` gives).
                let (wi, bsdf_pdf) = if from_lobes {
                    let wi = a.sample(u_lobe / share, u, w);
                    (wi, mat.bsdf.pdf(ns, wo, wi))
                } else {
                    let s = mat.bsdf.sample(ns, wo, ((u_lobe - share) / (1.0 - share)).min(ONE_BELOW), u, w);
                    (s.wi, s.pdf)
                };
                let pdf = mixture(share, lobes, bsdf_pdf, wi);
                let cos = ns.dot(wi);
                let ok = cos > 0.0 && pdf > 0.0;
                BsdfSample { wi, weight: if ok { mat.bsdf.eval(ns, wo, wi) * (cos / pdf) } else { Color::ZERO }, pdf }
            }
            _ => mat.bsdf.sample(ns, wo, u_lobe, u, w),
        };
        (s, from_lobes)
    }

    /// The path after the bounce `s` (from the mirror lobes if `from_lobes`): its throughput,
    /// roulette (`roulette(vertex)` draws the number when it is played), and the next ray in
    /// `path.ray`; false where the path ends here.
    #[inline(always)]
    pub fn continue_path(
        &self,
        v: &Vertex,
        path: &mut Path,
        s: BsdfSample,
        from_lobes: bool,
        roulette: impl FnOnce(u32) -> f32,
    ) -> bool {
        // Around a shading normal a sample can point into the surface: it ends the path
        // (the energy it carried is lost, docs/stability.md).
        if s.weight.max_element() <= 0.0 || (v.smooth && v.n.dot(s.wi) <= 0.0) {
            return false;
        }
        path.beta *= s.weight;
        let vertex = path.scatters;
        path.scatters += 1;
        // A bounce drawn toward a mirror image carries light its throughput does not show:
        // the density that made it small is the one that aims it at a caustic, so roulette
        // on it would kill most such paths and multiply the rest into fireflies.
        if !from_lobes && self.rr_depth.is_some_and(|d| path.scatters >= d) {
            let q = path.beta.max_element().min(1.0);
            if roulette(vertex) >= q {
                return false;
            }
            path.beta /= q;
        }
        // Without roulette only the depth bound ends a path: stop once its throughput has
        // underflowed to zero (exact: it adds nothing more), so a bound of 1e9 terminates.
        if self.rr_depth.is_none() && path.beta == Color::ZERO {
            return false;
        }
        path.prev_pdf = s.pdf;
        path.prev_x = v.x;
        path.ray = Ray { o: v.origin, d: s.wi };
        true
    }
}

/// One path between vertices: the ray that reaches the next one, what it carries, and the
/// layers it has filled.
#[derive(Clone, Copy, Debug)]
pub struct Path {
    pub ray: Ray,
    /// Throughput: the product of BSDF weights (and roulette's 1/q) so far.
    pub beta: Color,
    /// Scattering events so far; the layer of each contribution follows from it.
    pub scatters: u32,
    /// BRDF-sampling density of the direction that reached the current vertex, and where
    /// it left from: the MIS weight of an emitter hit needs both.
    pub prev_pdf: f32,
    pub prev_x: Vec3A,
    pub out: Layers,
}

impl Path {
    /// A camera path about to reach its first vertex along `ray`.
    pub fn new(ray: Ray) -> Path {
        Path { ray, beta: Color::ONE, scatters: 0, prev_pdf: 0.0, prev_x: ray.o, out: [Color::ZERO; 3] }
    }
}

/// A path's scattering vertex: what light sampling and the bounce share.
#[derive(Clone, Copy, Debug)]
pub struct Vertex {
    pub x: Vec3A,
    /// Toward where the path came from.
    pub wo: Vec3A,
    /// The geometric normal on the viewer's side: bounces leave above it.
    pub n: Vec3A,
    /// The normal the BSDF sees (interpolated where the mesh has vertex normals).
    pub ns: Vec3A,
    /// Where the bounce leaves from, and where shadow rays do.
    pub origin: Vec3A,
    pub shadow_origin: Vec3A,
    pub prim: u32,
    /// The primitive's material, an index in `Scene::materials` (`Vertex::material`).
    pub material: u32,
    pub smooth: bool,
}

impl Vertex {
    /// The material at the vertex.
    #[inline]
    pub fn material<'a>(&self, scene: &'a Scene) -> &'a crate::scene::Material {
        &scene.materials[self.material as usize]
    }
}

/// A shadow ray of next-event estimation and what it adds, to `layer`, if unblocked.
#[derive(Clone, Copy, Debug)]
pub struct ShadowRay {
    pub ray: Ray,
    pub dist: f32,
    pub value: Color,
    pub layer: usize,
}

/// The lobes toward point lights' mirror images seen from `v` (none unless `MIRRORS`).
#[inline(always)]
fn lobes<const MIRRORS: bool>(lights: &Lights, v: &Vertex) -> Option<Active> {
    match MIRRORS {
        true => Some(lights.mirrors().active(v.x, v.n)).filter(|a| !a.is_empty()),
        false => None,
    }
}

/// The probability that a bounce aims at the mirror lobes rather than the BSDF.
#[inline(always)]
fn share(mat: &crate::scene::Material, lobes: Option<&Active>) -> f32 {
    lobes.map_or(0.0, |_| mirror::SHARE * mat.bsdf.diffuse_share())
}

/// The bounce density of `wi`: the BSDF's, or its mixture with the mirror lobes.
#[inline(always)]
fn mixture(share: f32, lobes: Option<&Active>, bsdf_pdf: f32, wi: Vec3A) -> f32 {
    match lobes {
        Some(a) if share > 0.0 => (1.0 - share) * bsdf_pdf + share * a.pdf(wi),
        _ => bsdf_pdf,
    }
}
