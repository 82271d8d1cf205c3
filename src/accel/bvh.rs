//! A bounding volume hierarchy with a binned surface-area-heuristic build (Wald 2007, "On fast
//! construction of SAH-based bounding volume hierarchies"), flattened depth-first so the left
//! child follows its parent, and traversed nearest child first with an explicit stack.

use super::Intersector;
use crate::geometry::triangle::TriRay;
use crate::geometry::{Aabb, Hit, Quad, Ray, Triangle};
use crate::scene::{Scene, Shape};
use glam::Vec3A;

const BINS: usize = 16;
const MAX_LEAF: usize = 4;
/// Cost of one primitive test relative to one node visit, for the SAH.
const PRIM_COST: f32 = 1.5;

#[derive(Clone, Copy, Debug)]
struct Node {
    bounds: Aabb,
    /// Leaf: first primitive in `order`; inner: index of the right child.
    offset: u32,
    /// Leaf: number of primitives (> 0); inner: 0.
    count: u32,
}

/// A primitive of a leaf: its kind and index in `quads` or `triangles`.
#[derive(Clone, Copy, Debug)]
enum Prim<'a> {
    Quad(&'a Quad, u32),
    Triangle(&'a Triangle, u32),
}

pub struct Bvh {
    nodes: Vec<Node>,
    /// Global primitive indices (quads first, then triangles) in leaf order: 4 bytes each, so
    /// a 4M-triangle mesh does not carry a second copy of its geometry per leaf slot.
    order: Vec<u32>,
    quads: Vec<Quad>,
    triangles: Vec<Triangle>,
    /// The primitives that can block a shadow ray between surface points
    /// (`occluders::blockers`), for `shadowed`; `None` where that is all of them.
    shadow: Option<Box<Bvh>>,
}

struct BuildItem {
    bounds: Aabb,
    centroid: Vec3A,
    prim: u32,
}

impl Bvh {
    pub fn build(scene: &Scene) -> Bvh {
        let mut bvh = Self::from_parts(scene.quads.clone(), scene.triangles.clone());
        bvh.shadow = super::occluders::blocking_shapes(scene).map(|(q, t)| Box::new(Self::from_parts(q, t)));
        bvh
    }

    /// A BVH over `shapes`, which must list quads before triangles (the global order).
    pub fn from_shapes(shapes: &[Shape]) -> Bvh {
        let quads: Vec<Quad> =
            shapes.iter().filter_map(|s| if let Shape::Quad(q) = s { Some(*q) } else { None }).collect();
        let tris: Vec<Triangle> =
            shapes.iter().filter_map(|s| if let Shape::Triangle(t) = s { Some(*t) } else { None }).collect();
        assert!(shapes[..quads.len()].iter().all(|s| matches!(s, Shape::Quad(_))), "quads must come first");
        Self::from_parts(quads, tris)
    }

    fn from_parts(quads: Vec<Quad>, triangles: Vec<Triangle>) -> Bvh {
        let bounds = quads.iter().map(|q| q.bounds()).chain(triangles.iter().map(|t| t.bounds()));
        let mut items: Vec<BuildItem> = bounds
            .enumerate()
            .map(|(i, bounds)| BuildItem { bounds, centroid: bounds.centroid(), prim: i as u32 })
            .collect();
        let mut nodes = Vec::with_capacity(2 * items.len().max(1));
        if items.is_empty() {
            nodes.push(Node { bounds: Aabb::EMPTY, offset: 0, count: 0 });
        } else {
            let n = items.len();
            build_node(&mut items, 0, n, &mut nodes);
        }
        let order = items.iter().map(|it| it.prim).collect();
        Bvh { nodes, order, quads, triangles, shadow: None }
    }

    #[inline]
    fn prim(&self, id: u32) -> Prim<'_> {
        let nq = self.quads.len() as u32;
        if id < nq {
            Prim::Quad(&self.quads[id as usize], id)
        } else {
            Prim::Triangle(&self.triangles[(id - nq) as usize], id)
        }
    }

    /// Walks the tree; `visit` tests one leaf primitive and returns the new tmax (or stops the
    /// walk by returning `None`).
    #[inline]
    fn traverse(&self, ray: &Ray, tmin: f32, mut tmax: f32, mut visit: impl FnMut(Prim, f32) -> Option<f32>) {
        if self.order.is_empty() {
            return;
        }
        let inv = Vec3A::ONE / ray.d;
        let mut stack = [0u32; 64];
        let mut sp = 0usize;
        let mut node = 0usize;
        loop {
            let n = &self.nodes[node];
            if n.count > 0 {
                for &id in &self.order[n.offset as usize..(n.offset + n.count) as usize] {
                    match visit(self.prim(id), tmax) {
                        Some(t) => tmax = t,
                        None => return,
                    }
                }
            } else {
                let (l, r) = (node + 1, n.offset as usize);
                let tl = slab(&self.nodes[l].bounds, ray.o, inv, tmin, tmax);
                let tr = slab(&self.nodes[r].bounds, ray.o, inv, tmin, tmax);
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, far) = if a <= b { (l, r) } else { (r, l) };
                        stack[sp] = far as u32;
                        sp += 1;
                        node = near;
                        continue;
                    }
                    (Some(_), None) => {
                        node = l;
                        continue;
                    }
                    (None, Some(_)) => {
                        node = r;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            if sp == 0 {
                return;
            }
            sp -= 1;
            node = stack[sp] as usize;
        }
    }
}

/// Entry distance of the ray into the box, if it enters within (tmin, tmax).
#[inline]
fn slab(b: &Aabb, o: Vec3A, inv: Vec3A, tmin: f32, tmax: f32) -> Option<f32> {
    let t0 = (b.min - o) * inv;
    let t1 = (b.max - o) * inv;
    // min/max drop a NaN (0·∞ when the ray lies in a slab plane) in favour of the other bound.
    let near = t0.min(t1).max_element().max(tmin);
    let far = t0.max(t1).min_element().min(tmax);
    // The far bound is widened by 2 ulp-ish so rounding cannot cull a box the ray grazes.
    (near <= far * (1.0 + 4.0 * f32::EPSILON)).then_some(near)
}

fn build_node(items: &mut [BuildItem], start: usize, end: usize, nodes: &mut Vec<Node>) -> usize {
    let me = nodes.len();
    let slice = &mut items[start..end];
    let bounds = slice.iter().fold(Aabb::EMPTY, |b, it| b.union(it.bounds));
    nodes.push(Node { bounds, offset: start as u32, count: (end - start) as u32 });
    if end - start <= 1 {
        return me;
    }
    let cb = slice.iter().fold(Aabb::EMPTY, |b, it| b.grow(it.centroid));
    let ext = cb.extent();
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    // `None`: no useful SAH split, so split at the centroid median (only when too many for a leaf).
    let sah_split = if ext[axis] <= 0.0 {
        None
    } else {
        // Binned SAH along the widest centroid axis.
        let scale = BINS as f32 / ext[axis];
        let bin_of = |it: &BuildItem| (((it.centroid[axis] - cb.min[axis]) * scale) as usize).min(BINS - 1);
        let mut bin_bounds = [Aabb::EMPTY; BINS];
        let mut bin_count = [0usize; BINS];
        for it in slice.iter() {
            let b = bin_of(it);
            bin_bounds[b] = bin_bounds[b].union(it.bounds);
            bin_count[b] += 1;
        }
        let mut right_area = [0.0f32; BINS];
        let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
        for i in (1..BINS).rev() {
            acc = acc.union(bin_bounds[i]);
            cnt += bin_count[i];
            right_area[i] = acc.surface_area() * cnt as f32;
        }
        let (mut best, mut best_cost) = (0, f32::INFINITY);
        let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
        for i in 0..BINS - 1 {
            acc = acc.union(bin_bounds[i]);
            cnt += bin_count[i];
            let cost = acc.surface_area() * cnt as f32 + right_area[i + 1];
            if cnt > 0 && cnt < end - start && cost < best_cost {
                best_cost = cost;
                best = i;
            }
        }
        let leaf_cost = bounds.surface_area() * (end - start) as f32 * PRIM_COST;
        let split_cost = bounds.surface_area() + best_cost * PRIM_COST;
        if best_cost.is_infinite() {
            None
        } else if end - start <= MAX_LEAF && split_cost >= leaf_cost {
            return me;
        } else {
            // Partition in place: bins up to `best` go left.
            let (mut i, mut j) = (0, slice.len());
            while i < j {
                if bin_of(&slice[i]) <= best {
                    i += 1;
                } else {
                    j -= 1;
                    slice.swap(i, j);
                }
            }
            Some(i)
        }
    };
    let split = match sah_split {
        Some(i) => i,
        None if end - start <= MAX_LEAF => return me,
        None => {
            let mid = (end - start) / 2;
            slice.select_nth_unstable_by(mid, |a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
            mid
        }
    };
    let split = start + split;
    build_node(items, start, split, nodes);
    let right = build_node(items, split, end, nodes);
    nodes[me].offset = right as u32;
    nodes[me].count = 0;
    me
}

impl Intersector for Bvh {
    fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let tri_ray = TriRay::new(ray.o, ray.d);
        let mut best: Option<Hit> = None;
        self.traverse(ray, tmin, tmax, |p, tmax| {
            let (hit, prim) = match p {
                Prim::Quad(q, id) => (q.intersect(ray.o, ray.d, tmin, tmax), id),
                Prim::Triangle(t, id) => (t.intersect(&tri_ray, tmin, tmax), id),
            };
            if let Some((t, u, v)) = hit {
                best = Some(Hit { t, prim, u, v });
                Some(t)
            } else {
                Some(tmax)
            }
        });
        best
    }

    fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
        let tri_ray = TriRay::new(ray.o, ray.d);
        let mut blocked = false;
        self.traverse(ray, tmin, tmax, |p, tmax| {
            let hit = match p {
                Prim::Quad(q, _) => q.intersect(ray.o, ray.d, tmin, tmax).is_some(),
                Prim::Triangle(t, _) => t.intersect(&tri_ray, tmin, tmax).is_some(),
            };
            if hit {
                blocked = true;
                None
            } else {
                Some(tmax)
            }
        });
        blocked
    }

    fn shadowed(&self, ray: &Ray, tmax: f32) -> bool {
        self.shadow.as_deref().unwrap_or(self).occluded(ray, 0.0, tmax)
    }

    fn name(&self) -> &'static str {
        "bvh"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Closest hit over every primitive, the slow way.
    fn brute_force(shapes: &[Shape], ray: &Ray) -> Option<Hit> {
        let tr = TriRay::new(ray.o, ray.d);
        let mut best: Option<Hit> = None;
        for (i, s) in shapes.iter().enumerate() {
            let tmax = best.map_or(f32::INFINITY, |h| h.t);
            let hit = match s {
                Shape::Quad(q) => q.intersect(ray.o, ray.d, 0.0, tmax),
                Shape::Triangle(t) => t.intersect(&tr, 0.0, tmax),
            };
            if let Some((t, u, v)) = hit {
                best = Some(Hit { t, prim: i as u32, u, v });
            }
        }
        best
    }

    fn random_shapes(n: usize, rng: &mut Rng) -> Vec<Shape> {
        let mut shapes = Vec::new();
        let mut rv = |s: f32| Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * s;
        for i in 0..n {
            let c = rv(10.0);
            let (a, b) = (rv(1.0) - Vec3A::splat(0.5), rv(1.0) - Vec3A::splat(0.5));
            if i % 2 == 0 {
                shapes.push(Shape::Triangle(Triangle::new(c, c + a, c + b)));
            } else {
                // A parallelogram: always planar and convex.
                shapes.push(Shape::Quad(Quad::new([c, c + a, c + a + b, c + b])));
            }
        }
        // The global order: quads first.
        shapes.sort_by_key(|s| matches!(s, Shape::Triangle(_)));
        shapes
    }

    #[test]
    fn bvh_closest_hit_matches_brute_force() {
        let mut rng = Rng::for_stream(21, 0, 0);
        let shapes = random_shapes(2000, &mut rng);
        let bvh = Bvh::from_shapes(&shapes);
        let mut hits = 0;
        for _ in 0..20_000 {
            let o = Vec3A::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 14.0 - Vec3A::splat(2.0);
            let d = crate::sampling::Frame::new(Vec3A::Z)
                .to_world(crate::sampling::cosine_hemisphere(rng.next_f32(), rng.next_f32()))
                * if rng.next_f32() < 0.5 { 1.0 } else { -1.0 };
            let ray = Ray { o, d: Vec3A::new(d.z, d.x, d.y).normalize() };
            let want = brute_force(&shapes, &ray);
            let got = bvh.intersect(&ray, 0.0, f32::INFINITY);
            assert_eq!(got.map(|h| h.prim), want.map(|h| h.prim), "ray {ray:?}");
            if let (Some(g), Some(w)) = (got, want) {
                assert_eq!(g.t, w.t);
                hits += 1;
            }
            assert_eq!(bvh.occluded(&ray, 0.0, f32::INFINITY), want.is_some());
            if let Some(w) = want {
                assert!(!bvh.occluded(&ray, 0.0, w.t * 0.999), "occluded before the closest hit");
            }
        }
        assert!(hits > 3000, "{hits}");
    }

    #[test]
    fn empty_and_single_primitive_trees_work() {
        let ray = Ray { o: Vec3A::new(0.25, 0.25, 1.0), d: -Vec3A::Z };
        assert!(Bvh::from_shapes(&[]).intersect(&ray, 0.0, f32::INFINITY).is_none());
        let v = Vec3A::new;
        let one = [Shape::Triangle(Triangle::new(v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.)))];
        let h = Bvh::from_shapes(&one).intersect(&ray, 0.0, f32::INFINITY).unwrap();
        assert!((h.t - 1.0).abs() < 1e-6);
    }
}
