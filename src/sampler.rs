//! The numbers one camera sample consumes, by what they are for.
//!
//! Two samplers behind one interface. `Sobol` (the default) is sample-indexed: sample `i` of
//! pixel `p` is point `i` of an Owen-scrambled Sobol sequence (Burley 2020, the
//! `sobol_burley` crate) whose scramble is seeded from (image seed, p), so a sample's numbers
//! depend on nothing but its pixel and index. `Independent` draws from the tile's MT19937
//! stream (`rng::Rng`) in the order the integrator asks, as radiant always did.
//!
//! Dimension layout (Sobol). Stratified numbers come in 4-D sets, each its own Owen-scrambled
//! and index-shuffled 4-D Sobol sequence (dims 0–3 of Sobol under a seed of (pixel, set):
//! Burley's padding), stratified within itself and randomly associated with the other sets.
//! The sets chain the 2-D quantities of a path in the order its integrand nests them:
//!
//! | set | dims 0, 1 | dims 2, 3 |
//! | --- | --- | --- |
//! | 0 | pixel jitter x, y | point on the area light at vertex 0 |
//! | k (1 ≤ k < `STRATIFIED_SETS` = 4) | BRDF direction at vertex k − 1 | point on the area light at vertex k |
//! | roulette r (r < `ROULETTE_VERTICES` / 4 = 2) | roulette at vertices 4r, 4r + 1 | roulette at vertices 4r + 2, 4r + 3 |
//!
//! (vertex 0 is the camera ray's hit; the roulette sets' four dims are four 1-D numbers). So
//! the direct layer's integrand (pixel × point on the light, for one light) is one 4-D Sobol
//! sequence and jointly stratified, and so is each bounce with the light sample at its end.
//! Dims 0 and 1 are a (0,2)-sequence: every aligned power-of-two block of a pixel's samples is
//! stratified in the pixel jitter and the bounce direction; dims 2 and 3 (the light point) and
//! the pairs across (pixel x against light u) are (2,2)-nets in every such block, and each
//! roulette number is stratified alone (tested).
//! Measured on the Cornell box (tests/converge.rs, 16…1024 spp): the direct layer's error falls
//! as spp^-1.41 with the pixel and the light in one set, spp^-1.09 with each in its own 2-D set.
//!
//! Everything else is independent: the 1-D choices at every vertex (which area light, which
//! point light, which BRDF lobe), the numbers of vertices past the stratified sets and the
//! roulette past `ROULETTE_VERTICES`, drawn in call order from a SplitMix64 stream seeded from
//! (pixel, index), so still sample-indexed and deterministic. A choice the scene never makes
//! (one area light; no Phong material and no mirror lobes) draws no number: the integrator
//! says which it makes (`light`/`bounce`'s `choice`), and the stream's next number goes to
//! the next draw instead. Why these sizes (measured on
//! Mitsuba's Cornell box at 1024 spp, 3 seeds, docs/performance.md): the chain through vertex 3
//! lowers the relMSE by 2.0% against 2 sets, the stratified roulette a further 2.2% (roulette
//! starts at vertex 4 by default, so vertices 4–7 are its first four decisions), 6 sets add
//! nothing more; together they cost 2.7% more instructions than independent numbers. The 1-D
//! choices are discrete decisions that a one-light Lambertian scene never makes. A pixel past
//! 2^16 samples (the sequence length of `sobol_burley`) continues with a fresh scramble per
//! 2^16 samples.

use crate::rng::{splitmix64, Rng};

/// Which numbers a render draws: stratified (Sobol) or independent (MT19937).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    /// Owen-scrambled Sobol points indexed by the sample's index in its pixel.
    #[default]
    Sobol,
    /// Independent uniform numbers from each tile's MT19937 stream.
    Independent,
}

impl SamplerKind {
    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Sobol => "sobol",
            SamplerKind::Independent => "independent",
        }
    }
}

/// The length of one scrambled Sobol sequence in `sobol_burley`.
pub const SEQUENCE: u64 = 1 << 16;

/// Stratified 4-D sets per sample (see the layout): the pixel, then three bounces.
pub const STRATIFIED_SETS: u32 = 4;

/// Vertices whose roulette number is stratified: vertex v takes dim v % 4 of roulette set
/// v / 4, a 1-D (0,1)-sequence in every aligned power-of-two block of the pixel's samples.
pub const ROULETTE_VERTICES: u32 = 8;
const ROULETTE_SETS: usize = ROULETTE_VERTICES.div_ceil(4) as usize;

/// Dims 0–3 of the Sobol sequence for each byte of a 16-bit index in reversed-bit form
/// (`sobol_burley`'s), top byte first: the points are linear in the index bits over GF(2),
/// so two look-ups replace the crate's loop over the bits (the same bits, faster; tested).
struct Tables {
    top: [[u32; 4]; 256],
    next: [[u32; 4]; 256],
}

fn tables() -> &'static Tables {
    static T: std::sync::OnceLock<Tables> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let row = |rev: u32| <[u32; 4]>::from(sobol_burley::parts::sobol_int4_rev(rev, 0));
        Tables {
            top: std::array::from_fn(|b| row((b as u32) << 24)),
            next: std::array::from_fn(|b| row((b as u32) << 16)),
        }
    })
}

/// The scrambles of one 4-D Sobol sequence: Burley's index shuffle and the Owen scramble of
/// each dimension, all hashed from the sequence's seed as `sobol_burley::sample` hashes them.
#[derive(Clone, Copy, Debug, Default)]
struct SetSeeds {
    shuffle: u32,
    dims: [u32; 4],
}

impl SetSeeds {
    fn new(seed: u32) -> SetSeeds {
        use sobol_burley::parts::hash;
        let s = seed.wrapping_mul(0x9c8f2d3b);
        let c = [0x912f69ba, 0x174f18ab, 0x691e72ca, 0xb40cc1b8u32];
        SetSeeds { shuffle: hash(seed ^ 0x79c68e4a), dims: c.map(|c| hash(s ^ c)) }
    }

    /// The unscrambled dims 0–3 of point `index` (< 2^16, given bit-reversed) after the
    /// index shuffle, as the two table rows whose XOR they are.
    #[inline]
    fn rows(&self, index_rev: u32) -> (&'static [u32; 4], &'static [u32; 4]) {
        let t = tables();
        let i = sobol_burley::parts::owen_scramble_rev(index_rev, self.shuffle);
        (&t.top[(i >> 24) as usize], &t.next[(i >> 16 & 255) as usize])
    }

    /// Dim `k` (< 4) from `rows`, Owen-scrambled.
    #[inline]
    fn dim(&self, (a, b): (&[u32; 4], &[u32; 4]), k: usize) -> f32 {
        use sobol_burley::parts::{owen_scramble_rev, u32_to_f32_norm};
        u32_to_f32_norm(owen_scramble_rev(a[k] ^ b[k], self.dims[k]).reverse_bits())
    }

    /// Dims `2h` and `2h + 1` of point `index` (bit-reversed): exactly
    /// `sobol_burley::sample(index, d, seed)` for those d.
    #[inline]
    fn pair(&self, index_rev: u32, h: usize) -> (f32, f32) {
        let rows = self.rows(index_rev);
        (self.dim(rows, 2 * h), self.dim(rows, 2 * h + 1))
    }

    /// Dim `k` (< 4) of point `index` (bit-reversed): `sobol_burley::sample(index, k, seed)`.
    #[inline]
    fn one(&self, index_rev: u32, k: usize) -> f32 {
        self.dim(self.rows(index_rev), k & 3)
    }
}

/// What the samples of one pixel share (within a run of 2^16 samples): the scrambles of its
/// stratified sets and the seed of its independent numbers. Hashed once per pixel and pass
/// rather than per sample.
#[derive(Clone, Copy, Debug, Default)]
pub struct PixelSeeds {
    sets: [SetSeeds; STRATIFIED_SETS as usize],
    roulette: [SetSeeds; ROULETTE_SETS],
    tail: u64,
}

impl PixelSeeds {
    /// The seeds of pixel (`x`, `y`) of the image seeded `image_seed`, for its samples
    /// `chunk`·2^16 .. (`chunk` + 1)·2^16 (`chunk` = index / 2^16).
    pub fn new(image_seed: u64, x: u32, y: u32, chunk: u64) -> PixelSeeds {
        let h = splitmix64(image_seed ^ ((y as u64) << 32 | x as u64).wrapping_mul(GOLDEN) ^ chunk.rotate_left(40));
        let seed = h as u32 ^ (h >> 32) as u32;
        let set = |k: u32| SetSeeds::new(sobol_burley::parts::hash(seed ^ k.wrapping_mul(0x2545_f491)));
        let sets = std::array::from_fn(|k| set(k as u32));
        // Numbered after every set the chain could have, so the chain's seeds never move.
        let roulette = std::array::from_fn(|k| set(64 + k as u32));
        PixelSeeds { sets, roulette, tail: h }
    }
}

/// One camera sample's Sobol point: its pixel's seeds, its index, and the stream of its
/// independent numbers.
#[derive(Clone, Copy, Debug)]
pub struct Sobol<'a> {
    seeds: &'a PixelSeeds,
    /// The index in its 2^16-sample run, bit-reversed.
    index_rev: u32,
    /// SplitMix64 state of the independent numbers, and a drawn half kept for the next call.
    tail: u64,
    spare: Option<f32>,
}

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

impl<'a> Sobol<'a> {
    /// Sample `index` of the pixel whose seeds (for `index / 2^16`) are `seeds`.
    pub fn new(seeds: &'a PixelSeeds, index: u64) -> Sobol<'a> {
        let index = (index % SEQUENCE) as u32;
        Sobol { seeds, index_rev: index.reverse_bits(), tail: splitmix64(seeds.tail ^ index as u64), spare: None }
    }

    /// Dims `2h`, `2h + 1` of set `set`: stratified below `STRATIFIED_SETS`, else independent.
    #[inline]
    fn pair(&mut self, set: u32, h: usize) -> (f32, f32) {
        match self.seeds.sets.get(set as usize) {
            Some(s) => s.pair(self.index_rev, h),
            None => (self.next(), self.next()),
        }
    }

    /// `Sampler::choice_and_pair` of this point.
    #[inline(always)]
    fn choice_and_pair(&mut self, set: u32, h: usize, choice: bool) -> (f32, f32, f32) {
        let c = if choice { self.next() } else { 0.0 };
        let (u, v) = self.pair(set, h);
        (c, u, v)
    }

    /// The next independent number.
    #[inline]
    fn next(&mut self) -> f32 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        self.tail = self.tail.wrapping_add(GOLDEN);
        let z = splitmix64(self.tail);
        self.spare = Some((z >> 40) as f32 * (1.0 / 16_777_216.0));
        ((z >> 16) as u32 >> 8) as f32 * (1.0 / 16_777_216.0)
    }
}

/// The numbers of one camera sample, asked for by purpose (see the module's layout).
pub enum Sampler<'a> {
    /// The tile's stream, drawn in call order; the vertex arguments are ignored.
    Independent(&'a mut Rng),
    Sobol(Sobol<'a>),
}

impl<'a> Sampler<'a> {
    /// Sample `index` of a pixel: its Sobol point where the pixel's `seeds` are given, else
    /// the tile's `stream`.
    #[inline]
    pub fn new(stream: &'a mut Rng, seeds: Option<&'a PixelSeeds>, index: u64) -> Sampler<'a> {
        match seeds {
            Some(s) => Sampler::Sobol(Sobol::new(s, index)),
            None => Sampler::Independent(stream),
        }
    }

    /// The jitter of the camera sample inside its pixel.
    #[inline]
    pub fn pixel(&mut self) -> (f32, f32) {
        match self {
            Sampler::Independent(r) => r.next_2d(),
            Sampler::Sobol(s) => s.pair(0, 0),
        }
    }

    /// Light sampling at `vertex`: (which area light, u, v of the point on it). The choice is
    /// drawn only where `choice` says the scene makes it (`PathTracer::light_choice`), else 0.
    #[inline]
    pub fn light(&mut self, vertex: u32, choice: bool) -> (f32, f32, f32) {
        self.choice_and_pair(vertex, 1, choice)
    }

    /// The choice among several point lights at `vertex`.
    #[inline]
    pub fn point_light(&mut self, _vertex: u32) -> f32 {
        match self {
            Sampler::Independent(r) => r.next_f32(),
            Sampler::Sobol(s) => s.next(),
        }
    }

    /// The bounce at `vertex`: (which lobe, u, v of the direction), the choice drawn only
    /// where `choice` says so, as for `light`.
    #[inline]
    pub fn bounce(&mut self, vertex: u32, choice: bool) -> (f32, f32, f32) {
        self.choice_and_pair(vertex.saturating_add(1), 0, choice)
    }

    /// A 1-D choice where `choice` (else 0), then dims `2h`, `2h + 1` of Sobol set `set` (in
    /// that order from the stream for `Independent`).
    #[inline]
    fn choice_and_pair(&mut self, set: u32, h: usize, choice: bool) -> (f32, f32, f32) {
        match self {
            Sampler::Independent(r) => independent_triple(r, choice),
            Sampler::Sobol(s) => s.choice_and_pair(set, h, choice),
        }
    }

    /// Russian roulette after the bounce at `vertex`.
    #[inline]
    pub fn roulette(&mut self, vertex: u32) -> f32 {
        match self {
            Sampler::Independent(r) => r.next_f32(),
            Sampler::Sobol(s) => match s.seeds.roulette.get((vertex / 4) as usize) {
                Some(set) => set.one(s.index_rev, (vertex % 4) as usize),
                None => s.next(),
            },
        }
    }
}

/// Three numbers from the stream: a 1-D choice (0 and not drawn unless `choice`), then a
/// 2-D point.
#[inline(always)]
fn independent_triple(r: &mut Rng, choice: bool) -> (f32, f32, f32) {
    let c = if choice { r.next_f32() } else { 0.0 };
    let (u, v) = r.next_2d();
    (c, u, v)
}

/// The numbers of a batch of camera samples traced together (one sample index over a tile's
/// pixels): each lane's own Sobol point, or the tile's stream, which every lane draws from in
/// the order the stages ask.
pub enum Lanes<'a> {
    Independent(&'a mut Rng),
    Sobol(Vec<Sobol<'a>>),
}

impl<'a> Lanes<'a> {
    /// Runs `f` with lane `lane`'s sampler; a Sobol lane keeps what it drew for its next call.
    #[inline(always)]
    pub fn with<R>(&mut self, lane: usize, f: impl FnOnce(&mut Sampler) -> R) -> R {
        match self {
            Lanes::Independent(r) => f(&mut Sampler::Independent(r)),
            Lanes::Sobol(v) => {
                let mut s = Sampler::Sobol(v[lane]);
                let out = f(&mut s);
                if let Sampler::Sobol(t) = s {
                    v[lane] = t;
                }
                out
            }
        }
    }

    /// `Sampler::light(vertex, choice)` of each of `lanes`, in order: one pass over the
    /// batch, so the lanes' hashes overlap instead of waiting on each other.
    pub fn light_all(&mut self, lanes: &[u32], vertex: u32, choice: bool, out: &mut Vec<(f32, f32, f32)>) {
        self.triples(lanes, vertex, 1, choice, out)
    }

    /// `Sampler::bounce(vertex, choice)` of each of `lanes`, in order.
    pub fn bounce_all(&mut self, lanes: &[u32], vertex: u32, choice: bool, out: &mut Vec<(f32, f32, f32)>) {
        self.triples(lanes, vertex.saturating_add(1), 0, choice, out)
    }

    /// `Sampler::pixel` of the first `n` lanes, in order.
    pub fn pixel_all(&mut self, n: usize, out: &mut Vec<(f32, f32)>) {
        out.clear();
        match self {
            Lanes::Independent(r) => out.extend((0..n).map(|_| r.next_2d())),
            Lanes::Sobol(v) => {
                let mut pairs = Vec::with_capacity(n);
                stratified_pairs(&v[..n], None, 0, 0, &mut pairs);
                out.extend(pairs.iter().map(|&(_, u, v)| (u, v)));
            }
        }
    }

    fn triples(&mut self, lanes: &[u32], set: u32, h: usize, choice: bool, out: &mut Vec<(f32, f32, f32)>) {
        out.clear();
        match self {
            Lanes::Independent(r) => out.extend(lanes.iter().map(|_| independent_triple(r, choice))),
            // A stratified set is a function of the lane's pixel and index alone: every lane's
            // pair at once, then the choices from each lane's own stream, which pairs never
            // draw from (so each lane gets the numbers `choice_and_pair` gives it).
            Lanes::Sobol(v) if set < STRATIFIED_SETS => {
                stratified_pairs(v, Some(lanes), set as usize, h, out);
                if choice {
                    for (o, &l) in out.iter_mut().zip(lanes) {
                        o.0 = v[l as usize].next();
                    }
                }
            }
            Lanes::Sobol(v) => out.extend(lanes.iter().map(|&l| v[l as usize].choice_and_pair(set, h, choice))),
        }
    }
}

/// (0, dim 2h, dim 2h + 1) of stratified set `set` for each of `lanes` of `v` (every lane of
/// `v` where `None`), in order: `pairs_in_lanes` compiled a second time for AVX2 and chosen at
/// run time, since baseline x86-64 (SSE2) has no 32-bit vector multiply, which the scrambles
/// are made of (docs/performance.md, "Sobol numbers eight lanes at a time": 1.067× whole
/// renders with AVX2, 1.026× without).
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn stratified_pairs(v: &[Sobol], lanes: Option<&[u32]>, set: usize, h: usize, out: &mut Vec<(f32, f32, f32)>) {
    pairs_in_lanes(v, lanes, set, h, out)
}

/// `SetSeeds::pair` of `PAIRS` lanes at once, each step a loop over the lanes that the
/// compiler turns into vector integer arithmetic; the same operations, so the same bits.
#[inline(always)]
fn pairs_in_lanes(v: &[Sobol], lanes: Option<&[u32]>, set: usize, h: usize, out: &mut Vec<(f32, f32, f32)>) {
    use sobol_burley::parts::{owen_scramble_rev, u32_to_f32_norm};
    // Eight: one AVX2 register of u32 (sixteen lanes with AVX-512 measured 0.97× eight).
    const PAIRS: usize = 8;
    let t = tables();
    let n = lanes.map_or(v.len(), <[u32]>::len);
    let lane = |k: usize| lanes.map_or(k, |l| l[k] as usize);
    for start in (0..n).step_by(PAIRS) {
        let m = PAIRS.min(n - start);
        // A short last chunk repeats its last lane; the copies are not kept.
        let (mut idx, mut shuffle, mut s0, mut s1) = ([0u32; PAIRS], [0u32; PAIRS], [0u32; PAIRS], [0u32; PAIRS]);
        for j in 0..PAIRS {
            let l = &v[lane(start + j.min(m - 1))];
            let seeds = &l.seeds.sets[set];
            (idx[j], shuffle[j], s0[j], s1[j]) = (l.index_rev, seeds.shuffle, seeds.dims[2 * h], seeds.dims[2 * h + 1]);
        }
        let mut i = [0u32; PAIRS];
        for j in 0..PAIRS {
            i[j] = owen_scramble_rev(idx[j], shuffle[j]);
        }
        let (mut a, mut b) = ([0u32; PAIRS], [0u32; PAIRS]);
        for j in 0..PAIRS {
            let (top, next) = (&t.top[(i[j] >> 24) as usize], &t.next[(i[j] >> 16 & 255) as usize]);
            (a[j], b[j]) = (top[2 * h] ^ next[2 * h], top[2 * h + 1] ^ next[2 * h + 1]);
        }
        let (mut x, mut y) = ([0f32; PAIRS], [0f32; PAIRS]);
        for j in 0..PAIRS {
            x[j] = u32_to_f32_norm(owen_scramble_rev(a[j], s0[j]).reverse_bits());
            y[j] = u32_to_f32_norm(owen_scramble_rev(b[j], s1[j]).reverse_bits());
        }
        out.extend((0..m).map(|j| (0.0, x[j], y[j])));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Is `points` (2^m of them) a (t, m, 2)-net: does every elementary interval of area
    /// 2^(t−m) (each split of m − t = a + b into a 2^a × 2^b grid) hold exactly 2^t points?
    fn is_net(points: &[(f32, f32)], t: u32) -> bool {
        let m = points.len().trailing_zeros();
        assert_eq!(points.len(), 1 << m);
        let k = m.saturating_sub(t);
        (0..=k).all(|a| {
            let (nx, ny) = (1u32 << a, 1u32 << (k - a));
            let mut count = vec![0u32; 1 << k];
            for &(x, y) in points {
                count[((y * ny as f32) as usize) * nx as usize + (x * nx as f32) as usize] += 1;
            }
            count.iter().all(|&c| c == 1 << (m - k))
        })
    }

    /// `f` of samples `range` of pixel (`x`, `y`).
    fn sobol_points(
        seed: u64,
        x: u32,
        y: u32,
        range: std::ops::Range<u64>,
        f: impl Fn(&mut Sampler) -> (f32, f32),
    ) -> Vec<(f32, f32)> {
        range
            .map(|i| {
                let seeds = PixelSeeds::new(seed, x, y, i / SEQUENCE);
                f(&mut Sampler::Sobol(Sobol::new(&seeds, i)))
            })
            .collect()
    }

    /// Are `values` (n of them) one in each of n equal intervals of [0, 1)?
    fn is_stratified_1d(values: &[f32]) -> bool {
        let n = values.len();
        let mut seen = vec![false; n];
        values.iter().all(|&v| !std::mem::replace(&mut seen[((v * n as f32) as usize).min(n - 1)], true))
    }

    #[test]
    fn batched_numbers_are_each_lanes_own() {
        // A batch's numbers (`pixel_all`, `light_all`, `bounce_all`, eight lanes at a time)
        // against each lane drawing its own through `Sampler`, bit for bit: with and without
        // a choice (which moves the lane's stream), in the stratified sets and past them,
        // lanes in any order and counts that leave short chunks, indices on both sides of
        // the 2^16 seam; the dispatched form and the portable one.
        let index = |p: usize| [3, SEQUENCE - 1, SEQUENCE, 7 * SEQUENCE + 12_345][p % 4] + p as u64;
        let seeds: Vec<PixelSeeds> =
            (0..37).map(|p| PixelSeeds::new(5, p as u32 % 7, p as u32 / 7, index(p) / SEQUENCE)).collect();
        let states = || -> Vec<Sobol> { seeds.iter().enumerate().map(|(p, s)| Sobol::new(s, index(p))).collect() };
        let bits = |t: &[(f32, f32, f32)]| t.iter().map(|&(a, b, c)| [a, b, c].map(f32::to_bits)).collect::<Vec<_>>();
        for n in [1usize, 7, 8, 9, 37] {
            for choice in [false, true] {
                // Every other lane backwards, then all of them: lanes are places, not counts.
                let odd: Vec<u32> = (0..n as u32).rev().step_by(2).collect();
                let all: Vec<u32> = (0..n as u32).collect();
                let (mut batch, mut single) = (Lanes::Sobol(states()), Lanes::Sobol(states()));
                let mut jitter = Vec::new();
                batch.pixel_all(n, &mut jitter);
                let want: Vec<(f32, f32)> = (0..n).map(|j| single.with(j, |r| r.pixel())).collect();
                assert_eq!(jitter, want, "pixel jitter of {n} lanes");
                let mut out = Vec::new();
                for vertex in 0..STRATIFIED_SETS + 2 {
                    let lanes = if vertex % 2 == 0 { &odd } else { &all };
                    batch.light_all(lanes, vertex, choice, &mut out);
                    let want: Vec<_> =
                        lanes.iter().map(|&l| single.with(l as usize, |r| r.light(vertex, choice))).collect();
                    assert_eq!(bits(&out), bits(&want), "light at vertex {vertex}, {n} lanes, choice {choice}");
                    batch.bounce_all(lanes, vertex, choice, &mut out);
                    let want: Vec<_> =
                        lanes.iter().map(|&l| single.with(l as usize, |r| r.bounce(vertex, choice))).collect();
                    assert_eq!(bits(&out), bits(&want), "bounce at vertex {vertex}, {n} lanes, choice {choice}");
                }
                let v = states();
                for set in 0..STRATIFIED_SETS as usize {
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    stratified_pairs(&v[..n], Some(&odd), set, 1, &mut a);
                    pairs_in_lanes(&v[..n], Some(&odd), set, 1, &mut b);
                    assert_eq!(bits(&a), bits(&b), "dispatched and portable forms, set {set}");
                }
            }
        }
    }

    #[test]
    fn sobol_numbers_are_stratified_in_every_aligned_power_of_two_block() {
        // What the `STRATIFIED_SETS` sets cover: the pixel jitter and the bounces at vertices
        // below STRATIFIED_SETS − 1 (dims 0 and 1 of their sets: (0,2)-nets), the points on
        // the light at vertices below STRATIFIED_SETS (dims 2 and 3: (2,2)-nets), and the
        // pixel against the light at vertex 0 (dims 0 and 2 of one set: joint strata); and
        // the roulette numbers of vertices below ROULETTE_VERTICES (one per stratum). Blocks
        // of 2..1024 samples at aligned offsets, also across the 2^16 seam.
        const LAST: u32 = STRATIFIED_SETS - 1;
        type Use = fn(&mut Sampler) -> (f32, f32);
        let uses: [(&str, Use, u32); 7] = [
            ("pixel", |s| s.pixel(), 0),
            ("bounce 0", |s| (s.bounce(0, true).1, s.bounce(0, true).2), 0),
            ("last stratified bounce", |s| (s.bounce(LAST - 1, true).1, s.bounce(LAST - 1, true).2), 0),
            ("light 0", |s| (s.light(0, true).1, s.light(0, true).2), 2),
            ("light 1", |s| (s.light(1, true).1, s.light(1, true).2), 2),
            ("last stratified light", |s| (s.light(LAST, true).1, s.light(LAST, true).2), 2),
            ("pixel x, light 0 u", |s| (s.pixel().0, s.light(0, true).1), 2),
        ];
        let starts = |n: u64| [0, n, 7 * n, SEQUENCE - n, SEQUENCE, 3 * SEQUENCE + 5 * n];
        for (what, f, t) in uses {
            for m in 1..=10u32 {
                let n = 1u64 << m;
                for start in starts(n) {
                    let p = sobol_points(3, 17, 250, start..start + n, f);
                    assert!(is_net(&p, t), "{what}: samples {start}..{} are not a ({t},{m},2)-net", start + n);
                }
            }
        }
        for v in 0..ROULETTE_VERTICES {
            for n in (1..=10).map(|m| 1u64 << m) {
                for start in starts(n) {
                    let p = sobol_points(3, 17, 250, start..start + n, |s| (s.roulette(v), 0.0));
                    let r: Vec<f32> = p.iter().map(|q| q.0).collect();
                    assert!(is_stratified_1d(&r), "roulette at vertex {v}: samples {start}..{}", start + n);
                }
            }
        }
        // The checks reject what is not stratified: independent numbers fail them, and so do
        // the light points past the stratified sets and the roulette past ROULETTE_VERTICES.
        let mut rng = Rng::for_stream(1, 2, 3);
        let p: Vec<_> = (0..64).map(|_| rng.next_2d()).collect();
        assert!(!is_net(&p, 2));
        assert!(!is_stratified_1d(&p.iter().map(|q| q.0).collect::<Vec<_>>()));
        let p =
            sobol_points(3, 17, 250, 0..64, |s| (s.light(STRATIFIED_SETS, true).1, s.light(STRATIFIED_SETS, true).2));
        assert!(!is_net(&p, 2));
        let p = sobol_points(3, 17, 250, 0..64, |s| (s.roulette(ROULETTE_VERTICES), 0.0));
        assert!(!is_stratified_1d(&p.iter().map(|q| q.0).collect::<Vec<_>>()));
    }

    #[test]
    fn roulette_dims_are_sobol_burleys_sequence() {
        for i in (0..SEQUENCE as u32).step_by(13) {
            let s = SetSeeds::new(0x1234_5678);
            let want = sobol_burley::sample_4d(i, 0, 0x1234_5678);
            assert_eq!([0, 1, 2, 3].map(|k| s.one(i.reverse_bits(), k)), want, "index {i}");
        }
    }

    #[test]
    fn table_sobol_is_sobol_burleys_sequence() {
        for i in (0..SEQUENCE as u32).step_by(7) {
            for seed in [0, 1, 0x9e37_79b9, u32::MAX] {
                let s = SetSeeds::new(seed);
                let (a, b) = (s.pair(i.reverse_bits(), 0), s.pair(i.reverse_bits(), 1));
                assert_eq!([a.0, a.1, b.0, b.1], sobol_burley::sample_4d(i, 0, seed), "index {i}, seed {seed}");
            }
        }
    }

    #[test]
    fn sobol_points_depend_on_pixel_seed_and_index_only() {
        let at = |seed, x, y, i| {
            let seeds = PixelSeeds::new(seed, x, y, i / SEQUENCE);
            let mut s = Sampler::Sobol(Sobol::new(&seeds, i));
            let (a, b) = s.pixel();
            let l = s.light(2, true);
            let c = s.bounce(2, true);
            [a, b, l.0, l.1, l.2, s.point_light(2), c.0, c.1, c.2, s.roulette(2)]
        };
        let base = at(1, 4, 5, 77);
        assert_eq!(base, at(1, 4, 5, 77));
        for other in [at(2, 4, 5, 77), at(1, 5, 4, 77), at(1, 4, 5, 78), at(1, 4, 5, 77 + SEQUENCE)] {
            assert_ne!(base, other);
        }
        assert!(base.iter().all(|v| (0.0..1.0).contains(v)));
        // Sets are decorrelated: vertex 2's light numbers differ from vertex 3's.
        let seeds = PixelSeeds::new(1, 4, 5, 0);
        let mut s = Sampler::Sobol(Sobol::new(&seeds, 77));
        assert_ne!(s.light(2, true), s.light(3, true));
    }

    #[test]
    fn independent_draws_the_tile_stream_in_call_order() {
        let mut a = Rng::for_stream(5, 6, 7);
        let mut b = Rng::for_stream(5, 6, 7);
        let mut s = Sampler::Independent(&mut a);
        let ((p0, p1), l, c, r) = (s.pixel(), s.light(0, true), s.bounce(9, true), s.roulette(3));
        let got = [p0, p1, l.0, l.1, l.2, c.0, c.1, c.2, r];
        let want: Vec<f32> = (0..9).map(|_| b.next_f32()).collect();
        assert_eq!(got.to_vec(), want);
    }

    #[test]
    fn choices_not_made_draw_no_number() {
        // Independent: the stream goes on with the pair, and the choice reads 0.
        let mut a = Rng::for_stream(5, 6, 7);
        let mut b = Rng::for_stream(5, 6, 7);
        let mut s = Sampler::Independent(&mut a);
        let (l, c, r) = (s.light(0, false), s.bounce(9, false), s.roulette(3));
        let want: Vec<f32> = (0..5).map(|_| b.next_f32()).collect();
        assert_eq!(vec![l.1, l.2, c.1, c.2, r], want);
        assert_eq!((l.0, c.0), (0.0, 0.0));
        // Sobol: the stratified pair is the same either way; the stream's next number is the
        // one the choice would have taken.
        let seeds = PixelSeeds::new(1, 4, 5, 0);
        let (mut with, mut without) = (Sampler::Sobol(Sobol::new(&seeds, 77)), Sampler::Sobol(Sobol::new(&seeds, 77)));
        let (lw, lo) = (with.light(1, true), without.light(1, false));
        assert_eq!((lw.1, lw.2, lo.0), (lo.1, lo.2, 0.0));
        assert_eq!(without.point_light(1), lw.0);
    }
}
