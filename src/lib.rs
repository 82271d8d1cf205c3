//! radiant: a Monte Carlo path tracer on the CPU.
//!
//! The pieces follow the rendering equation one concept per module: `geometry` (rays, the
//! triangle and Lagae–Dutré quad tests), `accel` (the `Intersector` trait and its backends),
//! `bsdf`, `light`, `sampling`, `camera`, `integrator` (the path tracer), `render` (the tile
//! scheduler and a render job with checkpoints and resume), `film` (exact sums, and joining the
//! parts of a split render) and `image_io`. The README's Layout section maps files to concepts.

pub mod accel;
pub mod bsdf;
pub mod camera;
pub mod converge;
pub mod film;
pub mod geometry;
pub mod image_io;
pub mod integrator;
pub mod light;
pub mod render;
pub mod rng;
pub mod rrf;
pub mod sampler;
pub mod sampling;
pub mod scene;
pub mod system;

/// Linear Rec.709 RGB.
pub type Color = glam::Vec3A;

/// Rec.709 luminance of a linear RGB colour.
pub fn luminance(c: Color) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}
