//! Triangles joined in pairs across their shared edges, each pair one quad whose two
//! triangles are the pair's: Embree's quad (v0, v1, v2, v3) is the triangles (v0, v1, v3) and
//! (v2, v3, v1), tested together, and a BVH over half as many primitives (docs/performance.md,
//! "Triangles in pairs": a 500,000-triangle height field 1.245× as fast without the robust
//! flag). The triangles stay exactly the mesh's, vertex for vertex; only how the backend
//! groups them changes.

use super::{Aabb, Triangle};
use glam::Vec3A;

/// How much larger than its larger triangle's a pair's bounding box may be (in surface area):
/// a grid's cell split on its diagonal is 1 (all three boxes are the cell's), and such pairs
/// rendered a 500,000-triangle height field 1.25× as fast as one triangle each; an
/// icosphere's best pairs are 1.36–2.2 (the 81,920-triangle blob, where pairing them all
/// rendered 0.96–1.03×), so those stay alone (docs/performance.md, "Triangles in pairs").
pub const TIGHT: f32 = 1.25;

/// A mesh's triangles as pairs and the ones left alone.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pairing {
    /// Each pair as a quad (v0, v1, v2, v3) whose triangles (v0, v1, v3) and (v2, v3, v1)
    /// are `tris[pairs[k][0]]` and `tris[pairs[k][1]]`, vertex for vertex.
    pub quads: Vec<[Vec3A; 4]>,
    pub pairs: Vec<[u32; 2]>,
    /// The triangles in no pair, in index order.
    pub alone: Vec<u32>,
}

/// The pairs of `tris`: shared edges are those whose end points are equal bit for bit, in
/// either direction (the winding does not matter to a two-sided test). Greedy in index order: each unpaired triangle takes, of its unpaired neighbours
/// whose union with it is `TIGHT`, the one that saves the most bounding-box surface area
/// (what a BVH's cost counts), ties to the lowest index, so a mesh always pairs the same way.
/// A grid's cell split on its diagonal becomes that cell again, where joining across the
/// cell's side would make a folded quad of twice the box.
pub fn pair_triangles(tris: &[Triangle]) -> Pairing {
    let bits = |v: Vec3A| v.to_array().map(f32::to_bits);
    let ends = |i: usize, e: usize| {
        let t = &tris[i];
        let (a, b) = (bits(t.v[e]), bits(t.v[(e + 1) % 3]));
        if a <= b {
            [a, b]
        } else {
            [b, a]
        }
    };
    // Every edge by a 64-bit hash of its end points, with its triangle and which edge it is,
    // sorted so that the edges a triangle shares lie side by side (a sort of 16-byte keys:
    // the end points themselves as keys, and a second sort of the candidate pairs, took 3×
    // as long on a 500,000-triangle mesh).
    let mut edges: Vec<(u64, u64)> = Vec::with_capacity(3 * tris.len());
    for i in 0..tris.len() {
        for e in 0..3 {
            let h = ends(i, e).as_flattened().iter().fold(0x243f_6a88_85a3_08d3u64, |h, &w| {
                (h ^ w as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29)
            });
            let h = crate::rng::splitmix64(h);
            edges.push((h, (i as u64) << 2 | e as u64));
        }
    }
    // The keys are distinct (they hold the triangle and edge), so the order is the same
    // whatever the threads.
    rayon::slice::ParallelSliceMut::par_sort_unstable(&mut edges[..]);
    // Where each triangle's edge e lies in the sorted list: the run of equal hashes there.
    let mut run = vec![(0u32, 0u32); 3 * tris.len()];
    let mut start = 0;
    while start < edges.len() {
        let end = start + edges[start..].iter().take_while(|x| x.0 == edges[start].0).count();
        for x in &edges[start..end] {
            run[3 * (x.1 >> 2) as usize + (x.1 & 3) as usize] = (start as u32, end as u32);
        }
        start = end;
    }
    let boxes: Vec<Aabb> = tris.iter().map(Triangle::bounds).collect();
    let mut paired = vec![false; tris.len()];
    let mut out = Pairing::default();
    for (i, t) in tris.iter().enumerate() {
        if paired[i] {
            continue;
        }
        paired[i] = true;
        // (saved area, neighbour, edge): the best, the lowest index among equals.
        let mut best: Option<(f32, u32, usize)> = None;
        for e in 0..3 {
            let (s, end) = run[3 * i + e];
            let shared = ends(i, e);
            for x in &edges[s as usize..end as usize] {
                let (j, f) = ((x.1 >> 2) as usize, (x.1 & 3) as usize);
                // An equal hash of other end points (a collision) is not a shared edge.
                if paired[j] || ends(j, f) != shared {
                    continue;
                }
                let (a, b) = (boxes[i].surface_area(), boxes[j].surface_area());
                let u = boxes[i].union(boxes[j]).surface_area();
                if u > TIGHT * a.max(b) {
                    continue;
                }
                let saved = a + b - u;
                if best.is_none_or(|(b, k, _)| saved > b || saved == b && (j as u32) < k) {
                    best = Some((saved, j as u32, e));
                }
            }
        }
        match best {
            Some((_, j, e)) => {
                paired[j as usize] = true;
                // The shared edge p–q: this triangle is (r, p, q) and the other (s, q, p)
                // for their third vertices r and s, so the quad is (r, p, s, q).
                let (p, q, r) = (t.v[e], t.v[(e + 1) % 3], t.v[(e + 2) % 3]);
                let other = &tris[j as usize];
                let s = other.v.into_iter().find(|&w| bits(w) != bits(p) && bits(w) != bits(q)).unwrap_or(other.v[0]);
                out.quads.push([r, p, s, q]);
                out.pairs.push([i as u32, j]);
            }
            None => out.alone.push(i as u32),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A triangle's vertices as a set (bit patterns, sorted): what a two-sided test sees.
    fn corners(v: [Vec3A; 3]) -> [[u32; 3]; 3] {
        let mut c = v.map(|v| v.to_array().map(f32::to_bits));
        c.sort();
        c
    }

    /// An n×n grid of squares on z = 0, each split into two triangles along alternating
    /// diagonals and wound alternately, then shuffled.
    fn grid(n: usize) -> Vec<Triangle> {
        let p = |x: usize, y: usize| Vec3A::new(x as f32 * 0.37, y as f32 * 0.41, 0.0);
        let mut tris = Vec::new();
        for y in 0..n {
            for x in 0..n {
                let (a, b, c, d) = (p(x, y), p(x + 1, y), p(x + 1, y + 1), p(x, y + 1));
                if (x + y) % 2 == 0 {
                    tris.push(Triangle::new(a, b, c));
                    tris.push(Triangle::new(a, d, c));
                } else {
                    tris.push(Triangle::new(b, c, d));
                    tris.push(Triangle::new(d, a, b));
                }
            }
        }
        let mut r = crate::rng::Rng::for_stream(3, 0, 0);
        for i in (1..tris.len()).rev() {
            tris.swap(i, (r.next_f32() * (i + 1) as f32) as usize % (i + 1));
        }
        tris
    }

    #[test]
    fn pairs_are_the_meshs_own_triangles_each_once() {
        for n in [1, 2, 7, 16] {
            let mut tris = grid(n);
            // A lone triangle far away, and a degenerate one, stay on their own.
            tris.push(Triangle::new(Vec3A::splat(9.0), Vec3A::new(9.0, 10.0, 9.0), Vec3A::new(10.0, 9.0, 9.0)));
            tris.push(Triangle::new(Vec3A::ONE, Vec3A::ONE, Vec3A::ONE));
            let Pairing { quads, pairs, alone } = pair_triangles(&tris);
            assert_eq!(quads.len(), pairs.len());
            let mut seen = vec![0; tris.len()];
            for (q, &[a, b]) in quads.iter().zip(&pairs) {
                // Embree's two triangles of the quad are the pair's, vertex for vertex.
                assert_eq!(corners([q[0], q[1], q[3]]), corners(tris[a as usize].v), "{n}: first of {q:?}");
                assert_eq!(corners([q[2], q[3], q[1]]), corners(tris[b as usize].v), "{n}: second of {q:?}");
                (seen[a as usize], seen[b as usize]) = (seen[a as usize] + 1, seen[b as usize] + 1);
            }
            alone.iter().for_each(|&i| seen[i as usize] += 1);
            assert!(seen.iter().all(|&k| k == 1), "{n}: every triangle in exactly one pair or alone");
            // Each cell's diagonal is the tight pair: the grid pairs back into its cells, and
            // only the two extra triangles stay alone.
            assert_eq!(alone, vec![2 * n as u32 * n as u32, 2 * n as u32 * n as u32 + 1], "{n}: triangles alone");
            for q in &quads {
                let (lo, hi) = q.iter().fold((q[0], q[0]), |(lo, hi), &v| (lo.min(v), hi.max(v)));
                assert!(
                    (hi - lo - Vec3A::new(0.37, 0.41, 0.0)).abs().max_element() < 1e-5,
                    "{n}: {q:?} is not one cell"
                );
            }
        }
    }

    #[test]
    fn loose_pairs_stay_alone() {
        // Two equilateral triangles across an edge (an icosphere's faces): their union's box
        // is 1.5 times either one's in surface area, past `TIGHT`.
        let h = 3f32.sqrt() / 2.0;
        let (a, b) = (Vec3A::ZERO, Vec3A::new(1.0, 0.0, 0.0));
        let tris = [Triangle::new(a, b, Vec3A::new(0.5, h, 0.1)), Triangle::new(b, a, Vec3A::new(0.5, -h, 0.1))];
        assert_eq!(pair_triangles(&tris), Pairing { alone: vec![0, 1], ..Pairing::default() });
        // The two halves of a square across its diagonal: one quad, the square.
        let (c, d) = (Vec3A::new(1.0, 1.0, 0.0), Vec3A::new(0.0, 1.0, 0.0));
        let p = pair_triangles(&[Triangle::new(a, b, c), Triangle::new(a, c, d)]);
        assert_eq!(p, Pairing { quads: vec![[b, c, d, a]], pairs: vec![[0, 1]], alone: vec![] });
    }

    #[test]
    fn triangles_that_share_no_edge_stay_alone() {
        // Two triangles meeting at one vertex, and two whose edges overlap but whose end
        // points differ: neither pair shares an edge.
        let o = Vec3A::ZERO;
        let tris = [
            Triangle::new(o, Vec3A::X, Vec3A::Y),
            Triangle::new(o, -Vec3A::X, -Vec3A::Y),
            Triangle::new(Vec3A::Z, Vec3A::Z + 2.0 * Vec3A::X, Vec3A::Z + Vec3A::Y),
            Triangle::new(Vec3A::Z, Vec3A::Z + Vec3A::X, Vec3A::Z - Vec3A::Y),
        ];
        assert_eq!(pair_triangles(&tris).alone, vec![0, 1, 2, 3]);
    }
}
