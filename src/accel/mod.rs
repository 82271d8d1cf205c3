//! Ray intersection backends behind one trait: `embree` (Intel Embree 3, the default where
//! this build has it) and `bvh`, radiant's own binned-SAH BVH over the same triangle and
//! Lagae–Dutré quad tests, which validates Embree and stands in where Embree is absent; and
//! `flat`, no tree at all, every primitive of a small scene tested 16 rays at a time.

pub mod bvh;
pub mod embree;
pub mod flat;
pub mod occluders;

use crate::geometry::{Hit, Ray};
use crate::scene::Scene;

/// Closest-hit and occlusion queries over a scene's primitives (global primitive indices:
/// quads first, then triangles).
pub trait Intersector: Send + Sync {
    /// The closest hit with t in (tmin, tmax).
    fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit>;
    /// Whether anything lies along the ray with t in (tmin, tmax).
    fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool;
    /// `occluded` with t in (0, tmax) for a shadow ray between two surface points (a shading
    /// point, lifted off a smooth face or not, and a point on an area light): a backend may
    /// skip the primitives that cannot block such a ray (`occluders`). So may
    /// `occluded_batch` and `occluded_coherent`, which take only such rays.
    fn shadowed(&self, ray: &Ray, tmax: f32) -> bool {
        self.occluded(ray, 0.0, tmax)
    }
    /// Closest hits (t in (0, ∞)) of coherent rays, such as camera rays through neighbouring
    /// pixels; a backend with packet traversal overrides this.
    fn intersect_coherent(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        for (r, h) in rays.iter().zip(hits.iter_mut()) {
            *h = self.intersect(r, 0.0, f32::INFINITY);
        }
    }
    /// Closest hits (t in (0, ∞)) of a batch of incoherent rays (the bounces of a wavefront).
    fn intersect_batch(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        for (r, h) in rays.iter().zip(hits.iter_mut()) {
            *h = self.intersect(r, 0.0, f32::INFINITY);
        }
    }
    /// `shadowed` for each ray of a batch (a wavefront's shadow rays toward area lights).
    fn occluded_batch(&self, rays: &[Ray], tmax: &[f32], blocked: &mut [bool]) {
        for ((r, &t), b) in rays.iter().zip(tmax).zip(blocked.iter_mut()) {
            *b = self.shadowed(r, t);
        }
    }
    /// `occluded_batch` for shadow rays that leave neighbouring pixels' first hits toward the
    /// same light, in pixel order: a backend with packet traversal overrides this.
    fn occluded_coherent(&self, rays: &[Ray], tmax: &[f32], blocked: &mut [bool]) {
        self.occluded_batch(rays, tmax, blocked)
    }
    /// The backend's name as `--backend` spells it.
    fn name(&self) -> &'static str;
    /// The name and those of the backend's options that change the bits (not the packet
    /// width), as images, parts and checkpoints record how they were made (`merge` and
    /// `--resume` accept another backend: it renders the same image in expectation).
    fn settings(&self) -> String {
        self.name().to_string()
    }
}

/// The backends `--backend` accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// Intel Embree 3 (Debian's libembree-dev).
    Embree,
    /// radiant's own BVH (pure Rust).
    Bvh,
    /// No tree: every primitive tested against 16 rays at once (scenes of at most
    /// `flat::MAX_RECORDS` flat pieces).
    Flat,
}

impl Backend {
    /// Whether this backend can trace `scene` (the flat one takes only small scenes).
    pub fn takes(self, scene: &Scene) -> bool {
        // Every primitive is a record or more: a large mesh is refused without counting.
        self != Backend::Flat
            || scene.prim_count() <= flat::MAX_RECORDS && flat::record_count(scene) <= flat::MAX_RECORDS
    }

    /// The default for `scene`: the flat backend where it takes the scene and its lanes run
    /// in vector registers (`flat::vectorised`), else `default_available`. On Mitsuba's box
    /// it rendered 1.31–1.33× as fast as Embree (docs/performance.md, "A flat backend").
    pub fn default_for(scene: &Scene) -> Backend {
        if Backend::Flat.takes(scene) && flat::vectorised() {
            Backend::Flat
        } else {
            Backend::default_available()
        }
    }

    /// Embree where this build has it, else the BVH.
    pub fn default_available() -> Backend {
        if embree::AVAILABLE {
            Backend::Embree
        } else {
            Backend::Bvh
        }
    }
}

/// How to build the accelerator; only the Embree backend reads the quad mode.
#[derive(Clone, Copy, Debug)]
pub struct BuildOptions {
    pub backend: Backend,
    pub embree: embree::EmbreeOptions,
}

impl BuildOptions {
    pub fn new(backend: Backend) -> BuildOptions {
        BuildOptions { backend, embree: embree::EmbreeOptions::default() }
    }
}

/// Builds the accelerator for `scene`. Asking for Embree in a build without it falls back to
/// the BVH and says so in the returned note.
pub fn build(scene: &Scene, opts: &BuildOptions) -> anyhow::Result<(Box<dyn Intersector>, Option<&'static str>)> {
    match opts.backend {
        Backend::Bvh => Ok((Box::new(bvh::Bvh::build(scene)), None)),
        Backend::Flat => Ok((Box::new(flat::Flat::build(scene)?), None)),
        #[cfg(has_embree)]
        Backend::Embree => Ok((Box::new(embree::EmbreeAccel::build(scene, opts.embree)?), None)),
        #[cfg(not(has_embree))]
        Backend::Embree => Ok((Box::new(bvh::Bvh::build(scene)), Some(embree::MISSING))),
    }
}
