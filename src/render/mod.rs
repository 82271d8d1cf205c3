//! The tile scheduler: rayon over 16×16 tiles, in blocks of `BLOCK` samples per pixel (a
//! parallel pass takes one block, or several on images of few tiles). Each (tile, block) draws
//! from its own MT19937 stream seeded from (image seed, tile, block), and the film adds the
//! blocks in order, so the image is bit-identical for any thread count.

use crate::accel::Intersector;
use crate::camera::{Camera, CameraDesc};
use crate::film::{Film, Moments, TileSums, Window, MOMENTS};
use crate::geometry::{Hit, Ray};
use crate::integrator::Layers;
use crate::integrator::{Estimator, Integrator, PathTracer};
use crate::light::Lights;
use crate::rng::Rng;
use crate::sampler::{self, Lanes, PixelSeeds, Sampler, SamplerKind, Sobol};
use crate::scene::Scene;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

pub mod adaptive;
pub mod job;

pub const TILE: u32 = 16;
/// Samples per pixel in one block: the unit of the random streams, of checkpoints and of
/// time limits.
pub const BLOCK: u32 = 16;
/// The most sample blocks one parallel pass traces (on images of few tiles).
const MAX_GROUP: usize = 16;

/// Mixed into the image seed for the MT19937 streams of adaptive pass p + 1 (p · this): a
/// pass may begin inside a block that the pass before it began in too.
const ADAPTIVE_STREAMS: u64 = 0xA076_1D64_78BD_642F;

#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel to render: sample indices `first_sample .. first_sample + spp`.
    pub spp: u32,
    /// The first sample index (a part of a render split across machines starts past 0).
    pub first_sample: u32,
    pub seed: u64,
    pub max_depth: u32,
    /// Worker threads; 0 = one per core.
    pub threads: usize,
    /// Show a progress bar on stderr (hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// Which numbers the samples draw: stratified (Sobol) or independent.
    pub sampler: SamplerKind,
    /// How the direct light at each vertex is estimated.
    pub estimator: Estimator,
    /// Russian roulette from this many scattering events on; `None` turns it off (then
    /// `max_depth` must bound the paths).
    pub rr_depth: Option<u32>,
    /// Bounces also aim at point lights' mirror images in glossy quads.
    pub mirror_sampling: bool,
    /// Stop after the first pass of sample blocks that ends past this many seconds (`spp` is
    /// then the most it renders; a pass is one block, or a few on images of few tiles). Whole
    /// blocks only, so the image equals `--spp` at the same count.
    pub time_limit: Option<f64>,
    /// Render only this window of the image (a crop, or a part of a render split by region).
    pub crop: Option<Window>,
    /// How paths are scheduled: one at a time, or a tile's paths stage by stage.
    pub integrator: Integrator,
    /// Adaptive sampling: `spp` is the mean; a uniform pilot of a quarter of it, then each
    /// pixel's count where it lowers the relative error most (`adaptive`). Whole images from
    /// sample 0, unless it is a part (`adaptive_part`).
    pub adaptive: bool,
    /// A part of an adaptive render split across machines: its share `A..B` of the mean's
    /// samples `0..spp` (`first_sample` is then unused). Inside the pilot (B at most its end)
    /// every pixel of the crop takes samples A..B, keeping its moments; past the pilot (A at
    /// least its end) each pixel takes the share A..B of the way from the pilot to its own
    /// count, allocated from the whole image's merged pilot (`render_part_from`'s `pilot`).
    /// Parts whose shares tile 0..spp merge to the bits of the whole render (Sobol numbers).
    pub adaptive_part: Option<(u32, u32)>,
    /// An adaptive render that chooses its mean count to reach this relative MSE, as its own
    /// samples predict it (`adaptive::PredictionAllocation::spp_for_error`): from its first
    /// block, then again from its whole pilot. `spp` is then the most it may take (`u32::MAX`:
    /// no bound but `adaptive::MOST_SPP`), and a time limit may lower it. Whole images only,
    /// not resumed.
    pub target_relmse: Option<f64>,
}

impl RenderOptions {
    /// The pixels this render covers: the crop window, else the whole image.
    pub fn window(&self) -> Window {
        self.crop.unwrap_or(Window::full(self.width, self.height))
    }
}

/// Bytes of film per pixel: 3 layers × RGB as i128 sums.
pub const FILM_BYTES_PER_PIXEL: u64 = (crate::film::CHANNELS * std::mem::size_of::<i128>()) as u64;

/// Bytes an adaptive render's film adds a pixel: its pilot moments (i128) and its count.
pub const ADAPTIVE_BYTES_PER_PIXEL: u64 =
    (crate::film::MOMENTS * std::mem::size_of::<i128>() + std::mem::size_of::<u32>()) as u64;

/// Refuses requests that cannot be served before anything is allocated: a film larger than
/// half the available memory.
pub fn check_limits(opts: &RenderOptions) -> Result<(), String> {
    let pixels = opts.window().area();
    let (per, what) = match opts.adaptive {
        true => (FILM_BYTES_PER_PIXEL + ADAPTIVE_BYTES_PER_PIXEL, ", and the adaptive pilot's moments and counts"),
        false => (FILM_BYTES_PER_PIXEL, ""),
    };
    let need = pixels.saturating_mul(per);
    let avail = crate::system::available_memory();
    if need > avail / 2 {
        let gb = |b: u64| b as f64 / 1e9;
        return Err(format!(
            "{}x{} needs {:.1} GB for the film ({per} bytes a pixel: three layers of RGB as exact 128-bit sums{what}), more than half of the {:.1} GB this machine has available",
            opts.width,
            opts.height,
            gb(need),
            gb(avail)
        ));
    }
    Ok(())
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 512,
            height: 512,
            spp: 64,
            first_sample: 0,
            seed: 0,
            max_depth: 0,
            threads: 0,
            progress: false,
            sampler: SamplerKind::Sobol,
            estimator: Estimator::Mis,
            rr_depth: Some(5),
            mirror_sampling: true,
            time_limit: None,
            crop: None,
            integrator: Integrator::default(),
            adaptive: false,
            adaptive_part: None,
            target_relmse: None,
        }
    }
}

pub fn render(scene: &Scene, accel: &dyn Intersector, opts: &RenderOptions) -> anyhow::Result<Film> {
    render_from(
        scene,
        accel,
        opts,
        Film::cropped(opts.width, opts.height, opts.window(), crate::integrator::LAYERS),
        |_| true,
    )
}

/// Renders `opts`'s samples on top of `film` (empty, or a checkpoint's samples), calling
/// `after_block` with the film after every whole block; returning false stops the render
/// there (an interrupt). Checkpoints and interrupts only ever see whole blocks.
pub fn render_from(
    scene: &Scene,
    accel: &dyn Intersector,
    opts: &RenderOptions,
    film: Film,
    after_block: impl FnMut(&Film) -> bool + Send,
) -> anyhow::Result<Film> {
    render_part_from(scene, accel, opts, film, None, after_block)
}

/// `render_from`, with the merged pilot of the whole image that a part of an adaptive render
/// past the pilot allocates its samples from (`RenderOptions::adaptive_part`).
pub fn render_part_from(
    scene: &Scene,
    accel: &dyn Intersector,
    opts: &RenderOptions,
    film: Film,
    pilot: Option<&Film>,
    after_block: impl FnMut(&Film) -> bool + Send,
) -> anyhow::Result<Film> {
    anyhow::ensure!(
        opts.rr_depth.is_some() || opts.max_depth > 0,
        "without Russian roulette paths need a bound: give --max-depth D > 0"
    );
    let lights = Lights::new(scene);
    let mut tracer = PathTracer::new(scene, opts.max_depth);
    tracer.estimator = opts.estimator;
    tracer.rr_depth = opts.rr_depth;
    tracer.mirror_sampling = opts.mirror_sampling;
    match opts.integrator {
        Integrator::Scalar => {
            let shade = per_sample(|ray, hit, rng: &mut Sampler| tracer.li(scene, &lights, accel, ray, hit, rng));
            render_shaded(&scene.camera, accel, opts, film, pilot, after_block, &shade)
        }
        Integrator::Wavefront => {
            let shade = |rays: &[Ray], hits: &[Option<Hit>], rng: &mut Lanes, out: &mut [Layers]| {
                tracer.li_batch(scene, &lights, accel, rays, hits, rng, out)
            };
            render_shaded(&scene.camera, accel, opts, film, pilot, after_block, &shade)
        }
    }
}

/// Samples per second as a person reads them: "3.18 M samples/s".
pub fn rate_text(per_sec: f64) -> String {
    match per_sec {
        r if !r.is_finite() || r <= 0.0 => "- samples/s".into(),
        r if r >= 1e6 => format!("{:.2} M samples/s", r / 1e6),
        // As the closing line prints it: "0.553 M samples/s".
        r if r >= 1e3 => format!("{:.3} M samples/s", r / 1e6),
        r => format!("{r:.0} samples/s"),
    }
}

/// What the samples of a batch are worth (one or two sample indices over a tile's pixels):
/// the layers of radiance along each camera ray, given its closest hit, drawing each lane's
/// numbers from `rng` (the path tracer, scalar or wavefront, or the radiance regression
/// renderer).
pub type Shader<'a> = dyn Fn(&[Ray], &[Option<Hit>], &mut Lanes, &mut [Layers]) + Sync + 'a;

/// A batch shader from one that shades a sample at a time, lane after lane.
pub fn per_sample<'a>(
    f: impl Fn(Ray, Option<Hit>, &mut Sampler) -> Layers + Sync + 'a,
) -> impl Fn(&[Ray], &[Option<Hit>], &mut Lanes, &mut [Layers]) + Sync + 'a {
    move |rays, hits, rng, out| {
        for (i, (r, h)) in rays.iter().zip(hits).enumerate() {
            out[i] = rng.with(i, |s| f(*r, *h, s));
        }
    }
}

/// The scheduler itself: tiles × sample blocks, camera rays traced row by row, `shade` per
/// sample. Everything in `render_from` but what a sample computes.
pub fn render_shaded(
    camera: &CameraDesc,
    accel: &dyn Intersector,
    opts: &RenderOptions,
    mut film: Film,
    pilot_film: Option<&Film>,
    mut after_block: impl FnMut(&Film) -> bool + Send,
    shade: &Shader,
) -> anyhow::Result<Film> {
    anyhow::ensure!((film.width, film.height) == (opts.width, opts.height), "the film is not the image's size");
    let window = opts.window();
    anyhow::ensure!(
        window.x0 < window.x1 && window.y0 < window.y1 && window.x1 <= opts.width && window.y1 <= opts.height,
        "the crop window {window} is empty or leaves the {}x{} image",
        opts.width,
        opts.height
    );
    anyhow::ensure!(film.window == window, "the film holds window {}, the render {window}", film.window);
    // Where a part of an adaptive render lies: in the pilot, or past it (then with the pilot).
    let part = adaptive::part(opts, film.spp, pilot_film)?;
    anyhow::ensure!(
        !(opts.adaptive
            && opts.spp == u32::MAX
            && (film.spp > 0 || (opts.time_limit.is_none() && opts.target_relmse.is_none()))),
        "an adaptive render without a sample count needs a time limit or a target error, and cannot be resumed: give it a count"
    );
    if let Some(t) = opts.target_relmse {
        anyhow::ensure!(t.is_finite() && t > 0.0, "a target relative MSE is a positive number, not {t}");
        anyhow::ensure!(
            opts.adaptive && part.is_none() && film.spp == 0,
            "a target error chooses an adaptive render's count from its own first samples: a whole adaptive render from sample 0, not a part or a resumed one"
        );
    }
    check_limits(opts).map_err(anyhow::Error::msg)?;
    let start = std::time::Instant::now();
    // FTZ/DAZ on every rendering thread, as Embree recommends (and for the BVH too, so both
    // backends shade with the same arithmetic).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .start_handler(|_| crate::accel::embree::enable_ftz_daz())
        .build()?;
    let camera = Camera::new(camera, opts.width, opts.height);
    // A tile's stream is numbered by its place in the whole image, and a crop traces every tile
    // it touches in full, so each pixel of a crop gets the bits it gets in the whole image.
    let tiles: Vec<(u32, u32, u32)> = (0..opts.height.div_ceil(TILE))
        .flat_map(|ty| (0..opts.width.div_ceil(TILE)).map(move |tx| (tx * TILE, ty * TILE)))
        .enumerate()
        .map(|(i, (x, y))| (i as u32, x, y))
        .filter(|&(_, x, y)| window.overlaps(&Window { x0: x, y0: y, x1: x + TILE, y1: y + TILE }))
        .collect();
    let total = window.area() * opts.spp as u64;
    let bar = if opts.progress {
        // A render with a time limit or a target does not know its sample count in advance.
        let len = if opts.time_limit.is_some() || opts.target_relmse.is_some() { None } else { Some(total) };
        ProgressBar::with_draw_target(len, ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {percent:>3}% {human_pos}/{human_len} samples, {rate}, {elapsed} elapsed, {eta} left",
        )
        .expect("valid template")
        // indicatif's {per_sec} prints e.g. "3,178,966.253/s": a rate reads as 3.18 M samples/s.
        .with_key("rate", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{}", rate_text(s.per_sec()));
        }),
    );

    // Independent: sample s of every pixel lives in block s / BLOCK, whose stream is drawn
    // sample by sample (all rows of the tile for sample 0, then sample 1, ...), so the random
    // numbers of a sample do not depend on how many samples of its block are rendered; a range
    // that starts inside a block replays the block's earlier samples and keeps only its own.
    // Sobol: a sample's numbers depend on its pixel and index alone, so nothing is replayed.
    let (first, end) = match part {
        // A part of the pilot is a uniform render of its samples; one past it starts there.
        Some((a, b, p)) if b <= p => (a as u64, b as u64),
        Some((_, _, p)) => (p as u64, opts.spp as u64),
        None => (opts.first_sample as u64, opts.first_sample as u64 + opts.spp as u64),
    };
    let replay = opts.sampler == SamplerKind::Independent;
    // Adaptive: a uniform pilot first (its noise estimated from its moments), then each
    // pixel's own count (`adaptive::allocate`), sample indices pilot..count.
    let pilot_end = match part {
        Some((_, b, p)) if b <= p => end,
        Some(_) => first,
        None if opts.adaptive => first + adaptive::pilot_spp(opts.spp, BLOCK) as u64,
        None => end,
    };
    // Block `block`'s samples lo..hi (of its BLOCK) that lie in first..end.
    let range = |block: u64, end: u64| {
        let b0 = block * BLOCK as u64;
        ((first.max(b0) - b0) as u32, (end.min(b0 + BLOCK as u64) - b0) as u32)
    };
    // Tile `(ti, x0, y0)`'s sums for the sample blocks `blocks` (within one 2^16-sample run):
    // of each block its samples lo..hi, of each pixel only the indices of its `span` (from,
    // to: per pixel of the image, if given). The tile's MT19937 stream is the first block's.
    let trace_tile = |blocks: std::ops::Range<u64>,
                      (ti, x0, y0): (u32, u32, u32),
                      end: u64,
                      span: Option<(&[u32], &[u32])>,
                      pass: u32,
                      half: u64| {
        let b0 = blocks.start * BLOCK as u64;
        debug_assert_eq!(b0 / sampler::SEQUENCE, (blocks.end * BLOCK as u64 - 1) / sampler::SEQUENCE);
        let (w, h) = (TILE.min(opts.width - x0), TILE.min(opts.height - y0));
        let mut sums = TileSums::new(x0, y0, w, h);
        // An adaptive render's pilot keeps each pixel's group means.
        let pilot = opts.adaptive && span.is_none();
        if opts.adaptive {
            sums = if pilot { sums.with_moments() } else { sums.with_counts() };
        }
        // Each adaptive pass after the first draws its own streams: two may start in one block.
        let mut stream =
            Rng::for_stream(opts.seed ^ (pass as u64).wrapping_mul(ADAPTIVE_STREAMS), ti, blocks.start as u32);
        let n = (w * h) as usize;
        // Each pixel's sample indices (all of the blocks' without `span`).
        let at = |c: &[u32], i: usize| c[((y0 + i as u32 / w) * opts.width + x0 + i as u32 % w) as usize] as u64;
        let from: Vec<u64> = (0..n).map(|i| span.map_or(0, |(f, _)| at(f, i))).collect();
        let count: Vec<u64> = (0..n).map(|i| span.map_or(u64::MAX, |(_, t)| at(t, i))).collect();
        let first_index = b0 + range(blocks.start, end).0 as u64;
        let last_index = (blocks.end * BLOCK as u64).min(end);
        // A Sobol pixel's scrambles, hashed once per tile and blocks (they never straddle a
        // 2^16-sample run: BLOCK divides it), for the pixels that take a sample of them.
        let seeds: Vec<PixelSeeds> = match opts.sampler {
            SamplerKind::Sobol => (0..n)
                .map(|i| match count[i].min(last_index) > from[i].max(first_index) {
                    true => PixelSeeds::new(opts.seed, x0 + i as u32 % w, y0 + i as u32 / w, b0 / sampler::SEQUENCE),
                    false => PixelSeeds::default(), // takes none of these samples
                })
                .collect(),
            SamplerKind::Independent => Vec::new(),
        };
        // The (pixel, sample index, kept) lanes to trace, by index then pixel, in batches of a
        // tile's pixels (or twice as many: `size` below): one sample index of every pixel, as
        // long as every pixel takes every sample; where fewer pixels need a sample (adaptive),
        // the batches stay full with the next ones. Independent numbers replay a block's
        // samples before its range (not kept).
        let order: Vec<(usize, u64, bool)> = match span {
            // Plain loops: a chain of flat_maps here cost 0.9% of a small render's instructions.
            None => {
                let mut order = Vec::new();
                for block in blocks.clone() {
                    let (lo, hi) = range(block, end);
                    let s0 = if replay { 0 } else { lo };
                    for s in s0..hi {
                        let index = block * BLOCK as u64 + s as u64;
                        order.extend((0..n).map(|i| (i, index, s >= lo)));
                    }
                }
                order
            }
            // Each pixel's indices in its span, by index then pixel: a counting sort, since the
            // spans differ by up to 8x and a scan of every pixel at every index would cost more.
            Some(_) => {
                let (lo, hi) = (first_index, last_index.max(first_index));
                let span_of = |i: usize| from[i].max(lo)..count[i].min(hi).max(from[i].max(lo));
                let mut at = vec![0usize; (hi - lo) as usize + 1];
                for i in 0..n {
                    span_of(i).for_each(|index| at[(index - lo) as usize + 1] += 1);
                }
                for k in 1..at.len() {
                    at[k] += at[k - 1];
                }
                let mut order = vec![(0, 0, true); at[at.len() - 1]];
                for i in 0..n {
                    for index in span_of(i) {
                        let slot = &mut at[(index - lo) as usize];
                        order[*slot] = (i, index, true);
                        *slot += 1;
                    }
                }
                order
            }
        };
        // Sobol lanes draw nothing from a shared stream, so a batch can hold two sample
        // indices of the tile: the wavefront's last turns, on the paths that end late, run
        // twice as many (1.014x, docs/performance.md). Independent lanes share the tile's
        // stream, whose numbers for a sample must not depend on the samples after it.
        let size = if replay { n } else { 2 * n };
        let mut rays = Vec::with_capacity(size);
        let mut jitter = Vec::with_capacity(size);
        let mut hits = vec![None; size];
        let mut layers = vec![[crate::Color::ZERO; 3]; size];
        // The tile's camera rays, traced as coherent packets, then shaded together.
        for batch in order.chunks(size) {
            let m = batch.len();
            let mut lanes = match opts.sampler {
                SamplerKind::Sobol => {
                    Lanes::Sobol(batch.iter().map(|&(i, index, _)| Sobol::new(&seeds[i], index)).collect())
                }
                SamplerKind::Independent => Lanes::Independent(&mut stream),
            };
            rays.clear();
            lanes.pixel_all(m, &mut jitter);
            for (&(i, _, _), &(jx, jy)) in batch.iter().zip(&jitter) {
                let (x, y) = (i as u32 % w, i as u32 / w);
                rays.push(camera.ray((x0 + x) as f32 + jx, (y0 + y) as f32 + jy));
            }
            // Every lane's ray leaves the tile's 16x16 pixels, so any run of them is coherent:
            // packets of consecutive lanes stay full where an adaptive pass has few pixels of a
            // row at one sample index (split at rows and indices, adaptive renders ran 0.97x).
            accel.intersect_coherent(&rays[..m], &mut hits[..m]);
            shade(&rays, &hits[..m], &mut lanes, &mut layers[..m]);
            for (l, &(i, index, keep)) in layers[..m].iter().zip(batch) {
                if keep {
                    sums.add(i, l);
                    if pilot && (index + 1) % adaptive::GROUP as u64 == 0 {
                        sums.end_group(i, adaptive::GROUP, index < half);
                    }
                }
            }
        }
        // Progress: the samples of this tile's pixels inside the window.
        let inside = |i: usize| window.holds(x0 + i as u32 % w, y0 + i as u32 / w);
        let traced: u64 = (0..n)
            .filter(|&i| inside(i))
            .map(|i| count[i].min(last_index).saturating_sub(from[i].max(first_index)))
            .sum();
        bar.inc(traced);
        sums
    };
    // The per-pixel moments of an adaptive render's pilot, summed in the film's order (a
    // resumed film brings those of its blocks).
    if opts.adaptive && film.moments.is_empty() {
        anyhow::ensure!(film.spp == 0, "the film has samples but no pilot moments to continue an adaptive render from");
        film.moments = vec![[0; MOMENTS]; window.area() as usize];
    }
    // Renders the blocks holding sample indices `from..to` of every pixel into `film`. A block's tiles run in parallel, then the film adds them in
    // order. Where an image has fewer than 8 tiles a thread, several blocks share one
    // parallel pass, so threads do not idle at the end of every block waiting for its last
    // tile; the film still adds them block by block, tile by tile, so the bits do not change.
    // False: stopped (by `after_block`, or the time limit).
    // `half`: where the pilot's first half ends (its groups' sums are kept apart).
    let run = |film: &mut Film, after_block: &mut dyn FnMut(&Film) -> bool, from: u64, to: u64, half: u64| -> bool {
        let blocks: Vec<u64> = (from / BLOCK as u64..to.div_ceil(BLOCK as u64)).collect();
        let group = (8 * pool.current_num_threads()).div_ceil(tiles.len().max(1)).clamp(1, MAX_GROUP);
        let mut done = 0;
        while done < blocks.len() {
            if done > 0 && opts.time_limit.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
                return false;
            }
            let pass = &blocks[done..(done + group).min(blocks.len())];
            if let [block] = *pass {
                // One block a pass (an image of 8 tiles a thread or more): each tile is added to
                // the film as soon as it is traced, not after the whole pass, whose sums would
                // be a second film (at 2048x2048, 0.6 GB more, 1.2 GB with the moments). The
                // sums and moments are integers (non-negative, so saturating adds too are
                // exact in any order): the same bits whatever the order.
                let shared = std::sync::Mutex::new(&mut *film);
                pool.install(|| {
                    tiles.par_iter().for_each(|&t| {
                        let p = trace_tile(block..block + 1, t, to, None, 0, half);
                        let mut f = shared.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                        f.merge(&p);
                        add_moments(&mut f.moments, &window, &p);
                    })
                });
                let (b0, b1) = (block * BLOCK as u64, (block + 1) * BLOCK as u64);
                film.spp += (to.min(b1) - first.max(b0)) as u32;
                if !after_block(film) {
                    return false;
                }
                done += 1;
                continue;
            }
            let work: Vec<(u64, (u32, u32, u32))> =
                pass.iter().flat_map(|&b| tiles.iter().map(move |&t| (b, t))).collect();
            let parts: Vec<TileSums> =
                pool.install(|| work.par_iter().map(|&(b, t)| trace_tile(b..b + 1, t, to, None, 0, half)).collect());
            let mut parts = work.iter().zip(&parts).peekable();
            for &block in pass {
                while let Some((_, p)) = parts.next_if(|((b, _), _)| *b == block) {
                    film.merge(p);
                    add_moments(&mut film.moments, &window, p);
                }
                let (b0, b1) = (block * BLOCK as u64, (block + 1) * BLOCK as u64);
                film.spp += (to.min(b1) - first.max(b0)) as u32;
                if !after_block(film) {
                    return false;
                }
            }
            done += pass.len();
        }
        true
    };
    // The whole schedule runs on the pool's threads (FTZ/DAZ set), merges included.
    pool.install(|| {
        // An adaptive render with no count (`spp` = u32::MAX) or a target error chooses its mean
        // after its first block: the most a time limit allows at that block's speed (or the
        // count given), and with a target, the least that its noise predicts to reach the
        // target. A quarter of the mean is the pilot.
        let (mut spp, mut end, mut pilot_end) = (opts.spp, end, pilot_end);
        let mut most = opts.spp;
        let (w, h) = (opts.width, opts.height);
        // Stratified numbers: the pilot's groups overstate its mean's error, which the spread of
        // its halves' means corrects (`adaptive::stratification`); independent ones do not. A
        // film resumed from a radiant before the halves' sums has none for its first samples
        // (all zero, where any pilot's first group is in its first half), so it is not scaled.
        let old_film = film.spp > 0 && film.moments.iter().all(|m| m[6..].iter().all(|&x| x == 0));
        let halves = opts.sampler == SamplerKind::Sobol && !old_film;
        if opts.adaptive && (opts.spp == u32::MAX || opts.target_relmse.is_some()) {
            // The first block keeps its own halves' sums: they are the pilot's if the pilot is
            // this block, and a longer pilot's first half holds the whole block (below).
            if !run(&mut film, &mut after_block, first, first + BLOCK as u64, first + BLOCK as u64 / 2) {
                return;
            }
            if opts.spp == u32::MAX {
                let spent = start.elapsed().as_secs_f64().max(1e-9);
                most = opts.time_limit.map_or(adaptive::MOST_SPP, |limit| adaptive::spp_for_time(BLOCK, spent, limit));
            }
            spp = match opts.target_relmse {
                Some(target) => {
                    let groups = BLOCK / adaptive::GROUP;
                    // Unscaled: a count that errs high gives a longer pilot, whose own estimate
                    // (scaled, below) sets the count again and is the surer for its length
                    // (scaled here, the 48x48 target test reached 0.84 of its target, not 0.90).
                    let v = adaptive::prediction_errors(w, h, &film.moments, groups, false, None);
                    let alloc_v = adaptive::pilot_errors(&film.moments, groups);
                    let pilot_of = |n: u32| adaptive::pilot_spp(n, BLOCK);
                    adaptive::PredictionAllocation::new(w, h, &alloc_v)
                        .spp_for_error(&v, BLOCK, pilot_of, target, most, BLOCK)
                }
                None => most,
            };
            end = first + spp as u64;
            pilot_end = first + adaptive::pilot_spp(spp, BLOCK) as u64;
            // A longer pilot's first half holds the whole first block: its halves' sums become
            // the block's sums (the same fixed-point group means, so the same as if summed so).
            if pilot_end - first >= 2 * BLOCK as u64 {
                film.moments.iter_mut().for_each(|m| {
                    let (all, half) = m.split_at_mut(6);
                    half.copy_from_slice(&all[..3]);
                });
            }
        }
        // A resumed adaptive film continues its pilot, or past it (with its counts) its passes;
        // a resumed uniform one is already past `first`.
        let pilot = part.map_or((pilot_end - first) as u32, |(_, _, p)| p);
        let pilot_from = match (opts.adaptive, film.counts().is_some()) {
            (false, _) => first,
            (true, true) => pilot_end,
            (true, false) => first + film.spp as u64,
        };
        let half = part.map_or(first, |_| 0) + pilot as u64 / 2;
        // The pilot's errors, and a target's prediction from them, as the estimate at the end
        // would compute them again from the same moments (0.3 s a megapixel).
        let (mut pilot_v, mut pilot_pe) = (None, None);
        if run(&mut film, &mut after_block, pilot_from.min(pilot_end), pilot_end, half) && pilot_end < end {
            // A part past the pilot allocates from the whole image's merged pilot.
            let v = adaptive::pilot_errors(&pilot_film.unwrap_or(&film).moments, pilot / adaptive::GROUP);
            // With a target, the whole pilot (more samples than the first block, so more of the
            // rare bright ones) sets the mean again, to the sample: the pixels' counts past the
            // pilot need no whole blocks, and a mean of 48 in blocks of 16 could overshoot by a
            // third.
            if let Some(target) = opts.target_relmse {
                // The stratification scale weighs each pixel by one over its count at the mean
                // it sets: the mean from the pixels weighed alike, then as that mean's counts
                // weigh them, then only upwards until a mean's own counts say it suffices, so
                // the estimate at the end (at those counts) meets the target. Their shape barely
                // moves with the mean: on the boxes it settles in two or three rounds.
                let pe = adaptive::PredictionErrors::new(w, h, &film.moments, pilot / adaptive::GROUP, halves);
                let alloc = adaptive::PredictionAllocation::new(w, h, &v);
                let need = |weights: Option<&[f64]>| {
                    alloc.spp_for_error(&pe.scaled(weights), pilot, |_| pilot, target, most, 1).max(pilot)
                };
                spp = need(None);
                for round in 1..16 {
                    let n = need(Some(&alloc.weights(pilot, spp)));
                    if round > 1 && n <= spp {
                        break;
                    }
                    spp = n;
                }
                // The rounds weigh by the counts before rounding; the estimate at the end, by the
                // whole ones, can come out a hair over the target: a sample more until not.
                let over = |spp: u32| {
                    let counts = adaptive::allocate(w, h, &v, pilot, spp, spp.saturating_mul(adaptive::CAP), 0.0);
                    pe.relmse_at(pilot, &counts) > target
                };
                while spp < most && over(spp) {
                    spp += 1;
                }
                pilot_pe = Some(pe);
            }
            let cap = spp.saturating_mul(adaptive::CAP);
            let need = &adaptive::allocate(opts.width, opts.height, &v, pilot, spp, cap, adaptive::OWN_WEIGHT);
            if pilot_film.is_none() {
                pilot_v = Some(v);
            }
            // Each pixel's count so far: the pilot's, or a resumed film's own.
            let done: Vec<u32> = film.counts().map_or_else(|| vec![pilot; need.len()], <[u32]>::to_vec);
            // The pixels' own counts, in `adaptive::PASSES` passes: pass p takes every pixel
            // from its count after pass p - 1 to `adaptive::pass_count(.., p)`, so wherever a time
            // limit or a stop ends the render, the counts so far keep the allocation's shape.
            // Within a pass each tile traces its span in one task (the sums are exact, so the
            // order does not matter: any stop leaves the bits of its counts). Tiles go the most
            // samples first, so no thread is left with a long tile at the end of a pass, in
            // runs of 64 tiles a thread, after each of which a stop is heard.
            // Without a time limit one pass takes every pixel to its count: the same samples,
            // and 8 passes ran 0.94x its rate on 2 threads (95% interval 0.90-1.03, 21 rounds).
            // A part past the pilot takes its share a..b of the way, in one pass.
            let (passes, share) = match part {
                Some((a, b, p)) => (1, Some((a - p, b - p, opts.spp - p))),
                None => (adaptive::passes(opts), None),
            };
            let count_after = |n: u32, q: u32| match share {
                Some((x0, x1, of)) => adaptive::pass_count(pilot, n, if q == 0 { x0 } else { x1 }, of),
                None => adaptive::pass_count(pilot, n, q, passes),
            };
            'passes: for p in 1..=passes {
                let from: Vec<u32> = need.iter().zip(&done).map(|(&n, &d)| count_after(n, p - 1).max(d)).collect();
                let to: Vec<u32> = need.iter().zip(&from).map(|(&n, &f)| count_after(n, p).max(f)).collect();
                let (from, to) = (&from, &to);
                let last = to.iter().copied().max().unwrap_or(0) as u64;
                // A tile's (first index, end index, samples) in this pass.
                let tile_span = &|&(_, x0, y0): &(u32, u32, u32)| -> (u64, u64, u64) {
                    let px = (y0..(y0 + TILE).min(opts.height)).flat_map(|y| {
                        (x0..(x0 + TILE).min(opts.width)).map(move |x| {
                            let i = (y * opts.width + x) as usize;
                            (from[i] as u64, to[i] as u64)
                        })
                    });
                    let lo = px.clone().map(|(f, _)| f).min().unwrap_or(0);
                    let hi = px.clone().map(|(_, t)| t).max().unwrap_or(0);
                    (lo, hi, px.map(|(f, t)| t - f).sum())
                };
                let mut busy: Vec<(u64, (u32, u32, u32))> =
                    tiles.iter().map(|t| (tile_span(t).2, *t)).filter(|&(work, _)| work > 0).collect();
                busy.sort_by(|a, b| b.0.cmp(&a.0).then(a.1 .0.cmp(&b.1 .0)));
                let busy: Vec<(u32, u32, u32)> = busy.into_iter().map(|(_, t)| t).collect();
                for chunk in busy.chunks(64 * pool.current_num_threads()) {
                    let parts: Vec<TileSums> = pool.install(|| {
                        // One task per tile (not rayon's default runs of several): tiles differ in
                        // work by up to 8x here, and a run of heavy ones left to one thread would
                        // idle the others at the run's end (84% busy on 2 threads, 99.7% with one a
                        // task).
                        chunk
                            .par_iter()
                            .with_max_len(1)
                            .map(|&t| {
                                // One batch stream per 2^16-sample run of the pixels' samples.
                                let run = sampler::SEQUENCE / BLOCK as u64;
                                let (lo, hi, _) = tile_span(&t);
                                let (b0, b1) = (lo / BLOCK as u64, hi.div_ceil(BLOCK as u64));
                                let mut sums = (b0 / run..b1.div_ceil(run)).map(|r| {
                                    let blocks = (r * run).max(b0)..((r + 1) * run).min(b1);
                                    trace_tile(blocks, t, last, Some((from, to)), p - 1, 0)
                                });
                                let mut all = sums.next().expect("a busy tile has a block to trace");
                                sums.for_each(|s| all.absorb(&s));
                                all
                            })
                            .collect()
                    });
                    for part in &parts {
                        film.merge(part);
                    }
                    if !after_block(&film) || opts.time_limit.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
                        break 'passes;
                    }
                }
            }
        }
        // What the render's own samples predict its error to be (for any whole adaptive
        // render, with or without a target): the pilot's (or what of it there is) at each
        // pixel's count, past the pilot the counts that `adaptive::PredictionAllocation`
        // predicts by.
        if opts.adaptive && part.is_none() && !film.moments.is_empty() {
            let measured = if film.counts().is_some() { pilot } else { film.spp };
            let whole = halves && measured == pilot;
            let counts = match film.counts() {
                Some(counts) => {
                    let alloc_v = pilot_v
                        .take()
                        .unwrap_or_else(|| adaptive::pilot_errors(&film.moments, pilot / adaptive::GROUP));
                    adaptive::prediction_counts(w, h, &alloc_v, pilot, spp, counts)
                }
                None => vec![film.spp; film.moments.len()],
            };
            // A target's prediction read the same moments with the same arguments.
            let pe = match pilot_pe.take() {
                Some(pe) if measured == pilot => pe,
                _ => adaptive::PredictionErrors::new(w, h, &film.moments, measured / adaptive::GROUP, whole),
            };
            film.estimated_relmse = Some(pe.relmse_at(measured, &counts));
        }
    });
    bar.finish_and_clear();
    Ok(film)
}

/// Adds a tile's pilot moments (if it kept them) to the window's.
fn add_moments(moments: &mut [Moments], window: &Window, t: &TileSums) {
    for (py, row) in (t.y0..t.y0 + t.h).zip(t.moments.chunks(t.w.max(1) as usize)) {
        for (px, m) in (t.x0..t.x0 + t.w).zip(row) {
            if window.holds(px, py) {
                let d = &mut moments[((py - window.y0) * window.width() + px - window.x0) as usize];
                for k in 0..MOMENTS {
                    d[k] = d[k].saturating_add(m[k]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_adaptive_films_moments_count_against_the_memory_limit() {
        // An image whose uniform film fits half the available memory and whose adaptive one
        // (with its pilot moments and counts, 292 bytes a pixel against 144) does not.
        let pixels = crate::system::available_memory() / 2 / 200;
        let side = (pixels as f64).sqrt() as u32;
        let opts = super::RenderOptions { width: side, height: side, ..Default::default() };
        assert_eq!(super::check_limits(&opts), Ok(()));
        let err = super::check_limits(&super::RenderOptions { adaptive: true, ..opts }).unwrap_err();
        assert!(err.contains("292 bytes a pixel") && err.contains("adaptive pilot's moments"), "{err}");
    }

    #[test]
    fn rates_read_in_millions_or_ones() {
        assert_eq!(super::rate_text(3_178_966.253), "3.18 M samples/s");
        assert_eq!(super::rate_text(548_912.0), "0.549 M samples/s");
        assert_eq!(super::rate_text(12.4), "12 samples/s");
        assert_eq!(super::rate_text(f64::NAN), "- samples/s");
    }
}
