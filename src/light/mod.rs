//! Lights: area lights (emitting quads and triangles, one-sided: they emit on the side of
//! their geometric normal), chosen by power and sampled uniformly by area; and point lights,
//! which only light sampling can reach (a delta in position), chosen by power among themselves,
//! and their mirror images in glossy quads (`mirror`), which guide the path tracer's bounces.

pub mod mirror;

use mirror::Mirrors;

use crate::geometry::Triangle;
use crate::sampling::uniform_triangle;
use crate::scene::{PointLight, Scene, Shape};
use crate::{luminance, Color};
use glam::Vec3A;

/// One emitting primitive, as the triangles that cover it (one, or a quad's two) so that
/// sampling a point needs no per-sample geometry work.
#[derive(Clone, Copy, Debug)]
pub struct Emitter {
    pub prim: u32,
    pub le: Color,
    pub area: f32,
    pub normal: Vec3A,
    tris: [Triangle; 2],
    /// Probability of the first triangle: its share of the area.
    p_first: f32,
    /// A parallelogram quad (V00 + u·E1 + v·E2; Cornell-box lights are rectangles) is sampled
    /// directly, which is uniform by area and keeps strata of (u, v) compact on the light;
    /// other quads and triangles go through `tris`.
    parallelogram: Option<[Vec3A; 3]>,
}

/// A point on a light seen from a shading point `x`.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    pub prim: u32,
    pub p: Vec3A,
    pub n: Vec3A,
    pub le: Color,
    /// Unit direction from `x` to `p`, and the distance.
    pub wi: Vec3A,
    pub dist: f32,
    /// Solid-angle density at `x`, including the choice of this light.
    pub pdf: f32,
}

pub struct Lights {
    emitters: Vec<Emitter>,
    /// Selection probability by power, and its running sum for inversion.
    pmf: Vec<f32>,
    cdf: Vec<f32>,
    /// Index into `emitters` per primitive, or `u32::MAX`.
    of_prim: Vec<u32>,
    points: Vec<PointLight>,
    all_parallelograms: bool,
    /// Running sum of the point lights' selection probabilities (by power).
    point_cdf: Vec<f32>,
    mirrors: Mirrors,
}

/// A point light seen from a shading point: the irradiance factor `intensity / dist²` and
/// the probability of having chosen it.
#[derive(Clone, Copy, Debug)]
pub struct PointSample {
    pub p: Vec3A,
    pub wi: Vec3A,
    pub dist: f32,
    /// `I / d²`: times the BRDF and the cosine, the reflected radiance.
    pub li: Color,
    pub pmf: f32,
}

impl Lights {
    pub fn new(scene: &Scene) -> Lights {
        let mut emitters = Vec::new();
        let mut of_prim = vec![u32::MAX; scene.prim_count()];
        for prim in 0..scene.prim_count() as u32 {
            let le = scene.material(prim).emission;
            if le.max_element() <= 0.0 {
                continue;
            }
            let shape = scene.shape(prim);
            let (tris, p_first, parallelogram) = match shape {
                Shape::Triangle(t) => ([t, t], 1.0, None),
                Shape::Quad(q) => {
                    let [a, b] = q.triangles();
                    let (e1, e2) = (q.v10 - q.v00, q.v01 - q.v00);
                    let gap = (q.v00 + q.v11 - q.v10 - q.v01).length();
                    let flat = gap <= 1e-6 * e1.length().max(e2.length());
                    ([a, b], a.area() / (a.area() + b.area()), flat.then_some([q.v00, e1, e2]))
                }
            };
            of_prim[prim as usize] = emitters.len() as u32;
            let normal = shape.normal();
            emitters.push(Emitter { prim, le, area: shape.area(), normal, tris, p_first, parallelogram });
        }
        let power: Vec<f64> = emitters.iter().map(|e| luminance(e.le) as f64 * e.area as f64).collect();
        let total: f64 = power.iter().sum();
        let pmf: Vec<f32> = power.iter().map(|p| (p / total) as f32).collect();
        let mut acc = 0.0f64;
        let cdf = power
            .iter()
            .map(|p| {
                acc += p / total;
                acc as f32
            })
            .collect();
        let points: Vec<PointLight> =
            scene.point_lights.iter().copied().filter(|l| l.intensity.max_element() > 0.0).collect();
        let total: f64 = points.iter().map(|l| luminance(l.intensity) as f64).sum();
        let mut acc = 0.0f64;
        let point_cdf = points
            .iter()
            .map(|l| {
                acc += luminance(l.intensity) as f64 / total;
                acc as f32
            })
            .collect();
        let mirrors = Mirrors::new(scene, &points);
        let all_parallelograms = emitters.iter().all(|e| e.parallelogram.is_some());
        Lights { emitters, pmf, cdf, of_prim, points, all_parallelograms, point_cdf, mirrors }
    }

    /// No light at all, area or point.
    pub fn is_empty(&self) -> bool {
        self.emitters.is_empty() && self.points.is_empty()
    }

    pub fn points(&self) -> &[PointLight] {
        &self.points
    }

    /// The point lights' images in glossy quads.
    pub fn mirrors(&self) -> &Mirrors {
        &self.mirrors
    }

    /// How many random numbers `sample_point` needs: one to choose among several point lights.
    #[inline]
    pub fn point_dims(&self) -> usize {
        usize::from(self.points.len() > 1)
    }

    /// Chooses a point light by power with `u_sel` (unused when there is one).
    #[inline]
    pub fn sample_point(&self, x: Vec3A, u_sel: f32) -> Option<PointSample> {
        let i = match self.points.len() {
            0 => return None,
            1 => 0,
            n => self.point_cdf.partition_point(|&c| c <= u_sel).min(n - 1),
        };
        let pmf = self.point_cdf[i] - if i > 0 { self.point_cdf[i - 1] } else { 0.0 };
        let l = &self.points[i];
        let to = l.position - x;
        let d2 = to.length_squared();
        let dist = d2.sqrt();
        if dist == 0.0 || pmf <= 0.0 || !d2.is_finite() {
            return None;
        }
        Some(PointSample { p: l.position, wi: to / dist, dist, li: l.intensity / d2, pmf })
    }

    pub fn emitters(&self) -> &[Emitter] {
        &self.emitters
    }

    /// Whether every area light is a parallelogram (none is, vacuously, where there are none).
    #[inline]
    pub fn all_parallelograms(&self) -> bool {
        self.all_parallelograms
    }

    /// The area light `sample` chooses with `u_sel` (there must be one).
    #[inline]
    pub fn choose(&self, u_sel: f32) -> usize {
        // One light (a Cornell box's) is every choice: no search, in every lane of a batch.
        if self.emitters.len() == 1 {
            return 0;
        }
        self.cdf.partition_point(|&c| c <= u_sel).min(self.emitters.len() - 1)
    }

    /// The probability that `choose` picks area light `i`.
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.pmf[i]
    }

    /// Chooses a light by power with `u_sel` and a point on it with (u, v). `None` when the
    /// point faces away from `x` (the light is one-sided).
    #[inline]
    pub fn sample(&self, x: Vec3A, u_sel: f32, u: f32, v: f32) -> Option<LightSample> {
        // Area lights only; point lights are `sample_point`.
        if self.emitters.is_empty() {
            return None;
        }
        let i = self.choose(u_sel);
        let e = &self.emitters[i];
        let p = e.sample_point(u, v);
        let to = p - x;
        let d2 = to.length_squared();
        let dist = d2.sqrt();
        let wi = to / dist;
        let cos_l = -e.normal.dot(wi);
        if cos_l <= 0.0 || dist == 0.0 {
            return None;
        }
        let pdf = self.pmf[i] / e.area * d2 / cos_l;
        if !pdf.is_finite() {
            return None;
        }
        Some(LightSample { prim: e.prim, p, n: e.normal, le: e.le, wi, dist, pdf })
    }

    /// Solid-angle density with which `sample` from `x` picks the point `p` on `prim`.
    #[inline]
    pub fn pdf(&self, prim: u32, x: Vec3A, p: Vec3A) -> f32 {
        let i = self.of_prim.get(prim as usize).copied().unwrap_or(u32::MAX);
        if i == u32::MAX {
            return 0.0;
        }
        let e = &self.emitters[i as usize];
        let to = p - x;
        let d2 = to.length_squared();
        let cos_l = -e.normal.dot(to) / d2.sqrt();
        if cos_l <= 0.0 {
            return 0.0;
        }
        self.pmf[i as usize] / e.area * d2 / cos_l
    }
}

impl Emitter {
    /// The corner and edges (V00, E1, E2) of a parallelogram light, which `sample` places
    /// points on as V00 + u·E1 + v·E2.
    pub fn parallelogram(&self) -> Option<[Vec3A; 3]> {
        self.parallelogram
    }

    /// A point uniformly distributed by area: on a parallelogram V00 + u·E1 + v·E2, else a
    /// triangle by its share of the area (reusing `u`), then a point in it.
    #[inline]
    fn sample_point(&self, u: f32, v: f32) -> Vec3A {
        if let Some([o, e1, e2]) = self.parallelogram {
            return o + e1 * u + e2 * v;
        }
        let (t, u) = if u < self.p_first {
            (&self.tris[0], (u / self.p_first).min(1.0))
        } else {
            (&self.tris[1], ((u - self.p_first) / (1.0 - self.p_first)).min(1.0))
        };
        let (b1, b2) = uniform_triangle(u, v);
        t.point(b1, b2)
    }
}

impl Shape {
    pub fn area(&self) -> f32 {
        match self {
            Shape::Quad(q) => q.area(),
            Shape::Triangle(t) => t.area(),
        }
    }

    /// Unit geometric normal.
    pub fn normal(&self) -> Vec3A {
        match self {
            Shape::Quad(q) => q.normal_raw().normalize(),
            Shape::Triangle(t) => t.normal_raw().normalize(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// The lights of a scene whose one quad light has `vertices` (TOML).
    fn one_quad_light(vertices: &str) -> Lights {
        let src = format!(
            "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\nfov_y = 40\n[materials.lamp]\ntype = \"lambert\"\nemission = [1, 1, 1]\n[[quads]]\nmaterial = \"lamp\"\nvertices = {vertices}\n"
        );
        Lights::new(&Scene::from_toml(&src, "one light").unwrap())
    }

    #[test]
    fn quad_area_sampling_is_uniform() {
        // A trapezium light: compare the fraction of samples with x < 1 with the area ratio.
        let lights = one_quad_light("[[0, 0, 0], [4, 0, 0], [3, 1, 0], [0, 1, 0]]");
        let e = lights.emitters()[0];
        let mut rng = Rng::for_stream(9, 0, 0);
        let n = 400_000;
        let left = (0..n).filter(|_| e.sample_point(rng.next_f32(), rng.next_f32()).x < 1.0).count();
        // Area with x < 1 is 1 of the total 3.5: p = 2/7, σ = sqrt(p(1-p)/n) ≈ 7e-4; 5σ bound.
        let frac = left as f64 / n as f64;
        assert!((frac - 2.0 / 7.0).abs() < 5.0 * 7.2e-4, "{frac}");
        assert!(e.parallelogram.is_none(), "a trapezium is no parallelogram");
    }

    #[test]
    fn parallelogram_lights_are_sampled_directly_and_uniformly() {
        // A slanted parallelogram (0,0)-(4,0)-(5,1)-(1,1) of area 4: the part with x < 1 is
        // the triangle (0,0)-(1,0)-(1,1) of area 1/2, so p = 1/8, σ ≈ 5.2e-4 at 4e5 samples;
        // 5σ bound. And the map is the affine one.
        let lights = one_quad_light("[[0, 0, 0], [4, 0, 0], [5, 1, 0], [1, 1, 0]]");
        let e = lights.emitters()[0];
        assert!(e.parallelogram.is_some());
        let mut rng = Rng::for_stream(10, 0, 0);
        let n = 400_000;
        let left = (0..n).filter(|_| e.sample_point(rng.next_f32(), rng.next_f32()).x < 1.0).count();
        let frac = left as f64 / n as f64;
        assert!((frac - 1.0 / 8.0).abs() < 5.0 * 5.2e-4, "{frac}");
        assert_eq!(e.sample_point(0.25, 0.75), Vec3A::new(1.75, 0.75, 0.0));
    }

    #[test]
    fn light_pdf_matches_sample_pdf() {
        let scene = Scene::cornell_box();
        let lights = Lights::new(&scene);
        let x = Vec3A::new(200.0, 10.0, 300.0);
        let mut rng = Rng::for_stream(4, 0, 0);
        for _ in 0..1000 {
            if let Some(s) = lights.sample(x, rng.next_f32(), rng.next_f32(), rng.next_f32()) {
                let prim = lights.emitters()[0].prim;
                let pdf = lights.pdf(prim, x, s.p);
                assert!((pdf - s.pdf).abs() <= 1e-4 * s.pdf, "{pdf} vs {}", s.pdf);
            }
        }
    }
}
