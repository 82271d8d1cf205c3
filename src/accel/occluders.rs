//! Which primitives can block a shadow ray toward an area light.
//!
//! Such a ray joins two points of the scene's surfaces: a shading point (lifted off a smooth
//! face by at most the face's size) and a point on an area light. A flat primitive whose plane
//! has every surface point on one side, a supporting plane (a room's walls, floor and ceiling;
//! a ground plane under everything), meets such a segment only at its ends or contains it
//! whole, so it blocks none: `blockers` leaves it out and the backends trace those rays past
//! it (`Intersector::shadowed`). A point light can sit anywhere and move between frames, so
//! its shadow rays still see every primitive (`Intersector::occluded`).

use crate::geometry::{Aabb, Quad, Triangle};
use crate::scene::Scene;
use glam::{Vec3A, Vec4};
use rayon::prelude::*;

/// Points within this fraction of the scene's largest coordinate of a plane count as on it:
/// Mitsuba's Cornell box has walls whose corners differ by one ulp of 1.0 (6e-8).
const ON_PLANE: f32 = 1e-6;

/// The most point tests `blockers` makes in full scans (a plane that the extreme points do
/// not refute is checked against every point, largest primitive first): a few milliseconds,
/// so a million-triangle mesh is not held up. A primitive left unchecked stays a blocker.
const SCAN_BUDGET: usize = 1 << 24;

/// A point of the scene's surfaces and how far off them a shadow ray may leave near it (`w`:
/// zero on flat faces).
type Point = Vec4;

/// Scenes of more primitives keep them all as blockers: the backends' second tree over the
/// blockers, which holds the meshes again, would then cost more to build and hold than
/// leaving a few walls out of shadow rays saves. Mitsuba's box rendered 1.05–1.08× as fast
/// without its walls in them; the box with the 81,920-triangle blob 1.024×, for about 60 ms
/// more build (277 against 216 ms; docs/performance.md).
pub const MAX_PRIMS: usize = 1 << 17;

/// The global indices (quads first, then triangles) of the primitives that can block a ray
/// between two surface points, in order: every primitive but those on a supporting plane
/// (all of them past `MAX_PRIMS`).
pub fn blockers(scene: &Scene) -> Vec<u32> {
    let n = scene.prim_count();
    if n > MAX_PRIMS {
        return (0..n as u32).collect();
    }
    // Every surface point lies in its primitive's vertices' convex hull, a smooth face's
    // lifted points within its size of it. A smooth face's shadow rays leave from off its
    // plane and a degenerate face has none: neither has a plane here.
    let mut points: Vec<Point> = Vec::with_capacity(4 * scene.quads.len() + 3 * scene.triangles.len());
    let mut planes: Vec<Option<(Vec3A, f32, f32)>> = Vec::with_capacity(n);
    let mut add = |prim: u32, verts: &[Vec3A], normal: Vec3A, area: f32| {
        let smooth = scene.vertex_normals_of(prim).is_some();
        let margin = if smooth { Aabb::from_points(verts).extent().length() } else { 0.0 };
        points.extend(verts.iter().map(|p| p.extend(margin)));
        let centre = verts.iter().copied().sum::<Vec3A>() / verts.len() as f32;
        let ok = !smooth && normal.is_finite() && area > 0.0;
        planes.push(ok.then(|| (normal, normal.dot(centre), area)));
    };
    for (i, q) in scene.quads.iter().enumerate() {
        add(i as u32, &q.vertices(), q.normal_raw().normalize(), q.area());
    }
    let nq = scene.quads.len() as u32;
    for (i, t) in scene.triangles.iter().enumerate() {
        add(nq + i as u32, &t.v, t.normal_raw().normalize(), t.area());
    }
    let scale = points.iter().fold(0.0f32, |m, p| m.max(p.truncate().abs().max_element()));
    let tol = ON_PLANE * scale;
    let supports = |pts: &[Point], (normal, d, _): (Vec3A, f32, f32)| {
        let (lo, hi) = spread(pts, normal, d);
        lo >= -tol || hi <= tol
    };
    let extremes = extreme_points(&points);
    let mut candidates: Vec<(u32, f32)> = planes
        .par_iter()
        .enumerate()
        .filter_map(|(i, p)| p.filter(|&p| supports(&extremes, p)).map(|p| (i as u32, p.2)))
        .collect();
    candidates.sort_by(|a, b| b.1.total_cmp(&a.1));
    candidates.truncate((SCAN_BUDGET / points.len().max(1)).max(1));
    let mut keep = vec![true; n];
    for (i, _) in candidates {
        let plane = planes[i as usize].expect("a candidate has a plane");
        let spreads = points.par_chunks(1 << 14).map(|c| spread(c, plane.0, plane.1));
        let (lo, hi) = spreads.reduce(|| (f32::INFINITY, f32::NEG_INFINITY), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        keep[i as usize] = lo < -tol && hi > tol;
    }
    (0..n as u32).filter(|&i| keep[i as usize]).collect()
}

/// The quads and triangles of `scene` that can block a shadow ray between surface points
/// (`blockers`), for a backend's second tree; `None` where that is all of them.
pub fn blocking_shapes(scene: &Scene) -> Option<(Vec<Quad>, Vec<Triangle>)> {
    shapes_of(scene, &blockers(scene))
}

/// `blocking_shapes` from `blockers(scene)` already found.
pub fn shapes_of(scene: &Scene, blockers: &[u32]) -> Option<(Vec<Quad>, Vec<Triangle>)> {
    if blockers.len() == scene.prim_count() {
        return None;
    }
    let nq = scene.quads.len() as u32;
    let (quads, triangles): (Vec<u32>, Vec<u32>) = blockers.iter().partition(|&&p| p < nq);
    Some((
        quads.iter().map(|&p| scene.quads[p as usize]).collect(),
        triangles.iter().map(|&p| scene.triangles[(p - nq) as usize]).collect(),
    ))
}

/// How far below and above the plane normal·x = d the points reach, margins included.
fn spread(pts: &[Point], normal: Vec3A, d: f32) -> (f32, f32) {
    let n = normal.extend(0.0);
    pts.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &p| {
        let s = n.dot(p) - d;
        (lo.min(s - p.w), hi.max(s + p.w))
    })
}

/// The points farthest along the 26 directions of a cube's faces, edges and corners (margins
/// included): a plane with points of these on both sides supports nothing.
fn extreme_points(points: &[Point]) -> Vec<Point> {
    // Thirteen axes, each with its two ends.
    let axes: [Vec3A; 13] = std::array::from_fn(|k| {
        let k = k as i32 + 14;
        Vec3A::new((k % 3 - 1) as f32, (k / 3 % 3 - 1) as f32, (k / 9 - 1) as f32).normalize()
    });
    let none = [(f32::NEG_INFINITY, Vec4::ZERO); 26];
    let best = |c: &[Point]| {
        let mut best = none;
        for &p in c {
            for (k, a) in axes.iter().enumerate() {
                let s = a.dot(p.truncate().into());
                for (j, r) in [(2 * k, s + p.w), (2 * k + 1, p.w - s)] {
                    if r > best[j].0 {
                        best[j] = (r, p);
                    }
                }
            }
        }
        best
    };
    let merge = |a: [(f32, Point); 26], b: [(f32, Point); 26]| {
        std::array::from_fn(|j| if b[j].0 > a[j].0 { b[j] } else { a[j] })
    };
    let best = points.par_chunks(1 << 14).map(best).reduce(|| none, merge);
    best.into_iter().filter(|b| b.0.is_finite()).map(|b| b.1).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mitsuba_box() -> Scene {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/mitsuba_cornell_box.toml");
        Scene::load(std::path::Path::new(path)).unwrap()
    }

    /// Mitsuba's box with a shelf under the floor, outside the room: the floor's plane then
    /// has the shelf below and the room above, and can block a ray from the shelf.
    fn box_over_a_shelf() -> Scene {
        let mut s = mitsuba_box();
        let q = |x: f32, z: f32| Vec3A::new(x, -1.5, z);
        s.quads.push(crate::geometry::Quad::new([q(-0.5, -0.5), q(0.5, -0.5), q(0.5, 0.5), q(-0.5, 0.5)]));
        s.quad_materials.push(s.quad_materials[0]);
        s
    }

    fn unblocking(scene: &Scene) -> Vec<u32> {
        let b = blockers(scene);
        (0..scene.prim_count() as u32).filter(|p| !b.contains(p)).collect()
    }

    #[test]
    fn a_rooms_walls_block_nothing_and_its_blocks_do() {
        // Mitsuba's box: walls 0-4 at ±1 (to one ulp), the short block 5-10, the tall one
        // 11-16 with its bottom (11) at y = -1.01, below the floor (2), and the light (17)
        // under the ceiling. Four walls and the tall block's bottom support everything; the
        // floor does not (the tall block pokes through it), nor does the light.
        let scene = mitsuba_box();
        assert_eq!(unblocking(&scene), [0, 1, 3, 4, 11]);
        // A shelf under the box: the tall block's bottom is no longer the lowest.
        assert_eq!(unblocking(&box_over_a_shelf()), [0, 1, 3, 4, 18]);
        // The built-in box: its right wall (5) leans, so the floor's corner at x = 552.8
        // pokes out past it; the floor (0), ceiling (2), back (3) and left (4) walls support.
        assert_eq!(unblocking(&Scene::cornell_box()), [0, 2, 3, 4]);
    }

    #[test]
    fn a_smooth_face_near_a_plane_keeps_it_blocking() {
        // A smooth face's shadow rays leave from up to its size off its plane, so a plane that
        // its corners lie above by less than that may have those origins below it.
        let mut scene = Scene::cornell_box();
        let floor = 0;
        assert!(unblocking(&scene).contains(&floor));
        let t = |x: f32, z: f32| Vec3A::new(x, 10.0, z);
        scene.triangles.push(crate::geometry::Triangle::new(t(400.0, 100.0), t(420.0, 100.0), t(400.0, 120.0)));
        scene.triangle_materials.push(scene.quad_materials[0]);
        assert!(unblocking(&scene).contains(&floor), "a flat triangle leaves the floor alone");
        scene.vertex_normals.push([Vec3A::Y; 4]);
        scene.triangle_normals.push(0);
        assert!(!unblocking(&scene).contains(&floor), "a smooth one keeps it blocking");
    }
}
