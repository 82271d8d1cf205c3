//! Point lights seen in glossy quads and triangles.
//!
//! Next-event estimation reaches a point light directly, but light that arrives at x after
//! one glossy reflection (x ← glossy face ← point light, a caustic) is found only when the
//! bounce from x happens to land in the narrow cone of directions whose reflection points at
//! the light; the BRDF at x rarely draws it, so such paths are rare and huge (fireflies).
//! Each (point light, glossy quad or triangle) pair has a mirror image of the light behind its
//! plane, and the reflected light reaches x from around the direction toward that image. The
//! path tracer draws its bounce from a mixture of the BRDF and Phong-shaped lobes around
//! those directions, weighting every sample by the mixture's density (one-sample MIS with the
//! balance heuristic), so the estimate stays unbiased whatever the lobes' shapes. Such a
//! bounce is exempt from Russian roulette: its throughput is small because its density is
//! high, not because it carries little light.
//!
//! Width of a lobe: a direction θ off the image direction hits the plane at p, where the
//! reflected ray misses the light by the angle α ≈ θ·(hx + hl)/hl (hx, hl: heights of x
//! and of the light over the plane; mirroring maps the line x→p onto a line whose distance
//! from the image is θ·|x − image|). The quad's cos^n α is then ≈ cos^m θ with
//! m = n·((hx + hl)/hl)².

use crate::bsdf::Bsdf;
use crate::sampling::{phong_lobe, phong_lobe_pdf, Frame};
use crate::scene::{PointLight, Scene, Shape};
use glam::Vec3A;

/// The smallest Phong exponent for which a face counts as a mirror. A wider lobe (exponent
/// 50 is about 0.2 rad wide) is hit often enough by the BRDF's own sampling.
pub const MIN_EXPONENT: f32 = 50.0;
/// The most mirrors active at one point; past it only the first ones count (a choice made
/// from x alone, so the density stays exact and the estimate unbiased).
pub const MAX_ACTIVE: usize = 16;
/// The most mirror images a scene keeps: every vertex tests each one, so a scene of thousands
/// of glossy faces keeps the brightest (by the flux a face could reflect from its light).
pub const MAX_MIRRORS: usize = 64;
/// The mirror lobes' share of a bounce, times the BRDF's diffuse share: half of what cosine
/// sampling would draw goes to the lobes. The mixture never more than halves the density of
/// the BRDF's own sampling, so no sample weighs more than twice what it did without them.
pub const SHARE: f32 = 0.5;

/// A point light's mirror image in one glossy face (a quad, or a triangle).
#[derive(Clone, Copy, Debug)]
struct Mirror {
    /// A corner and the unit normal of the face's plane.
    corner: Vec3A,
    n: Vec3A,
    /// Signed height of the light over the plane, and the light mirrored through it.
    h_light: f32,
    image: Vec3A,
    exponent: f32,
    /// Each edge's start and its inward unit normal in the plane.
    edges: [(Vec3A, Vec3A); 4],
}

/// Every point light's images in every glossy quad and triangle of a scene.
#[derive(Clone, Debug, Default)]
pub struct Mirrors {
    list: Vec<Mirror>,
}

/// The mirror lobes seen from one point: axes toward the images and their exponents.
#[derive(Clone, Copy, Debug)]
pub struct Active {
    axis: [Vec3A; MAX_ACTIVE],
    exponent: [f32; MAX_ACTIVE],
    len: usize,
}

impl Mirrors {
    pub fn new(scene: &Scene, points: &[PointLight]) -> Mirrors {
        let mut list = Vec::new();
        for prim in 0..scene.prim_count() as u32 {
            let mat = scene.material(prim);
            let Bsdf::Phong(p) = mat.bsdf else { continue };
            if p.exponent < MIN_EXPONENT || p.ks.max_element() <= 0.0 || mat.emission.max_element() > 0.0 {
                continue;
            }
            // A planar convex polygon: a quad, or a triangle whose fourth edge repeats its first.
            let (v, corners, area, n) = match scene.shape(prim) {
                Shape::Quad(q) => (q.vertices(), 4, q.area(), q.normal_raw().normalize()),
                Shape::Triangle(t) => ([t.v[0], t.v[1], t.v[2], t.v[0]], 3, t.area(), t.normal_raw().normalize()),
            };
            let centre = v[..corners].iter().sum::<Vec3A>() / corners as f32;
            let edges = std::array::from_fn(|k| {
                let k = if k < corners { k } else { 0 };
                let (a, b) = (v[k], v[(k + 1) % corners]);
                let e = n.cross(b - a).normalize();
                (a, if e.dot(centre - a) < 0.0 { -e } else { e })
            });
            if !n.is_finite() || edges.iter().any(|(_, e)| !e.is_finite()) {
                continue;
            }
            for l in points {
                let h_light = n.dot(l.position - v[0]);
                if h_light.abs() <= 1e-6 * (l.position - v[0]).length() {
                    continue; // the light lies in the plane: no reflection reaches anything
                }
                let image = l.position - 2.0 * h_light * n;
                // Irradiance times area, bounded where the light is close.
                let d2 = (centre - l.position).length_squared();
                let flux = crate::luminance(p.ks) * crate::luminance(l.intensity) * area / (d2 + area);
                list.push((flux, Mirror { corner: v[0], n, h_light, image, exponent: p.exponent, edges }));
            }
        }
        // Over the cap, keep the brightest, in scene order.
        let mut keep: Vec<usize> = (0..list.len()).collect();
        keep.sort_by(|&a, &b| list[b].0.total_cmp(&list[a].0));
        keep.truncate(MAX_MIRRORS);
        keep.sort_unstable();
        Mirrors { list: keep.into_iter().map(|i| list[i].1).collect() }
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// The lobes active at `x` (shading normal `n`): mirrors with x on the light's side of
    /// the plane whose reflection point lies in front of x and on the face, or within five
    /// standard deviations of the lobe of it (at three, an n = 1000 quad's lobe is still 1% of
    /// its peak, six times a white wall's BRDF: fireflies).
    pub fn active(&self, x: Vec3A, n: Vec3A) -> Active {
        let mut a = Active { axis: [Vec3A::ZERO; MAX_ACTIVE], exponent: [0.0; MAX_ACTIVE], len: 0 };
        for m in &self.list {
            let hx = m.n.dot(x - m.corner);
            if hx * m.h_light <= 0.0 {
                continue;
            }
            let to = m.image - x;
            if n.dot(to) <= 0.0 {
                continue;
            }
            let (hx, hl) = (hx.abs(), m.h_light.abs());
            let t = hx / (hx + hl);
            let p = x + to * t;
            let d = to.length();
            let ratio = (hx + hl) / hl;
            let exponent = (m.exponent * ratio * ratio).min(1e7);
            // Lateral spread on the plane: 5σ of the lobe (σ ≈ 1/√m) at distance d·t, stretched
            // by the incidence.
            let cos_in = (hx / (d * t)).max(0.05);
            let margin = 5.0 * d * t / exponent.sqrt() / cos_in;
            if m.edges.iter().any(|&(c, e)| e.dot(p - c) < -margin) {
                continue;
            }
            let axis = to / d;
            if !axis.is_finite() {
                continue;
            }
            a.axis[a.len] = axis;
            a.exponent[a.len] = exponent;
            a.len += 1;
            if a.len == MAX_ACTIVE {
                break;
            }
        }
        a
    }
}

impl Active {
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// A direction from one lobe, chosen uniformly with `u_sel`, placed in it with (u, v).
    pub fn sample(&self, u_sel: f32, u: f32, v: f32) -> Vec3A {
        let k = ((u_sel * self.len as f32) as usize).min(self.len - 1);
        Frame::new(self.axis[k]).to_world(phong_lobe(u, v, self.exponent[k]))
    }

    /// Solid-angle density of `sample` drawing `wi`: the lobes' average.
    pub fn pdf(&self, wi: Vec3A) -> f32 {
        let sum: f32 = (0..self.len).map(|k| phong_lobe_pdf(self.axis[k].dot(wi), self.exponent[k])).sum();
        sum / self.len as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::chi2::{p_value_on_grid, sidak};

    fn glossy_point_scene() -> Scene {
        Scene::from_toml(&std::fs::read_to_string("scenes/cornell_glossy_point.toml").unwrap(), "glossy").unwrap()
    }

    #[test]
    fn mirror_images_are_built_for_glossy_faces_only() {
        let scene = glossy_point_scene();
        let m = Mirrors::new(&scene, &scene.point_lights);
        // Both blocks' five faces (exponents 100 and 1000); the floor (10) is too wide.
        assert_eq!(m.len(), 10);
        for mirror in &m.list {
            let l = scene.point_lights[0].position;
            // The image is the light reflected through the plane: same distance, other side.
            assert!((mirror.n.dot(mirror.image - mirror.corner) + mirror.h_light).abs() < 1e-2);
            assert!(((mirror.image - l).cross(mirror.n)).length() < 1e-2);
        }
        assert!(Mirrors::new(&Scene::cornell_box(), &[]).is_empty());
    }

    #[test]
    fn mirror_images_are_capped_to_the_brightest() {
        // 100 glossy quads in a row under one light: the 64 nearest it are kept.
        let mut toml = String::from(
            "[camera]\nposition = [0, 5, 10]\nlook_at = [0, 0, 0]\nfov_y = 40\n\
             [materials.g]\ntype = \"phong\"\nkd = [0.1, 0.1, 0.1]\nks = [0.8, 0.8, 0.8]\nexponent = 500\n\
             [[point_lights]]\nposition = [0, 1, 0]\nintensity = [1, 1, 1]\n",
        );
        for i in 0..100 {
            let x = i as f32 - 49.5;
            toml += &format!(
                "[[quads]]\nmaterial = \"g\"\nvertices = [[{}, 0, -0.4], [{}, 0, 0.4], [{}, 0, 0.4], [{}, 0, -0.4]]\n",
                x - 0.4,
                x - 0.4,
                x + 0.4,
                x + 0.4
            );
        }
        let scene = Scene::from_toml(&toml, "row").unwrap();
        let m = Mirrors::new(&scene, &scene.point_lights);
        assert_eq!(m.len(), MAX_MIRRORS);
        // Kept: the quads whose centres lie within 32 of the light, in scene order.
        let xs: Vec<f32> = m.list.iter().map(|q| q.edges.iter().map(|e| e.0.x).sum::<f32>() / 4.0).collect();
        assert!(xs.iter().all(|x| x.abs() < 32.5), "{xs:?}");
        assert!(xs.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn mirror_lobes_are_active_where_the_reflection_lands_on_the_quad() {
        let scene = glossy_point_scene();
        let m = Mirrors::new(&scene, &scene.point_lights);
        // The floor sees reflections in the blocks' sides; the top faces (y = 165, 330) face
        // the light but reflect it upward, away from the floor, so they are not active there.
        let a = m.active(Vec3A::new(100.0, 0.0, 100.0), Vec3A::Y);
        assert!(a.len >= 1 && a.len <= 6, "{} lobes", a.len);
        for k in 0..a.len {
            assert!(a.axis[k].y > 0.0 && a.exponent[k] >= 100.0, "{} {}", a.axis[k], a.exponent[k]);
        }
        // Behind the shading normal nothing is active.
        assert!(m.active(Vec3A::new(100.0, 0.0, 100.0), -Vec3A::Y).is_empty());
    }

    #[test]
    fn mirror_lobe_sampling_matches_pdf_chi2() {
        // Mixtures of 1, 2 and 3 lobes with exponents the grid resolves; 1e6 directions each,
        // on a grid crowded around the first lobe.
        let axes = [Vec3A::new(0.2, 0.1, 1.0).normalize(), Vec3A::new(-0.6, 0.3, 0.5).normalize(), Vec3A::X];
        let exps = [40.0, 8.0, 200.0];
        let alpha = sidak(0.01, 3);
        for len in 1..=3 {
            let mut a = Active { axis: [Vec3A::ZERO; MAX_ACTIVE], exponent: [0.0; MAX_ACTIVE], len };
            a.axis[..len].copy_from_slice(&axes[..len]);
            a.exponent[..len].copy_from_slice(&exps[..len]);
            let p = p_value_on_grid(
                |r| a.sample(r.next_f32(), r.next_f32(), r.next_f32()),
                |w| a.pdf(w) as f64,
                a.axis[0],
                2.0,
                1_000_000,
                3000 + len as u64,
            );
            assert!(p > alpha, "{len} lobes: p = {p:e} < {alpha:e}");
        }
        // The test rejects a density that ignores the choice among lobes.
        let mut a = Active { axis: [Vec3A::ZERO; MAX_ACTIVE], exponent: [0.0; MAX_ACTIVE], len: 2 };
        a.axis[..2].copy_from_slice(&axes[..2]);
        a.exponent[..2].copy_from_slice(&exps[..2]);
        let p = p_value_on_grid(
            |r| a.sample(r.next_f32(), r.next_f32(), r.next_f32()),
            |w| phong_lobe_pdf(a.axis[0].dot(w), a.exponent[0]) as f64,
            a.axis[0],
            2.0,
            1_000_000,
            3010,
        );
        assert!(p < 1e-6, "a wrong density passed: p = {p:e}");
    }
}
