//! Ray intersection backends behind one trait. `bvh` is radiant's own binned-SAH BVH over the
//! same triangle and Lagae–Dutré quad tests; it validates the Embree backend and is the
//! default where Embree is absent.

pub mod bvh;

use crate::geometry::{Hit, Ray};
use crate::scene::Scene;

/// Closest-hit and occlusion queries over a scene's primitives (global primitive indices:
/// quads first, then triangles).
pub trait Intersector: Send + Sync {
    /// The closest hit with t in (tmin, tmax).
    fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit>;
    /// Whether anything lies along the ray with t in (tmin, tmax).
    fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool;
    /// The backend's name as `--backend` spells it.
    fn name(&self) -> &'static str;
}

/// The backends `--backend` accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// radiant's own BVH (pure Rust).
    Bvh,
}

/// Builds the accelerator `backend` names for `scene`.
pub fn build(scene: &Scene, backend: Backend) -> Box<dyn Intersector> {
    match backend {
        Backend::Bvh => Box::new(bvh::Bvh::build(scene)),
    }
}
