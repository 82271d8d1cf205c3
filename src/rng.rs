//! Per-tile random streams: MT19937 (rand_mt) seeded from a hash of (image seed, tile, block),
//! never from the clock or the thread, so an image is bit-identical whatever the thread count.

use rand_mt::Mt;

/// SplitMix64 finaliser: a bijective mix with full avalanche.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform random source for one (tile, sample block) stream.
pub struct Rng {
    mt: Mt,
}

impl Rng {
    pub fn for_stream(image_seed: u64, tile: u32, block: u32) -> Rng {
        let a = splitmix64(image_seed);
        let b = splitmix64(a ^ ((tile as u64) << 32 | block as u64));
        let key = [a as u32, (a >> 32) as u32, b as u32, (b >> 32) as u32];
        Rng { mt: Mt::new_with_key(key) }
    }

    /// Uniform in [0, 1): the top 24 bits, so the value is exact in f32 and never 1.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.mt.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    #[inline]
    pub fn next_2d(&mut self) -> (f32, f32) {
        let a = self.next_f32();
        (a, self.next_f32())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let draw = |s: u64, t: u32, b: u32| {
            let mut r = Rng::for_stream(s, t, b);
            (0..8).map(|_| r.next_f32()).collect::<Vec<_>>()
        };
        assert_eq!(draw(7, 3, 1), draw(7, 3, 1));
        assert_ne!(draw(7, 3, 1), draw(7, 3, 2));
        assert_ne!(draw(7, 3, 1), draw(7, 4, 1));
        assert_ne!(draw(7, 3, 1), draw(8, 3, 1));
        assert!(draw(0, 0, 0).iter().all(|&x| (0.0..1.0).contains(&x)));
    }
}
