//! The film: per-pixel sums of each layer, and the per-pixel means the image writers take.
//!
//! Sums are exact fixed-point integers (i128, 40 fractional bits) rather than floats: integer
//! addition is associative, so the same samples give the same bits in any order or grouping —
//! across thread counts, and when parts of a render made on different machines are merged.
//! The resolution (2⁻⁴⁰ ≈ 9e-13 per sample) is far below what the f32 output keeps, and the
//! range (2⁸⁶ per pixel) holds 2³² samples of radiance up to 1e13.

use crate::Color;

pub mod merge;

/// Layers a film stores per sample, each RGB; what they hold and their names are given by the
/// renderer that fills it (the path tracer's emitted, direct and indirect light).
pub const LAYERS: usize = 3;
/// One sample's value in each layer.
pub type Sample = [Color; LAYERS];
/// Names of a film's layers, in storage order (the EXR channels `<name>.R` etc.).
pub type LayerNames = [String; LAYERS];
/// Channels per pixel: the layers × RGB.
pub const CHANNELS: usize = 3 * LAYERS;
/// Fractional bits of the fixed-point sums.
pub const FRAC_BITS: i32 = 40;
/// Samples with a component beyond this magnitude are dropped like NaN (a radiance of 1e13 is
/// a bug, and larger values could overflow the sums).
pub const MAX_SAMPLE: f32 = 1e13;

pub type Sums = [i128; CHANNELS];

/// 1.5·2⁵²: adding it to a float below 2⁵¹ in magnitude rounds the float to an integer, to
/// nearest even, held in the sum's low mantissa bits (`to_fixed`, `fixed_small`).
const MAGIC: f64 = 6_755_399_441_055_744.0;

#[inline]
fn to_fixed(x: f32) -> i128 {
    // Scaling by a power of two is exact in f64; only bits below 2⁻⁴⁰ are rounded away, to
    // nearest even. Below 2⁵¹ (radiance up to 2¹¹) adding and subtracting 1.5·2⁵² rounds in
    // the FPU and the hardware conversion to i64 is exact: f64::round and the f64 → i128
    // conversion are library calls that cost 5% of a render.
    let y = x as f64 * (FRAC_BITS as f64).exp2();
    if y.abs() < 2_251_799_813_685_248.0 {
        ((y + MAGIC) - MAGIC) as i64 as i128
    } else {
        y.round_ties_even() as i128
    }
}

/// Below this magnitude a sample's components are below 2⁵¹ once scaled (`fixed_small`).
const SMALL: f32 = 2048.0;

/// `to_fixed` of a sample's nine components, each of magnitude below `SMALL`: adding 1.5·2⁵²
/// rounds y to an integer in the low bits of the sum's mantissa, so the difference of the two
/// bit patterns is that integer, with no conversion instruction: one loop of f64 and i64
/// arithmetic that the compiler vectorises (the same bits as `to_fixed`, tested).
#[inline(always)]
fn fixed_small(l: &Sample) -> [i64; CHANNELS] {
    let scale = (FRAC_BITS as f64).exp2();
    let x: [f32; CHANNELS] = std::array::from_fn(|k| l[k / 3][k % 3]);
    std::array::from_fn(|k| ((x[k] as f64 * scale + MAGIC).to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64))
}

/// `x` as a fixed-point number of `FRAC_BITS` fractional bits, rounded to nearest even, and
/// saturated beyond i128's range (an absurd radiance, squared).
fn f64_to_fixed(x: f64) -> i128 {
    (x * (FRAC_BITS as f64).exp2()).round_ties_even() as i128
}

#[inline]
pub fn from_fixed(s: i128) -> f64 {
    s as f64 * (-FRAC_BITS as f64).exp2()
}

/// A pixel rectangle `x0..x1` × `y0..y1` of the image (a crop window), rows from the top.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Window {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Window {
    pub fn full(width: u32, height: u32) -> Window {
        Window { x0: 0, y0: 0, x1: width, y1: height }
    }
    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }
    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }
    pub fn area(&self) -> u64 {
        self.width() as u64 * self.height() as u64
    }
    /// Whether pixel (x, y) is inside.
    pub fn holds(&self, x: u32, y: u32) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }
    pub fn overlaps(&self, o: &Window) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    /// The pixels in both (0×0 at the corner when they do not overlap).
    pub fn intersect(&self, o: &Window) -> Window {
        let (x0, y0) = (self.x0.max(o.x0), self.y0.max(o.y0));
        Window { x0, y0, x1: self.x1.min(o.x1).max(x0), y1: self.y1.min(o.y1).max(y0) }
    }
    /// The smallest window holding both.
    pub fn union(&self, o: &Window) -> Window {
        Window { x0: self.x0.min(o.x0), y0: self.y0.min(o.y0), x1: self.x1.max(o.x1), y1: self.y1.max(o.y1) }
    }
}

impl std::fmt::Display for Window {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

/// Pilot moments a pixel of an adaptive render keeps (`Film::moments`).
pub const MOMENTS: usize = 9;
/// A pixel's pilot moments, fixed-point like the sums: parts of a pilot split across machines
/// add them exactly, so every machine makes the allocation one render makes.
pub type Moments = [i128; MOMENTS];

/// The film of an image `width` × `height`, holding the pixels of `window` (all of them unless
/// the render is cropped).
#[derive(Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub window: Window,
    /// Samples per pixel accumulated so far.
    pub spp: u32,
    /// Samples that came back NaN, infinite or absurdly large and were dropped (counted as
    /// zero, and reported: never hidden).
    pub discarded: u64,
    names: LayerNames,
    sums: Vec<Sums>,
    /// Samples per pixel where pixels differ (adaptive sampling); `None`: `spp` each.
    counts: Option<Vec<u32>>,
    /// The sum of `counts`.
    counted: u64,
    /// An adaptive render's pilot so far: per pixel, the sums of its group means and of their
    /// squares (R, G, B, R², G², B²), then the sums of the group means of the pilot's first
    /// half alone (R, G, B: the two halves' means show how much the groups' spread overstates
    /// the error of a stratified mean, `render::adaptive::prediction_errors`), each rounded to
    /// fixed point, so the sums are exact; from them its error and the allocation follow;
    /// empty for other renders. Kept in the film so that a checkpoint resumes, and a split
    /// pilot merges to, the same allocation.
    pub moments: Vec<Moments>,
    /// A whole adaptive render's relative MSE as its own samples predict it
    /// (`render::adaptive::predicted_relmse`; 1.01–1.22× the measured error on Mitsuba's box,
    /// docs/performance.md).
    pub estimated_relmse: Option<f64>,
}

/// One tile's sums for one sample block, merged into the film afterwards.
pub struct TileSums {
    pub x0: u32,
    pub y0: u32,
    pub w: u32,
    pub h: u32,
    pub sums: Vec<Sums>,
    pub discarded: u64,
    /// Per pixel, the means of the beauty over groups of consecutive samples: their sum and
    /// sum of squares per channel, and the sum over the pilot's first half (as `Film::moments`),
    /// kept only by `with_moments` (an adaptive render's pilot estimates its error); `group`
    /// is the group being summed (R, G, B) in f64.
    pub moments: Vec<Moments>,
    pub group: Vec<[f64; 3]>,
    /// Per pixel, the samples added (dropped ones too), kept only by `with_counts`: a pass of
    /// an adaptive render, whose pixels take different numbers of samples.
    pub counts: Vec<u32>,
}

impl TileSums {
    pub fn new(x0: u32, y0: u32, w: u32, h: u32) -> TileSums {
        let sums = vec![[0; CHANNELS]; (w * h) as usize];
        TileSums { x0, y0, w, h, sums, discarded: 0, moments: Vec::new(), group: Vec::new(), counts: Vec::new() }
    }

    /// Also counts each pixel's samples (see `counts`).
    pub fn with_counts(mut self) -> TileSums {
        self.counts = vec![0; (self.w * self.h) as usize];
        self
    }

    /// Adds the sums of another block of the same tile (exact: in any order, the same bits).
    pub fn absorb(&mut self, o: &TileSums) {
        assert_eq!((self.x0, self.y0, self.w, self.h), (o.x0, o.y0, o.w, o.h), "absorb needs the same tile");
        for (d, s) in self.sums.iter_mut().zip(&o.sums) {
            for k in 0..CHANNELS {
                d[k] += s[k];
            }
        }
        for (d, s) in self.counts.iter_mut().zip(&o.counts) {
            *d += s;
        }
        self.discarded += o.discarded;
    }

    /// Also keeps each pixel's moments (see `moments`).
    pub fn with_moments(mut self) -> TileSums {
        self.moments = vec![[0; MOMENTS]; (self.w * self.h) as usize];
        self.group = vec![[0.0; 3]; (self.w * self.h) as usize];
        self
    }

    /// Closes pixel `i`'s group of `n` samples (see `moments`), one of the pilot's first half
    /// if `first_half`.
    pub fn end_group(&mut self, i: usize, n: u32, first_half: bool) {
        if let (Some(m), Some(g)) = (self.moments.get_mut(i), self.group.get_mut(i)) {
            for c in 0..3 {
                let mean = g[c] / n as f64;
                let fixed = f64_to_fixed(mean);
                m[c] = m[c].saturating_add(fixed);
                m[3 + c] = m[3 + c].saturating_add(f64_to_fixed(mean * mean));
                if first_half {
                    m[6 + c] = m[6 + c].saturating_add(fixed);
                }
                g[c] = 0.0;
            }
        }
    }

    /// Adds one sample at tile-local pixel `i`; a non-finite or absurd sample is dropped and
    /// counted.
    #[inline]
    pub fn add(&mut self, i: usize, l: &Sample) {
        if let Some(c) = self.counts.get_mut(i) {
            *c += 1;
        }
        // One ordered compare a layer: false for NaN and for ±Inf as for anything above the bound.
        let bound = Color::splat(MAX_SAMPLE);
        if !l.iter().fold(glam::BVec3A::splat(true), |ok, c| ok & c.abs().cmple(bound)).all() {
            self.discarded += 1;
            return;
        }
        let s = &mut self.sums[i];
        // Every sample of a lit scene lies below 2¹¹: all nine convert at once there.
        let small = Color::splat(SMALL);
        if l.iter().all(|c| c.abs().cmplt(small).all()) {
            let f = fixed_small(l);
            for k in 0..CHANNELS {
                s[k] += f[k] as i128;
            }
        } else {
            for (k, c) in l.iter().enumerate() {
                s[3 * k] += to_fixed(c.x);
                s[3 * k + 1] += to_fixed(c.y);
                s[3 * k + 2] += to_fixed(c.z);
            }
        }
        if let Some(g) = self.group.get_mut(i) {
            let b = l.iter().fold(Color::ZERO, |a, c| a + *c);
            for c in 0..3 {
                g[c] += b[c] as f64;
            }
        }
    }
}

impl Film {
    pub fn new(width: u32, height: u32, names: [&str; LAYERS]) -> Film {
        Film::cropped(width, height, Window::full(width, height), names)
    }

    /// A film that holds only `window` of the image (which must lie inside it).
    pub fn cropped(width: u32, height: u32, window: Window, names: [&str; LAYERS]) -> Film {
        let n = window.area() as usize;
        let names = names.map(str::to_string);
        Film {
            width,
            height,
            window,
            spp: 0,
            discarded: 0,
            names,
            sums: vec![[0; CHANNELS]; n],
            counts: None,
            counted: 0,
            moments: Vec::new(),
            estimated_relmse: None,
        }
    }

    /// A film from exact sums read back (a part of a split render).
    pub fn from_sums(
        width: u32,
        height: u32,
        window: Window,
        spp: u32,
        discarded: u64,
        names: LayerNames,
        sums: Vec<Sums>,
    ) -> Option<Film> {
        let inside = window.x0 < window.x1 && window.y0 < window.y1 && window.x1 <= width && window.y1 <= height;
        (inside && sums.len() as u64 == window.area()).then_some(Film {
            width,
            height,
            window,
            spp,
            discarded,
            names,
            sums,
            counts: None,
            counted: 0,
            moments: Vec::new(),
            estimated_relmse: None,
        })
    }

    /// The names of the layers, in storage order.
    pub fn layer_names(&self) -> &LayerNames {
        &self.names
    }

    /// Adds a tile's sums; pixels of the tile outside the window are dropped (a cropped render
    /// traces whole tiles so that every pixel keeps its random numbers).
    /// A tile that counted its samples (`TileSums::with_counts`) adds them to its pixels' counts
    /// (every pixel had `spp` before the first), and `spp` becomes their mean, rounded down.
    pub fn merge(&mut self, t: &TileSums) {
        let w = self.window;
        if !t.counts.is_empty() && self.counts.is_none() {
            self.counts = Some(vec![self.spp; self.sums.len()]);
            self.counted = self.spp as u64 * self.sums.len() as u64;
        }
        for y in t.y0.max(w.y0)..(t.y0 + t.h).min(w.y1) {
            for x in t.x0.max(w.x0)..(t.x0 + t.w).min(w.x1) {
                let (d, s) = (((y - w.y0) * w.width() + x - w.x0) as usize, ((y - t.y0) * t.w + x - t.x0) as usize);
                let (dst, src) = (&mut self.sums[d], &t.sums[s]);
                for k in 0..CHANNELS {
                    dst[k] += src[k];
                }
                if let (Some(c), Some(&n)) = (self.counts.as_mut(), t.counts.get(s)) {
                    c[d] += n;
                    self.counted += n as u64;
                }
            }
        }
        if self.counts.is_some() {
            self.spp = (self.counted / self.sums.len() as u64) as u32;
        }
        self.discarded += t.discarded;
    }

    /// Gives each pixel of the window its own sample count (a checkpoint of an adaptive render
    /// read back); `spp` becomes their mean, rounded down. False if there is not one a pixel.
    pub fn set_counts(&mut self, counts: Vec<u32>) -> bool {
        if counts.len() != self.sums.len() {
            return false;
        }
        self.counted = counts.iter().map(|&c| c as u64).sum();
        self.spp = (self.counted / counts.len().max(1) as u64) as u32;
        self.counts = Some(counts);
        true
    }

    /// Samples per pixel of the window, where they differ from pixel to pixel (an adaptive
    /// render); `None` when every pixel has `spp`.
    pub fn counts(&self) -> Option<&[u32]> {
        self.counts.as_deref()
    }

    /// Each pixel's count: its own, or `spp`.
    fn counts_or_spp(&self) -> Vec<u32> {
        self.counts.clone().unwrap_or_else(|| vec![self.spp; self.sums.len()])
    }

    /// Adds another film of the same image and window (another range of samples): sums,
    /// counts where either film's pixels have their own (parts of an adaptive render), and
    /// pilot moments (exact, like the sums).
    pub fn add_film(&mut self, other: &Film) {
        assert_eq!(self.window, other.window, "add_film needs films of the same window");
        assert_eq!(self.names, other.names, "add_film needs films of the same layers");
        for (d, s) in self.sums.iter_mut().zip(&other.sums) {
            for k in 0..CHANNELS {
                d[k] += s[k];
            }
        }
        if self.counts.is_some() || other.counts.is_some() {
            let counts = self.counts_or_spp().iter().zip(other.counts_or_spp()).map(|(a, b)| a + b).collect();
            self.set_counts(counts);
        } else {
            self.spp += other.spp;
        }
        if self.moments.is_empty() {
            self.moments = other.moments.clone();
        } else if !other.moments.is_empty() {
            for (d, s) in self.moments.iter_mut().zip(&other.moments) {
                for k in 0..MOMENTS {
                    d[k] = d[k].saturating_add(s[k]);
                }
            }
        }
        self.discarded += other.discarded;
    }

    /// Copies the pixels of `part` (a window inside this film's, with the same samples) into
    /// place, their counts and moments too; what was there is replaced.
    pub fn paste(&mut self, part: &Film) {
        let (w, p) = (self.window, part.window);
        assert!(p.x0 >= w.x0 && p.y0 >= w.y0 && p.x1 <= w.x1 && p.y1 <= w.y1, "paste: {p} is not inside {w}");
        assert_eq!(self.names, part.names, "paste needs films of the same layers");
        let mut counts = (self.counts.is_some() || part.counts.is_some()).then(|| self.counts_or_spp());
        let theirs = part.counts_or_spp();
        if !part.moments.is_empty() && self.moments.is_empty() {
            self.moments = vec![[0; MOMENTS]; self.sums.len()];
        }
        for y in p.y0..p.y1 {
            let src = ((y - p.y0) * p.width()) as usize..((y - p.y0 + 1) * p.width()) as usize;
            let dst = ((y - w.y0) * w.width() + p.x0 - w.x0) as usize;
            let dst = dst..dst + p.width() as usize;
            self.sums[dst.clone()].copy_from_slice(&part.sums[src.clone()]);
            if let Some(c) = counts.as_mut() {
                c[dst.clone()].copy_from_slice(&theirs[src.clone()]);
            }
            if !part.moments.is_empty() {
                self.moments[dst].copy_from_slice(&part.moments[src]);
            }
        }
        if let Some(c) = counts {
            self.set_counts(c);
        }
        self.discarded += part.discarded;
    }

    /// A hash of the pilot moments (FNV-1a over their words): the parts allocated from one
    /// pilot carry it, so parts allocated from different pilots are not merged.
    pub fn moments_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for m in &self.moments {
            for b in m.iter().flat_map(|x| x.to_le_bytes()) {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
        h
    }

    /// Mean of layer `k` (named `layer_names()[k]`) per pixel of the window, row by row from the top.
    pub fn layer(&self, k: usize) -> Vec<Color> {
        (0..self.sums.len()).map(|i| self.layer_at(k, i)).collect()
    }

    /// The beauty image: the sum of the layers, formed exactly before rounding.
    pub fn beauty(&self) -> Vec<Color> {
        (0..self.sums.len()).map(|i| self.beauty_at(i)).collect()
    }

    /// Pixel `i` (of the window, row by row) of `layer(k)`, without the rest of the image.
    pub fn layer_at(&self, k: usize, i: usize) -> Color {
        Color::new(self.layer_channel(k, i, 0), self.layer_channel(k, i, 1), self.layer_channel(k, i, 2))
    }

    /// Pixel `i` of `beauty()`, without the rest of the image.
    pub fn beauty_at(&self, i: usize) -> Color {
        Color::new(self.beauty_channel(i, 0), self.beauty_channel(i, 1), self.beauty_channel(i, 2))
    }

    /// Channel `c` (R, G, B) of `layer_at(k, i)` alone: a 128-bit sum's conversion to a float
    /// is most of the cost, so a writer asking for one channel pays for one.
    pub fn layer_channel(&self, k: usize, i: usize, c: usize) -> f32 {
        (from_fixed(self.sums[i][3 * k + c]) * self.inverse_count(i)) as f32
    }

    /// Channel `c` of `beauty_at(i)` alone.
    pub fn beauty_channel(&self, i: usize, c: usize) -> f32 {
        let s = &self.sums[i];
        (from_fixed(s[c] + s[c + 3] + s[c + 6]) * self.inverse_count(i)) as f32
    }

    /// One over pixel `i`'s count.
    fn inverse_count(&self, i: usize) -> f64 {
        1.0 / self.counts.as_ref().map_or(self.spp, |c| c[i]).max(1) as f64
    }

    /// The exact sums (for comparisons in tests and for writing parts).
    pub fn sums(&self) -> &[Sums] {
        &self.sums
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAMES: [&str; LAYERS] = ["a", "b", "c"];

    #[test]
    fn samples_not_finite_or_past_the_bound_are_discarded_whole() {
        // A NaN, an infinity or a value past MAX_SAMPLE in any channel of any layer drops the
        // whole sample (counted); the bound itself and its negative are kept.
        let mut t = TileSums::new(0, 0, 1, 1);
        let good = [Color::new(1.0, 2.0, 3.0), Color::splat(MAX_SAMPLE), Color::splat(-MAX_SAMPLE)];
        t.add(0, &good);
        for bad in [f32::NAN, f32::INFINITY, -f32::INFINITY, MAX_SAMPLE * 1.001, -MAX_SAMPLE * 1.001] {
            for layer in 0..LAYERS {
                for c in 0..3 {
                    let mut s = good;
                    s[layer][c] = bad;
                    t.add(0, &s);
                }
            }
        }
        assert_eq!(t.discarded, 5 * LAYERS as u64 * 3);
        let want: Vec<i128> = good.iter().flat_map(|c| c.to_array()).map(to_fixed).collect();
        assert_eq!(t.sums[0].to_vec(), want, "only the good sample is summed");
    }

    #[test]
    fn non_finite_samples_are_counted_not_added() {
        let mut t = TileSums::new(0, 0, 2, 1);
        t.add(0, &[Color::ONE, Color::ZERO, Color::ZERO]);
        t.add(0, &[Color::new(f32::NAN, 0.0, 0.0), Color::ZERO, Color::ZERO]);
        t.add(1, &[Color::ZERO, Color::splat(f32::INFINITY), Color::ZERO]);
        t.add(1, &[Color::ZERO, Color::splat(1e30), Color::ZERO]);
        assert_eq!(t.discarded, 3);
        let mut film = Film::new(2, 1, NAMES);
        film.merge(&t);
        film.spp = 2;
        assert_eq!(film.discarded, 3);
        assert!(film.beauty().iter().all(|c| c.is_finite()));
        assert_eq!(film.beauty()[0], Color::splat(0.5));
    }

    #[test]
    fn nine_at_once_conversion_equals_one_by_one() {
        let unit = (-FRAC_BITS as f64).exp2() as f32;
        let mut xs = vec![0.0f32, -0.0, 1.0, -1.0, 0.1, -0.1, 3.3e-7, 1e-13, 1e-40, 2047.9, -2047.99, unit];
        // Ties between fixed-point neighbours, both signs, and a spread of magnitudes.
        xs.extend([2.5, 3.5, -2.5, -3.5, 1e6 + 0.5].map(|k| k * unit));
        let mut r = crate::rng::Rng::for_stream(7, 0, 0);
        xs.extend((0..3000).map(|i| (r.next_f32() - 0.5) * [1e-9, 1e-3, 1.0, 40.0, 2047.0][i % 5]));
        for chunk in xs.chunks(CHANNELS) {
            let x: [f32; CHANNELS] = std::array::from_fn(|k| chunk[k % chunk.len()]);
            let l: Sample = std::array::from_fn(|k| Color::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]));
            let got = fixed_small(&l).map(i128::from);
            assert_eq!(got, x.map(to_fixed), "{x:?}");
        }
        // A sample with a component past `SMALL` takes the one-by-one path: still exact.
        let mut t = TileSums::new(0, 0, 1, 1);
        let big = [Color::new(1.0, 4096.5, 0.25), Color::ZERO, Color::splat(-3.0)];
        t.add(0, &big);
        assert_eq!(t.sums[0].to_vec(), big.iter().flat_map(|c| c.to_array()).map(to_fixed).collect::<Vec<_>>());
    }

    #[test]
    fn fixed_point_rounds_to_nearest_even_on_both_paths() {
        let unit = (-FRAC_BITS as f64).exp2();
        for x in [0.0f32, 1.0, -1.0, 0.1, -0.1, 3.3e-7, 1e-13, 2047.9, 2048.0, 1e6, -1e12, 1e13] {
            let want = (x as f64 / unit).round_ties_even() as i128;
            assert_eq!(to_fixed(x), want, "{x}");
        }
        // Ties: 2.5 and 3.5 units go to the even neighbour.
        assert_eq!(to_fixed((2.5 * unit) as f32), 2);
        assert_eq!(to_fixed((3.5 * unit) as f32), 4);
    }

    #[test]
    fn sums_are_exact_in_any_order() {
        // Float sums depend on the grouping; the fixed-point film does not.
        let vals = [1e-3f32, 7.25, 1e6, 3.3e-7, 0.1, 12345.678];
        let add_all = |order: &[usize]| {
            let mut t = TileSums::new(0, 0, 1, 1);
            for &i in order {
                t.add(0, &[Color::splat(vals[i]), Color::ZERO, Color::ZERO]);
            }
            t.sums[0]
        };
        assert_eq!(add_all(&[0, 1, 2, 3, 4, 5]), add_all(&[5, 3, 1, 4, 0, 2]));
        let mut f = Film::new(1, 1, NAMES);
        let mut t = TileSums::new(0, 0, 1, 1);
        t.add(0, &[Color::splat(0.1), Color::ZERO, Color::ZERO]);
        f.merge(&t);
        f.spp = 1;
        assert!((f.layer(0)[0].x - 0.1).abs() < 1e-9);
    }
}
