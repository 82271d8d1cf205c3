//! The film: per-pixel sums of each layer in f64 (so millions of samples add without loss),
//! and the per-pixel means the image writers take.

use crate::integrator::Layers;
use crate::Color;

/// Channels per pixel: 3 layers × RGB.
pub const CHANNELS: usize = 9;

#[derive(Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel accumulated so far.
    pub spp: u32,
    /// Samples that came back NaN or infinite and were dropped (counted as zero, and
    /// reported: never hidden).
    pub discarded: u64,
    sums: Vec<[f64; CHANNELS]>,
}

/// One tile's sums for one sample block, merged into the film afterwards.
pub struct TileSums {
    pub x0: u32,
    pub y0: u32,
    pub w: u32,
    pub h: u32,
    pub sums: Vec<[f64; CHANNELS]>,
    pub discarded: u64,
}

impl TileSums {
    pub fn new(x0: u32, y0: u32, w: u32, h: u32) -> TileSums {
        TileSums { x0, y0, w, h, sums: vec![[0.0; CHANNELS]; (w * h) as usize], discarded: 0 }
    }

    /// Adds one sample at tile-local pixel `i`; a non-finite sample is dropped and counted.
    #[inline]
    pub fn add(&mut self, i: usize, l: &Layers) {
        if !l.iter().all(|c| c.is_finite()) {
            self.discarded += 1;
            return;
        }
        let s = &mut self.sums[i];
        for (k, c) in l.iter().enumerate() {
            s[3 * k] += c.x as f64;
            s[3 * k + 1] += c.y as f64;
            s[3 * k + 2] += c.z as f64;
        }
    }
}

impl Film {
    pub fn new(width: u32, height: u32) -> Film {
        Film { width, height, spp: 0, discarded: 0, sums: vec![[0.0; CHANNELS]; (width * height) as usize] }
    }

    pub fn merge(&mut self, t: &TileSums) {
        for y in 0..t.h {
            for x in 0..t.w {
                let dst = &mut self.sums[((t.y0 + y) * self.width + t.x0 + x) as usize];
                let src = &t.sums[(y * t.w + x) as usize];
                for k in 0..CHANNELS {
                    dst[k] += src[k];
                }
            }
        }
        self.discarded += t.discarded;
    }

    /// Mean of layer `k` (see `integrator::LAYERS`) per pixel, row by row from the top.
    pub fn layer(&self, k: usize) -> Vec<Color> {
        let inv = 1.0 / self.spp.max(1) as f64;
        self.sums
            .iter()
            .map(|s| Color::new((s[3 * k] * inv) as f32, (s[3 * k + 1] * inv) as f32, (s[3 * k + 2] * inv) as f32))
            .collect()
    }

    /// The beauty image: the sum of the layers, formed in f64 before rounding.
    pub fn beauty(&self) -> Vec<Color> {
        let inv = 1.0 / self.spp.max(1) as f64;
        self.sums
            .iter()
            .map(|s| {
                let c = |i: usize| ((s[i] + s[i + 3] + s[i + 6]) * inv) as f32;
                Color::new(c(0), c(1), c(2))
            })
            .collect()
    }

    /// The raw f64 sums (for exact comparisons in tests).
    pub fn sums(&self) -> &[[f64; CHANNELS]] {
        &self.sums
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_samples_are_counted_not_added() {
        let mut t = TileSums::new(0, 0, 2, 1);
        t.add(0, &[Color::ONE, Color::ZERO, Color::ZERO]);
        t.add(0, &[Color::new(f32::NAN, 0.0, 0.0), Color::ZERO, Color::ZERO]);
        t.add(1, &[Color::ZERO, Color::splat(f32::INFINITY), Color::ZERO]);
        assert_eq!(t.discarded, 2);
        let mut film = Film::new(2, 1);
        film.merge(&t);
        film.spp = 2;
        assert_eq!(film.discarded, 2);
        assert!(film.beauty().iter().all(|c| c.is_finite()));
        assert_eq!(film.beauty()[0], Color::splat(0.5));
    }
}
