//! Adaptive sampling: where a render's samples go. A pilot of a quarter of the budget goes to
//! every pixel alike; the rest goes where it lowers the image's relative error most.
//!
//! The error a user compares renders by, and `radiant compare` reports, is the relative MSE:
//! the mean over pixels of Σ_c (x_c − r_c)² / (r_c² + ε), ε = 0.01. If pixel i's mean of its
//! pilot has the squared relative error e_i, its share after n_i samples is about
//! e_i · pilot / n_i, and for a fixed total the sum is least at n_i ∝ √e_i (a Lagrange
//! multiplier), with every pixel keeping at least its pilot. e is estimated from the spread of
//! the means of groups of 4 consecutive samples (a Sobol group is stratified, so this is the
//! stratified estimator's own error, not the per-sample variance; on Mitsuba's box both gave
//! the same image error), and √e is averaged over each pixel's 3×3 neighbourhood, its own
//! weighing `OWN_WEIGHT` times a neighbour's: a pixel's pilot of 16 samples is too noisy to
//! trust alone, and its count then depends only a third on its own samples, which keeps the
//! bias of choosing the count from the samples being averaged small (tests/adaptive.rs checks
//! the image's mean with a z-test).

use super::{RenderOptions, BLOCK};
use crate::film::{from_fixed, Film, Moments, Window};
use crate::sampler::SamplerKind;

/// The ε of the relative error: dark pixels count as if their value were at least 0.1.
pub const EPSILON: f64 = 0.01;

/// No pixel gets more than this many times the mean count.
pub const CAP: u32 = 8;

/// How much a pixel's own √e weighs in its 3×3 average, against 1 for each neighbour. Measured
/// against 1 (docs/performance.md, "A pixel's own error in its count"): 1.6–3.5% lower
/// relMSE at equal samples on four scenes at 64–256 spp; 8 and 16 gained less, and the
/// pixel's own √e alone (no neighbours) lost 5–10%.
pub const OWN_WEIGHT: f64 = 4.0;

/// The pilot's samples per pixel for a budget of `spp`: the whole number of blocks of `block`
/// nearest a quarter, at least one block (so `spp` ≤ `block` is a uniform render). Nearest,
/// not fewer: the share then stays between a sixth and a third, where flooring let it fall to
/// an eighth (at a mean of 256, a third gave 0.996 the relMSE of a quarter and an eighth
/// 1.026; at a mean of 112, two blocks gave 0.95–0.97 that of one), and a longer pilot sets a
/// target's mean from more samples (Mitsuba's box at 2e-3 took 90–93 spp, where a 16-sample
/// pilot of a mean near 100 took up to 107; docs/performance.md, "Tight targets").
pub fn pilot_spp(spp: u32, block: u32) -> u32 {
    ((spp / 2 + block) / (2 * block)).max(1).saturating_mul(block).min(spp)
}

/// The passes a time-limited adaptive render's samples past the pilot come in
/// (`pass_count`), so that the limit ends it between runs of tiles of a pass and not with
/// some tiles at their counts and the rest at the pilot. Without a limit, one pass.
pub const PASSES: u32 = 8;

/// The mean samples per pixel a render whose first `block` samples took `spent` of `limit`
/// seconds can afford: whole blocks at that speed, a quarter more (a first block runs slower
/// than the rest, and a limit that cuts the last pass leaves the counts' shape, while time
/// left over is lost), at least one block, at most 2^20 samples.
pub fn spp_for_time(block: u32, spent: f64, limit: f64) -> u32 {
    let blocks = (1.25 * limit / spent).floor();
    (blocks.clamp(1.0, (1u32 << 20) as f64 / block as f64) as u32) * block
}

/// The passes of `opts`'s samples past the pilot: `PASSES` with a time limit, else one.
pub fn passes(opts: &RenderOptions) -> u32 {
    if opts.time_limit.is_some() {
        PASSES
    } else {
        1
    }
}

/// Pixel count after pass `p` (0 ..= `passes`) of a pixel allocated `need` samples after a
/// pilot of `pilot`: the pilot, then an equal share of the rest each pass, so the counts at any
/// pass keep the allocation's shape (n ∝ √e holds for any budget).
pub fn pass_count(pilot: u32, need: u32, p: u32, passes: u32) -> u32 {
    let extra = need.saturating_sub(pilot) as u64;
    pilot.min(need) + (extra * p.min(passes) as u64 / passes.max(1) as u64) as u32
}

/// Samples per group whose means estimate a pixel's error: a group of consecutive Sobol
/// samples is stratified, so the spread of its means is the stratified estimator's own error,
/// which can fall faster than the per-sample variance over the count.
pub const GROUP: u32 = 4;

/// A pixel's relative error e (see the module; the squared error of its pilot's mean,
/// weighted as the relMSE weights it) from `groups` group means per channel: their sums and
/// sums of squares.
pub fn relative_error(sum: [f64; 3], squares: [f64; 3], groups: u32) -> f64 {
    if groups < 2 {
        return 0.0;
    }
    let n = groups as f64;
    (0..3)
        .map(|c| {
            let mean = sum[c] / n;
            error_of_mean(sum[c], squares[c], n) / (mean * mean + EPSILON)
        })
        .sum()
}

/// The variance of the mean of `n` (≥ 2) group means from their sum and sum of squares.
fn error_of_mean(sum: f64, squares: f64, n: f64) -> f64 {
    ((squares - sum * (sum / n)) / (n - 1.0)).max(0.0) / n
}

/// Each pixel's `relative_error` from an image's pilot `moments` of `groups` group means:
/// what the allocation sets the counts by.
pub fn pilot_errors(moments: &[Moments], groups: u32) -> Vec<f64> {
    moments
        .iter()
        .map(|m| {
            let f = |k: usize| from_fixed(m[k]);
            relative_error([f(0), f(1), f(2)], [f(3), f(4), f(5)], groups)
        })
        .collect()
}

/// Samples per pixel of a `width` × `height` image (rows from the top) whose pixels have
/// relative variances `v` after a pilot of `pilot` samples each, for a mean of `spp` a pixel:
/// every count is at least `pilot` and at most `cap`, and they add up to `spp` × pixels
/// exactly (unless every pixel is at `cap`), in proportion to √v averaged over 3×3 pixels
/// with a pixel's own weighing `own` (`OWN_WEIGHT` for a render's counts, 0 for the counts a
/// prediction stands in for them: `PredictionAllocation`). Deterministic: the same `v`, the
/// same counts.
pub fn allocate(width: u32, height: u32, v: &[f64], pilot: u32, spp: u32, cap: u32, own: f64) -> Vec<u32> {
    let (w, h) = (width as usize, height as usize);
    assert_eq!(v.len(), w * h, "one variance per pixel");
    let cap = cap.max(spp);
    let budget = spp as u64 * v.len() as u64;
    let smooth = smooth_roots(w, h, v, own);
    let want =
        |lambda: f64| -> Vec<f64> { smooth.iter().map(|r| (lambda * r).clamp(pilot as f64, cap as f64)).collect() };
    // The sum of `want(λ)` without building it: the bisection asks for it 100 times.
    let total = |lambda: f64| smooth.iter().map(|r| (lambda * r).clamp(pilot as f64, cap as f64)).sum::<f64>();
    let goal = budget as f64;
    let counts_f = if smooth.iter().all(|&r| r == 0.0) || pilot >= spp {
        vec![spp as f64; v.len()]
    } else {
        want(largest_fitting(total, goal))
    };
    // Whole samples: the floors, then the rest one at a time to the largest remainders (ties
    // to the first pixel); what is still left (every noisy pixel at the cap) goes to the
    // others evenly.
    let mut counts: Vec<u32> = counts_f.iter().map(|&c| c.floor() as u32).collect();
    let used: u64 = counts.iter().map(|&c| c as u64).sum();
    let mut left = budget.saturating_sub(used);
    let by_remainder = |&a: &usize, &b: &usize| {
        let (fa, fb) = (counts_f[a] - counts_f[a].floor(), counts_f[b] - counts_f[b].floor());
        fb.total_cmp(&fa).then(a.cmp(&b))
    };
    // Fewer samples left than pixels below the cap (the usual case: the floors' remainders
    // add up to less than one a pixel): one each to the first `left` of those in remainder
    // order, which a partial selection finds without sorting the whole image.
    let mut open: Vec<usize> = (0..counts.len()).filter(|&i| counts[i] < cap).collect();
    if (left as usize) < open.len() {
        if let Some(last) = (left as usize).checked_sub(1) {
            open.select_nth_unstable_by(last, by_remainder);
            open[..=last].iter().for_each(|&i| counts[i] += 1);
        }
        return counts;
    }
    let mut order: Vec<usize> = (0..counts.len()).collect();
    order.sort_by(by_remainder);
    while left > 0 {
        let open = order.iter().filter(|&&i| counts[i] < cap).count() as u64;
        if open == 0 {
            break;
        }
        let each = (left / open).max(1);
        for &i in &order {
            if left == 0 {
                break;
            }
            let add = each.min(left).min((cap - counts[i]) as u64);
            counts[i] += add as u32;
            left -= add;
        }
    }
    counts
}

/// The largest multiplier λ whose counts `total(λ)` (a sum that grows with λ) fit `goal`:
/// bisection, from [0, 1] widened until it holds the goal.
fn largest_fitting(total: impl Fn(f64) -> f64, goal: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while total(hi) < goal && hi < 1e30 {
        hi *= 2.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        // Once no float lies between them, the rest of the 100 halvings change nothing, but
        // for a midpoint that rounds up onto `hi` where `hi` itself fits (then `lo` = `hi`).
        if mid <= lo || mid >= hi {
            if mid >= hi && total(mid) <= goal {
                lo = mid;
            }
            break;
        }
        if total(mid) <= goal {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// √v averaged over each pixel's 3×3 neighbourhood (clipped at the image's edges), the
/// pixel's own weighing `own` and each neighbour 1 (a pixel alone in its image weighs 1): the
/// counts of `allocate` are in proportion to it, between the pilot and the cap.
fn smooth_roots(w: usize, h: usize, v: &[f64], own: f64) -> Vec<f64> {
    let root: Vec<f64> = v.iter().map(|x| if x.is_finite() { x.max(0.0).sqrt() } else { 0.0 }).collect();
    let own = if w * h == 1 { 1.0 } else { own };
    let mut smooth = vec![0.0f64; v.len()];
    for y in 0..h {
        for x in 0..w {
            let (mut s, mut k) = (0.0, 0.0);
            for yy in y.saturating_sub(1)..(y + 2).min(h) {
                for xx in x.saturating_sub(1)..(x + 2).min(w) {
                    let weight = if (xx, yy) == (x, y) { own } else { 1.0 };
                    s += weight * root[yy * w + xx];
                    k += weight;
                }
            }
            smooth[y * w + x] = s / k;
        }
    }
    smooth
}

/// The most mean samples per pixel a render with a target error chooses (as `spp_for_time`).
pub const MOST_SPP: u32 = 1 << 20;

/// Each pixel's error as `relative_error` gives it (the squared relative error of its mean of
/// `groups` group means), from a `width` × `height` image's pilot `moments`, but relative to
/// its neighbours' means (3×3, itself left out) rather than its own, and, where the moments
/// hold the first half of these groups (`halves`), scaled by `stratification`. For predicting
/// the image's error, not for the allocation: a pixel's own mean rises with its own outliers,
/// which hides them from its error. On `cornell_glossy_point.toml` (128×128, 16 spp) the
/// own-mean errors added up to 0.68 of the image's relMSE and these, unscaled, to 1.15
/// (docs/performance.md).
///
/// The spreads that set the scale weigh each pixel as the predicted error will: by one over
/// its count in `counts` (`predicted_relmse` divides by them), or alike without counts. Pixels
/// differ in how much stratification gains them (a soft shadow's light sample more than a deep
/// bounce), and counts ∝ √e give the quiet ones, which gain less, more of the image's error
/// than a uniform render does: scaled alike, the 64×64 built-in box at a target of 3e-5 reached
/// 0.93–1.04 of it (8 seeds), weighed by its counts 0.86–0.98 (docs/performance.md).
pub fn prediction_errors(
    width: u32,
    height: u32,
    moments: &[Moments],
    groups: u32,
    halves: bool,
    counts: Option<&[u32]>,
) -> Vec<f64> {
    let weights = counts.map(count_weights);
    PredictionErrors::new(width, height, moments, groups, halves).scaled(weights.as_deref())
}

/// One over each pixel's count: how a prediction at those counts weighs the pixels.
fn count_weights(counts: &[u32]) -> Vec<f64> {
    counts.iter().map(|&n| 1.0 / n.max(1) as f64).collect()
}

/// `prediction_errors` in two steps: the pilot's errors before the scale, with the halves'
/// spreads that set it, then the scale for given weights. A target's rounds weigh the pixels
/// anew each time, and reading the moments is most of the work (0.3 s at 1024×1024).
pub struct PredictionErrors {
    unscaled: Vec<f64>,
    /// Each pixel's halves' spread summed over its channels, and the sum of their squares;
    /// empty where the errors are not scaled.
    halves: Vec<[f64; 2]>,
    groups: u32,
}

impl PredictionErrors {
    pub fn new(width: u32, height: u32, moments: &[Moments], groups: u32, halves: bool) -> PredictionErrors {
        let (w, h) = (width as usize, height as usize);
        assert_eq!(moments.len(), w * h, "moments for every pixel");
        if groups < 2 {
            return PredictionErrors { unscaled: vec![0.0; w * h], halves: Vec::new(), groups };
        }
        let n = groups as f64;
        // A pilot from a radiant before the halves' sums has none (all zero, as otherwise only
        // a black image's are).
        let halves = halves && groups.is_multiple_of(2) && moments.iter().any(|m| m[6..].iter().any(|&x| x != 0));
        // Each pixel's means converted once: every pixel reads its 8 neighbours', and an
        // i128 to f64 conversion is most of the work (the same values, summed as before).
        let means: Vec<[f64; 3]> = moments.iter().map(|m| std::array::from_fn(|c| from_fixed(m[c]) / n)).collect();
        let mean = |i: usize, c: usize| means[i][c];
        let mut unscaled = vec![0.0; w * h];
        let mut spreads = if halves { vec![[0.0; 2]; w * h] } else { Vec::new() };
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let mut near = [0.0f64; 3];
                let mut k = 0.0;
                for yy in y.saturating_sub(1)..(y + 2).min(h) {
                    for xx in x.saturating_sub(1)..(x + 2).min(w) {
                        if (xx, yy) != (x, y) {
                            (0..3).for_each(|c| near[c] += mean(yy * w + xx, c));
                            k += 1.0;
                        }
                    }
                }
                for c in 0..3 {
                    let (s1, s2) = (from_fixed(moments[i][c]), from_fixed(moments[i][c + 3]));
                    // A pixel alone in its image (1×1) has only its own mean.
                    let r = if k > 0.0 { near[c] / k } else { mean(i, c) };
                    unscaled[i] += error_of_mean(s1, s2, n) / (r * r + EPSILON);
                    if halves {
                        // The two halves' means, as two groups of groups / 2.
                        let a = from_fixed(moments[i][c + 6]) / (n / 2.0);
                        let b = (s1 - from_fixed(moments[i][c + 6])) / (n / 2.0);
                        let t = error_of_mean(a + b, a * a + b * b, 2.0) / (r * r + EPSILON);
                        spreads[i][0] += t;
                        spreads[i][1] += t * t;
                    }
                }
            }
        }
        PredictionErrors { unscaled, halves: spreads, groups }
    }

    /// The stratification scale (`stratification`) with each pixel weighed by `weights`
    /// (one over its count), or all alike.
    pub fn scale(&self, weights: Option<&[f64]>) -> f64 {
        if self.halves.is_empty() {
            return 1.0;
        }
        assert!(weights.is_none_or(|wt| wt.len() == self.unscaled.len()), "a weight for every pixel");
        let weight = |i: usize| weights.map_or(1.0, |wt| wt[i]);
        let (mut groups_spread, mut halves_spread, mut halves_squares) = (0.0, 0.0, 0.0);
        for (i, (e, [t, tt])) in self.unscaled.iter().zip(&self.halves).enumerate() {
            let wi = weight(i);
            groups_spread += wi * e;
            halves_spread += wi * t;
            halves_squares += wi * wi * tt;
        }
        // The halves' spread has one degree of freedom a pixel and channel, so on a small
        // image it is noisy: it is taken at one standard error above its sum (its terms taken
        // as independent), which errs high by as much as it is uncertain.
        let terms = (3 * self.unscaled.len()) as f64;
        let standard_error = (halves_squares - halves_spread * halves_spread / terms).max(0.0).sqrt();
        stratification(groups_spread, halves_spread + standard_error, self.groups)
    }

    /// The errors, scaled as `weights` weigh the pixels (`scale`).
    pub fn scaled(&self, weights: Option<&[f64]>) -> Vec<f64> {
        let scale = self.scale(weights);
        self.unscaled.iter().map(|e| e * scale).collect()
    }

    /// The relMSE these errors, measured after `measured` samples, predict at `counts`, with
    /// the scale weighed by those counts: a render's reported estimate, and what a target's
    /// mean is checked against before the render.
    pub fn relmse_at(&self, measured: u32, counts: &[u32]) -> f64 {
        predicted_relmse(&self.scaled(Some(&count_weights(counts))), measured, counts)
    }
}

/// What to scale the errors of a pilot's `groups` group means by, given how their spread and
/// that of the pilot's two halves' means add up over the image (`groups_spread`,
/// `halves_spread`): at most 1.
///
/// Within one Owen-scrambled Sobol sequence the groups of a pilot are stratified against one
/// another, so the spread of their means, taken as independent, overstates the error of the
/// pilot's mean. If a mean of m samples has a variance falling as m^−α, the spread of k groups
/// overstates it by (k^α − 1) / (k − 1): 1.3–1.7× on the boxes at 64–256 samples
/// (docs/performance.md). The halves (k = 2) overstate it by 2^α − 1, so the ratio of the two
/// spreads gives α (at most 2). But the rate falls as the scale grows: on Mitsuba's box it
/// was 1.12 from 4 to 64 samples, 1.06–1.09 from 64 to 256 and 1.05 from 256 to 1024, so the
/// α fitted across the pilot is above the halves' own, and taking it for them put the error
/// 5–7% low. So the halves' overstatement is taken at the rate halfway between 1 and α,
/// which erred high by at most 11% there; the error is the halves' spread over it. (Once the
/// prediction left each pixel's own error out of its counts, `spp_for_error`, the fitted α
/// was tried again: 0.75–0.90 of loose targets, but 0.97–1.03 of 1e-4 at 128×128.)
/// Independent numbers (α = 1) have a ratio of 1, and are not scaled.
pub fn stratification(groups_spread: f64, halves_spread: f64, groups: u32) -> f64 {
    let over = |k: f64, a: f64| (k.powf(a) - 1.0) / (k - 1.0);
    let k = groups as f64;
    // Two groups are the halves; halves that agree exactly (a spread of 0) say nothing.
    if groups <= 2 || !(halves_spread > 0.0 && groups_spread > halves_spread) {
        return 1.0;
    }
    let ratio = groups_spread / halves_spread;
    // The ratio the model gives, over(k, α) / over(2, α), grows with α: the largest α − 1 (up
    // to 1) whose ratio is at most the measured one.
    let model = |excess: f64| {
        let a = 1.0 + excess.min(1.0);
        over(k, a) / over(2.0, a)
    };
    let alpha = 1.0 + largest_fitting(model, ratio).min(1.0);
    (1.0 / (ratio * over(2.0, 0.5 * (1.0 + alpha)))).min(1.0)
}

/// The counts that predict the error of a render whose pixels, after a pilot of `pilot` from
/// which `alloc_v` came, have reached `counts` on their way to an allocation of mean `spp`:
/// the allocation with each pixel's own error left out (`PredictionAllocation::spp_for_error`
/// says why), as far along from the pilot to its counts as the render's total is along from the pilot to its
/// budget (a time limit stops every pixel at the same share of its samples past the pilot).
pub fn prediction_counts(width: u32, height: u32, alloc_v: &[f64], pilot: u32, spp: u32, counts: &[u32]) -> Vec<u32> {
    let px = counts.len() as f64;
    let ahead = counts.iter().map(|&c| c as f64).sum::<f64>() - pilot as f64 * px;
    let share = if spp > pilot { (ahead / ((spp - pilot) as f64 * px)).clamp(0.0, 1.0) } else { 1.0 };
    allocate(width, height, alloc_v, pilot, spp, spp.saturating_mul(CAP), 0.0)
        .iter()
        .map(|&n| pilot + (share * n.saturating_sub(pilot) as f64).round() as u32)
        .collect()
}

/// The relative MSE (`radiant compare`'s: a mean over pixels and channels) of an image whose
/// pixel i, after `measured` samples, had the error `v[i]` (`prediction_errors`) and now has
/// `counts[i]` samples: a mean's error falls as one over its count.
pub fn predicted_relmse(v: &[f64], measured: u32, counts: &[u32]) -> f64 {
    let sum: f64 = v.iter().zip(counts).map(|(e, &n)| e * measured as f64 / n.max(1) as f64).sum();
    sum / (3 * v.len().max(1)) as f64
}

/// The allocation a prediction stands in for the render's counts (`allocate` from `alloc_v`
/// with `own` = 0), its pixels sorted by their smoothed roots with prefix sums, so that each
/// mean's multiplier is a binary search rather than a pass over the image: what
/// `spp_for_error` and `weights` share, built once for a target's rounds.
pub struct PredictionAllocation {
    smooth: Vec<f64>,
    order: Vec<usize>,
    sorted: Vec<f64>,
    /// Prefix sums of `sorted`.
    sr: Vec<f64>,
}

impl PredictionAllocation {
    pub fn new(width: u32, height: u32, alloc_v: &[f64]) -> PredictionAllocation {
        let smooth = smooth_roots(width as usize, height as usize, alloc_v, 0.0);
        let mut order: Vec<usize> = (0..smooth.len()).collect();
        order.sort_by(|&a, &b| smooth[a].total_cmp(&smooth[b]));
        let sorted: Vec<f64> = order.iter().map(|&i| smooth[i]).collect();
        let sr = prefix_sums(sorted.iter().copied());
        PredictionAllocation { smooth, order, sorted, sr }
    }

    /// The multiplier λ of a mean of `spp` after a pilot of `pilot` (counts λ·r between the
    /// pilot and the cap) and the pixels below the pilot and up to the cap; `None` where every
    /// pixel has the mean (a noiseless image, or a pilot of the whole mean).
    fn multiplier(&self, pilot: f64, spp: u32) -> Option<(f64, usize, usize)> {
        let px = self.smooth.len();
        let cap = spp.saturating_mul(CAP) as f64;
        if pilot >= spp as f64 || self.sorted.last().is_none_or(|&r| r == 0.0) {
            return None;
        }
        let cut = |lambda: f64| {
            (self.sorted.partition_point(|&r| lambda * r < pilot), self.sorted.partition_point(|&r| lambda * r <= cap))
        };
        let total = |lambda: f64| {
            let (a, b) = cut(lambda);
            a as f64 * pilot + lambda * (self.sr[b] - self.sr[a]) + (px - b) as f64 * cap
        };
        let lambda = largest_fitting(total, spp as f64 * px as f64);
        let (a, b) = cut(lambda);
        Some((lambda, a, b))
    }

    /// One over each pixel's count at a mean of `spp` after a pilot of `pilot`, before the
    /// counts are rounded to whole samples: how a prediction at those counts weighs the pixels
    /// (`PredictionErrors::scale`).
    pub fn weights(&self, pilot: u32, spp: u32) -> Vec<f64> {
        let cap = spp.saturating_mul(CAP) as f64;
        match self.multiplier(pilot as f64, spp) {
            None => vec![1.0 / spp.max(1) as f64; self.smooth.len()],
            Some((lambda, ..)) => self.smooth.iter().map(|r| 1.0 / (lambda * r).clamp(pilot as f64, cap)).collect(),
        }
    }

    /// The least mean count, a multiple of `step` and at most `most`, whose allocation (this one:
    /// `allocate` from its errors with each pixel's own left out, after a pilot of
    /// `pilot_of(mean)`) the errors `v`, measured after `measured` samples, predict to reach
    /// relMSE `target` (`predicted_relmse`); `most` if none does.
    ///
    /// Why not the render's own counts: they rise with a pixel's own pilot error, so a pixel
    /// whose error came out low gets fewer samples and its low error then predicts its share
    /// too, and the sum came out low (independent numbers on Mitsuba's box at 128×128:
    /// 1.02–1.17 of the targets, docs/performance.md). Counts set by the neighbours alone do not
    /// depend on the errors that predict them, and the render's counts, which also weigh each
    /// pixel's own, reach a lower error than they do: the prediction errs high by that gain.
    ///
    /// Found by bisection, as the predicted error falls with the count. The allocation's counts
    /// before rounding stand in for its whole ones (they differ by less than a sample a pixel).
    pub fn spp_for_error(
        &self,
        v: &[f64],
        measured: u32,
        pilot_of: impl Fn(u32) -> u32,
        target: f64,
        most: u32,
        step: u32,
    ) -> u32 {
        // Prefix sums over the sorted pixels of v, and of v / r (r > 0 wherever it is used).
        let sv = prefix_sums(self.order.iter().map(|&i| v[i]));
        let svr =
            prefix_sums(self.order.iter().map(|&i| if self.smooth[i] > 0.0 { v[i] / self.smooth[i] } else { 0.0 }));
        let px = self.smooth.len();
        let relmse = |spp: u32| -> f64 {
            let (pilot, cap) = (pilot_of(spp) as f64, spp.saturating_mul(CAP) as f64);
            let sum = match self.multiplier(pilot, spp) {
                None => sv[px] / spp as f64,
                Some((lambda, a, b)) => {
                    sv[a] / pilot + (svr[b] - svr[a]) / lambda.max(f64::MIN_POSITIVE) + (sv[px] - sv[b]) / cap
                }
            };
            sum * measured as f64 / (3 * px) as f64
        };
        let step = step.max(1);
        let (mut lo, mut hi) = (1u32, (most / step).max(1));
        if relmse(hi * step) > target {
            return most;
        }
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if relmse(mid * step) <= target {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        (lo * step).min(most)
    }
}

/// 0, then the running sums of `xs`.
fn prefix_sums(xs: impl Iterator<Item = f64>) -> Vec<f64> {
    std::iter::once(0.0)
        .chain(xs.scan(0.0, |acc, x| {
            *acc += x;
            Some(*acc)
        }))
        .collect()
}

/// Where a share `a..b` of an adaptive render of mean `spp` lies: the pilot's end `p`, with
/// `b <= p` (a part of the pilot: every pixel takes samples a..b) or `a >= p` (past it, with
/// the merged pilot, `has_pilot`). Refuses a share across `p`, a part of the pilot that splits
/// a group of `GROUP` samples, a part past it without the pilot or with independent numbers
/// (their streams follow the whole render's passes), and a pilot given to a part of the pilot.
/// The messages name the command line's flags, which are how a user gives these.
pub fn check_share(spp: u32, (a, b): (u32, u32), sampler: SamplerKind, has_pilot: bool) -> Result<u32, String> {
    let p = pilot_spp(spp, BLOCK);
    if a >= b || b > spp || spp == u32::MAX {
        return Err(format!("--samples {a}..{b} is not a share of the mean --spp {spp}'s samples 0..{spp}"));
    }
    if a < p && p < b {
        return Err(format!(
            "--samples {a}..{b} crosses the end of the pilot (sample {p} of --spp {spp}): split the render there, the parts past it need the merged pilot"
        ));
    }
    if b <= p {
        if has_pilot {
            return Err(format!("--samples {a}..{b} lies inside the pilot (0..{p}): it takes no --pilot"));
        }
        if a % GROUP != 0 || (b % GROUP != 0 && b != p) {
            return Err(format!(
                "--samples {a}..{b}: a part of the pilot starts and ends at multiples of {GROUP} (or at its end, {p})"
            ));
        }
    } else {
        if !has_pilot {
            return Err(format!(
                "--samples {a}..{b} lies past the pilot (0..{p}): parts past it need the merged pilot; give the merged pilot with --pilot PILOT.exr"
            ));
        }
        if sampler != SamplerKind::Sobol {
            return Err(format!(
                "--samples {a}..{b} past the pilot needs --sampler sobol (this render's is {}): independent streams follow the whole render's passes",
                sampler.name()
            ));
        }
    }
    Ok(p)
}

/// Whether `film` is the whole pilot an adaptive render `opts` allocates from: the whole
/// image, samples 0..`pilot_spp` of every pixel, with its moments.
pub fn check_pilot(opts: &RenderOptions, film: &Film) -> Result<(), String> {
    let p = pilot_spp(opts.spp, BLOCK);
    if (film.width, film.height, film.window) != (opts.width, opts.height, Window::full(opts.width, opts.height)) {
        return Err(format!(
            "holds window {} of a {}x{} image, not the whole {}x{} image (merge the pilot's parts into one file)",
            film.window, film.width, film.height, opts.width, opts.height
        ));
    }
    if film.spp != p || film.counts().is_some() || film.moments.len() != film.sums().len() {
        return Err(format!(
            "holds {} samples a pixel{}, not the whole pilot (samples 0..{p}) with its moments",
            film.spp,
            if film.moments.is_empty() { " and no pilot moments" } else { "" }
        ));
    }
    Ok(())
}

/// Where a part of an adaptive render (`RenderOptions::adaptive_part`) lies: `None` for a whole
/// render, else its share `(a, b)` and the pilot's end `p` (`check_share`), a part past the
/// pilot allocated from `pilot_film`, the whole image's merged pilot (`check_pilot`). Also
/// refuses a part with a time limit or a resumed film (`resumed` samples), and a whole
/// adaptive render that is not one (a crop or a sample range without a share).
pub fn part(opts: &RenderOptions, resumed: u32, pilot_film: Option<&Film>) -> anyhow::Result<Option<(u32, u32, u32)>> {
    let Some((a, b)) = opts.adaptive_part else {
        anyhow::ensure!(
            !opts.adaptive || (opts.first_sample == 0 && opts.window() == Window::full(opts.width, opts.height)),
            "adaptive sampling renders whole images from sample 0: give a crop or a sample range as a part (adaptive_part)"
        );
        return Ok(None);
    };
    anyhow::ensure!(opts.adaptive, "a part of an adaptive render needs adaptive sampling");
    anyhow::ensure!(
        opts.time_limit.is_none() && resumed == 0,
        "a part of an adaptive render has no time limit and does not resume"
    );
    let p = check_share(opts.spp, (a, b), opts.sampler, pilot_film.is_some()).map_err(anyhow::Error::msg)?;
    if let Some(f) = pilot_film {
        check_pilot(opts, f).map_err(|m| anyhow::anyhow!("the pilot {m}"))?;
    }
    Ok(Some((a, b, p)))
}

#[cfg(test)]
mod tests {
    #[test]
    fn spp_for_time_counts_whole_blocks_the_limit_affords() {
        assert_eq!(super::spp_for_time(16, 0.5, 10.0), 16 * 25); // 20 blocks, and a quarter more
        assert_eq!(super::spp_for_time(16, 2.0, 1.0), 16); // at least the block it took
        assert_eq!(super::spp_for_time(16, 1e-9, 1e9), 1 << 20);
    }

    use super::*;

    #[test]
    fn pilot_is_a_quarter_in_whole_blocks() {
        assert_eq!(pilot_spp(64, 16), 16);
        assert_eq!(pilot_spp(1024, 16), 256);
        assert_eq!(pilot_spp(95, 16), 16);
        assert_eq!(pilot_spp(100, 16), 32);
        assert_eq!(pilot_spp(160, 16), 48);
        assert_eq!(pilot_spp(8, 16), 8);
    }

    #[test]
    fn relative_error_of_known_group_means() {
        // Group means 0 and 2 in every channel: mean 1, variance 2, error of the mean 1, so
        // 3 × 1 / (1 + ε).
        let v = relative_error([2.0; 3], [4.0; 3], 2);
        assert!((v - 3.0 / (1.0 + EPSILON)).abs() < 1e-12, "{v}");
        assert_eq!(relative_error([5.0; 3], [25.0; 3], 1), 0.0);
    }

    #[test]
    fn counts_spend_the_budget_exactly_and_follow_the_noise() {
        // A 16×16 image, quiet on the left half, 100× the variance on the right.
        let (w, h) = (16u32, 16u32);
        let v: Vec<f64> = (0..w * h).map(|i| if i % w < w / 2 { 0.01 } else { 1.0 }).collect();
        let n = allocate(w, h, &v, 16, 64, 1024, OWN_WEIGHT);
        assert_eq!(n.iter().map(|&c| c as u64).sum::<u64>(), 64 * (w * h) as u64);
        assert!(n.iter().all(|&c| (16..=1024).contains(&c)));
        // Away from the border column, √v is 10× larger on the right: the pilot floor holds on
        // the left, and the right takes the rest.
        let (left, right) = (n[(8 * w + 2) as usize], n[(8 * w + 13) as usize]);
        assert_eq!(left, 16, "{left}");
        assert!(right > 100, "{right}");
        assert_eq!(n, allocate(w, h, &v, 16, 64, 1024, OWN_WEIGHT), "deterministic");
    }

    #[test]
    fn a_noiseless_image_is_sampled_uniformly() {
        assert_eq!(allocate(4, 3, &[0.0; 12], 16, 64, 1024, OWN_WEIGHT), vec![64; 12]);
        // NaN variances (never produced, but guarded) count as noiseless.
        assert_eq!(allocate(2, 1, &[f64::NAN, 0.0], 16, 64, 1024, OWN_WEIGHT), vec![64; 2]);
    }

    #[test]
    fn predicted_error_falls_as_one_over_each_pixels_count() {
        let v = [0.3, 0.6];
        // Pixel errors after 16 samples, now at 64 and 32: (0.3/4 + 0.6/2) / (3 channels × 2).
        let e = predicted_relmse(&v, 16, &[64, 32]);
        assert!((e - (0.075 + 0.3) / 6.0).abs() < 1e-15, "{e}");
    }

    #[test]
    fn prediction_errors_weigh_a_pixel_by_its_neighbours_means() {
        // 3×1: group means (2 groups) 0 and 2 in the middle pixel (mean 1, variance 2, error of
        // the mean 1), 3 and 3 beside it (mean 3, no variance).
        let fixed = |x: f64| (x * (crate::film::FRAC_BITS as f64).exp2()) as i128;
        let m = |s1: f64, s2: f64| -> Moments { [s1, s1, s1, s2, s2, s2, 0.0, 0.0, 0.0].map(fixed) };
        let moments = [m(6.0, 18.0), m(2.0, 4.0), m(6.0, 18.0)];
        let e = prediction_errors(3, 1, &moments, 2, false, None);
        assert!((e[1] - 3.0 / (9.0 + EPSILON)).abs() < 1e-9, "{e:?}"); // not 3 / (1 + ε)
        assert_eq!((e[0], e[2]), (0.0, 0.0));
        assert_eq!(prediction_errors(1, 1, &[m(2.0, 4.0)], 2, false, None)[0], relative_error([2.0; 3], [4.0; 3], 2));
    }

    #[test]
    fn stratification_scales_to_the_halves_spread_at_the_halfway_rate() {
        // The spreads of k groups and of the 2 halves of a pilot whose means' variance falls as
        // m^-α, for a pilot-mean variance of 1: the scale gives back the halves' spread over
        // their overstatement at the rate halfway to 1, slightly above 1 (erring high).
        let over = |k: f64, a: f64| (k.powf(a) - 1.0) / (k - 1.0);
        for (k, a) in [(16u32, 1.05), (16, 1.12), (84, 1.1), (4, 1.5)] {
            let s = stratification(over(k as f64, a), over(2.0, a), k);
            let want = over(2.0, a) / over(2.0, 0.5 * (1.0 + a));
            assert!((s * over(k as f64, a) - want).abs() < 1e-9 && want > 1.0, "{k} groups, α {a}: {s}");
        }
        // Independent numbers (the spreads agree, or the halves' is larger), two groups, or
        // halves that agree exactly: no scale.
        assert_eq!(stratification(2.0, 2.0, 16), 1.0);
        assert_eq!(stratification(1.9, 2.0, 16), 1.0);
        assert_eq!(stratification(2.0, 1.0, 2), 1.0);
        assert_eq!(stratification(2.0, 0.0, 16), 1.0);
        // Halves far closer than any rate up to 2 makes them: the halves' spread over their
        // overstatement at α = 1.5.
        assert!((stratification(1e6, 1.0, 16) - 1e-6 / over(2.0, 1.5)).abs() < 1e-15);
    }

    #[test]
    fn prediction_errors_scale_stratified_groups_by_their_halves() {
        // 1×1, 8 groups with means 0, 1, 0, 2 | 2, 0, 2, 1: halves 0.75 and 1.25, closer than
        // the groups' spread makes independent halves, so the error is scaled down.
        let fixed = |x: f64| (x * (crate::film::FRAC_BITS as f64).exp2()) as i128;
        let g = [0.0, 1.0, 0.0, 2.0, 2.0, 0.0, 2.0, 1.0f64];
        let (s1, s2) = (g.iter().sum::<f64>(), g.iter().map(|x| x * x).sum::<f64>());
        let m = |first: f64| -> Moments { [s1, s1, s1, s2, s2, s2, first, first, first].map(fixed) };
        let groups = relative_error([s1; 3], [s2; 3], 8);
        let halves = 3.0 * error_of_mean(2.0, 0.75f64.powi(2) + 1.25f64.powi(2), 2.0) / (1.0 + EPSILON);
        let want = groups * stratification(groups, halves, 8);
        let e = prediction_errors(1, 1, &[m(3.0)], 8, true, None)[0];
        assert!(e < groups && (e - want).abs() < 1e-12, "{e} against {want} (groups {groups})");
        // Not asked for (independent numbers, or a pilot not yet whole): the groups' error; so
        // too for a pilot without the halves' sums (all zero: from a radiant before them).
        assert_eq!(prediction_errors(1, 1, &[m(3.0)], 8, false, None)[0], groups);
        assert_eq!(prediction_errors(1, 1, &[m(0.0)], 8, true, None)[0], groups);
    }

    #[test]
    fn the_stratification_scale_weighs_each_pixel_by_one_over_its_count() {
        // 2×1, 8 groups a pixel: in A the halves (means 1 and 1.25) agree far more closely than
        // its groups' spread makes independent halves agree, in B (0.5 and 1) as closely as
        // independent ones. The scale is one number for the image; weighed towards A it falls,
        // towards B it rises, and counts alike weigh as no counts do.
        let fixed = |x: f64| (x * (crate::film::FRAC_BITS as f64).exp2()) as i128;
        let moments = |g: [f64; 8]| -> Moments {
            let (s1, s2, first) = (g.iter().sum::<f64>(), g.iter().map(|x| x * x).sum::<f64>(), g[..4].iter().sum());
            [s1, s1, s1, s2, s2, s2, first, first, first].map(fixed)
        };
        let m = [moments([0.0, 2.0, 0.0, 2.0, 2.0, 0.0, 2.0, 1.0]), moments([0.0, 0.0, 1.0, 1.0, 2.0, 1.0, 1.0, 0.0])];
        let unscaled = prediction_errors(2, 1, &m, 8, false, None);
        let scale = |counts: Option<&[u32]>| prediction_errors(2, 1, &m, 8, true, counts)[0] / unscaled[0];
        let alike = scale(None);
        assert!(alike < 1.0, "the halves scale the error: {alike}");
        assert!((scale(Some(&[64, 64])) - alike).abs() < 1e-12);
        let (towards_a, towards_b) = (scale(Some(&[16, 4096])), scale(Some(&[4096, 16])));
        assert!(towards_a < alike && alike < towards_b, "{towards_a} < {alike} < {towards_b}");
    }

    #[test]
    fn spp_for_error_is_the_count_whose_allocation_meets_the_target() {
        // A 16×16 image whose noise varies 100-fold: for each mean N, the target its own
        // allocation is predicted to reach (a hair above) gives back N.
        let (w, h) = (16u32, 16u32);
        let v: Vec<f64> = (0..w * h).map(|i| 0.001 * (1.0 + 99.0 * ((i * 37 % 101) as f64 / 100.0))).collect();
        let pilot_of = |n: u32| pilot_spp(n, BLOCK);
        for n in [32u32, 64, 256, 1024] {
            let counts = allocate(w, h, &v, pilot_of(n), n, n * CAP, 0.0);
            let target = predicted_relmse(&v, 16, &counts) * 1.01;
            assert_eq!(
                PredictionAllocation::new(w, h, &v).spp_for_error(&v, 16, pilot_of, target, MOST_SPP, BLOCK),
                n,
                "mean {n}"
            );
        }
        // The uniform case (a pilot as large as the count): error × 16 / N.
        let flat = vec![0.03; 64];
        let flat_alloc = PredictionAllocation::new(8, 8, &flat);
        assert_eq!(flat_alloc.spp_for_error(&flat, 16, |n| n, 0.01 * 16.0 / 48.0 * 1.001, 1024, BLOCK), 48);
        // In steps of one sample: the least count itself (16 / 37 of the error at 37).
        assert_eq!(flat_alloc.spp_for_error(&flat, 16, |n| n, 0.01 * 16.0 / 37.0 * 1.001, 1024, 1), 37);
        // Unreachable within `most`: `most`.
        let alloc = PredictionAllocation::new(w, h, &v);
        assert_eq!(alloc.spp_for_error(&v, 16, pilot_of, 1e-12, 4096, BLOCK), 4096);
        // Already met by the first block: one block.
        assert_eq!(alloc.spp_for_error(&v, 16, pilot_of, 1.0, 4096, BLOCK), BLOCK);
    }

    #[test]
    fn prediction_counts_leave_the_own_error_out_at_the_renders_share() {
        // A 16×16 image with one noisy pixel: the render's counts favour it, the prediction's
        // do not (its neighbours take its share), at every share of the way past the pilot.
        let (w, h) = (16u32, 16u32);
        let mut v = vec![0.01; 256];
        v[8 * 16 + 8] = 1.0;
        let (pilot, spp) = (16, 64);
        let own = allocate(w, h, &v, pilot, spp, spp * CAP, OWN_WEIGHT);
        let without = allocate(w, h, &v, pilot, spp, spp * CAP, 0.0);
        assert!(own[8 * 16 + 8] > without[8 * 16 + 8] && without[8 * 16 + 9] > own[8 * 16 + 9]);
        assert_eq!(prediction_counts(w, h, &v, pilot, spp, &own), without);
        assert_eq!(prediction_counts(w, h, &v, pilot, spp, &[pilot; 256]), vec![pilot; 256]);
        // Stopped halfway past the pilot (a time limit's passes): halfway to each count.
        let half: Vec<u32> = own.iter().map(|&n| pass_count(pilot, n, 4, PASSES)).collect();
        let want: Vec<u32> = without.iter().map(|&n| pilot + ((n - pilot) as f64 / 2.0).round() as u32).collect();
        let got = prediction_counts(w, h, &v, pilot, spp, &half);
        assert!(got.iter().zip(&want).all(|(g, w)| g.abs_diff(*w) <= 1), "{got:?} against {want:?}");
    }

    /// `allocate` as it was before its partial selection and the bisection's early stop
    /// (3b73389's), to check that they changed no count.
    fn allocate_by_full_sort(width: u32, height: u32, v: &[f64], pilot: u32, spp: u32, cap: u32, own: f64) -> Vec<u32> {
        let cap = cap.max(spp);
        let budget = spp as u64 * v.len() as u64;
        let smooth = smooth_roots(width as usize, height as usize, v, own);
        let want = |l: f64| smooth.iter().map(|r| (l * r).clamp(pilot as f64, cap as f64)).collect::<Vec<f64>>();
        let total = |l: f64| want(l).iter().sum::<f64>();
        let counts_f = if smooth.iter().all(|&r| r == 0.0) || pilot >= spp {
            vec![spp as f64; v.len()]
        } else {
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            while total(hi) < budget as f64 && hi < 1e30 {
                hi *= 2.0;
            }
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if total(mid) <= budget as f64 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            want(lo)
        };
        let mut counts: Vec<u32> = counts_f.iter().map(|&c| c.floor() as u32).collect();
        let mut left = budget.saturating_sub(counts.iter().map(|&c| c as u64).sum());
        let mut order: Vec<usize> = (0..counts.len()).collect();
        order.sort_by(|&a, &b| {
            let (fa, fb) = (counts_f[a] - counts_f[a].floor(), counts_f[b] - counts_f[b].floor());
            fb.total_cmp(&fa).then(a.cmp(&b))
        });
        while left > 0 {
            let open = order.iter().filter(|&&i| counts[i] < cap).count() as u64;
            if open == 0 {
                break;
            }
            let each = (left / open).max(1);
            for &i in &order {
                if left == 0 {
                    break;
                }
                let add = each.min(left).min((cap - counts[i]) as u64);
                counts[i] += add as u32;
                left -= add;
            }
        }
        counts
    }

    #[test]
    fn allocation_gives_the_counts_of_a_full_sort_and_a_hundred_halvings() {
        // Noisy fields of several shapes, sizes, pilots, means and caps (binding ones among
        // them, where every noisy pixel is at the cap and the rest spreads evenly).
        let mut rng = crate::rng::Rng::for_stream(11, 0, 0);
        for case in 0..60u32 {
            let (w, h) = (1 + case % 7 * 5, 1 + case % 5 * 6);
            // Smooth noise, nothing, spikes over noise, spikes over nothing (where the cap
            // leaves samples for the quiet pixels).
            let shape = case % 4;
            let v: Vec<f64> = (0..w * h)
                .map(|i| {
                    let x = rng.next_f32() as f64;
                    match (shape, i % 11 == 0) {
                        (1, _) | (3, false) => 0.0,
                        (2 | 3, true) => 50.0 * x,
                        _ => x * x * 0.01,
                    }
                })
                .collect();
            let pilot = [1, 4, 16][case as usize % 3];
            let spp = pilot + [0, 3, 17, 48, 200][case as usize % 5];
            let cap = [spp, spp + 1, 2 * spp, 8 * spp][case as usize % 4];
            for own in [0.0, OWN_WEIGHT] {
                assert_eq!(
                    allocate(w, h, &v, pilot, spp, cap, own),
                    allocate_by_full_sort(w, h, &v, pilot, spp, cap, own),
                    "case {case}: {w}x{h}, pilot {pilot}, spp {spp}, cap {cap}, own {own}"
                );
            }
        }
        // One noisy corner under a tight cap: the quiet pixels take what the cap leaves, more
        // than one sample each (the sorted pass, spreading evenly).
        for (cap, spp) in [(20, 16), (17, 16), (40, 33)] {
            let mut v = vec![0.0; 64];
            v[0] = 1.0;
            v[63] = 0.3;
            for own in [0.0, OWN_WEIGHT] {
                let n = allocate(8, 8, &v, 4, spp, cap, own);
                assert_eq!(n, allocate_by_full_sort(8, 8, &v, 4, spp, cap, own), "cap {cap}, spp {spp}");
                assert!(n.iter().any(|&c| c > 5 && c < cap), "{n:?}");
            }
        }
    }

    #[test]
    fn the_cap_bounds_every_pixel() {
        let mut v = vec![0.0; 64];
        v[27] = 1.0;
        let n = allocate(8, 8, &v, 4, 16, 40, OWN_WEIGHT);
        assert!(n.iter().all(|&c| (4..=40).contains(&c)), "{n:?}");
        assert_eq!(n.iter().map(|&c| c as u64).sum::<u64>(), 16 * 64);
    }
}
