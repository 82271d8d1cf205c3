//! Adaptive sampling: the counts spend the budget, the image keeps its bits for any thread
//! count and when split across machines, its mean agrees with a reference's (a z-test over
//! seeds), and it lowers the relative error of equal sample budgets on a scene whose noise is
//! uneven.

mod common;
use common::{backends, SAMPLERS};
use radiant::accel::{self, Backend, BuildOptions};
use radiant::film::Film;
use radiant::image_io::{compare, ExrImage};
use radiant::render::{render, RenderOptions};
use radiant::sampler::SamplerKind;
use radiant::scene::Scene;
use std::process::Command;

fn render_opts(scene: &Scene, backend: Backend, opts: &RenderOptions) -> Film {
    let (acc, _) = accel::build(scene, &BuildOptions::new(backend)).expect("accelerator");
    render(scene, acc.as_ref(), opts).expect("render")
}

fn adaptive(width: u32, height: u32, spp: u32, seed: u64, threads: usize) -> RenderOptions {
    RenderOptions { width, height, spp, seed, threads, adaptive: true, ..Default::default() }
}

#[test]
fn an_adaptive_render_split_across_machines_merges_to_its_bits() {
    use radiant::film::Window;
    use radiant::render::render_part_from;
    let scene = Scene::cornell_box();
    // 40×36 at a mean of 64: a pilot of 16, counts from 16 to 512 that end inside blocks.
    let whole_opts = adaptive(40, 36, 64, 7, 2);
    let top = Window { x0: 0, y0: 0, x1: 40, y1: 20 };
    let bottom = Window { x0: 0, y0: 20, x1: 40, y1: 36 };
    for b in backends() {
        let (acc, _) = accel::build(&scene, &BuildOptions::new(b)).unwrap();
        let whole = render(&scene, acc.as_ref(), &whole_opts).unwrap();
        let part = |range: (u32, u32), crop: Option<Window>, pilot: Option<&Film>| {
            let opts = RenderOptions { adaptive_part: Some(range), crop, ..whole_opts };
            let film = Film::cropped(40, 36, opts.window(), radiant::integrator::LAYERS);
            render_part_from(&scene, acc.as_ref(), &opts, film, pilot, |_| true).unwrap()
        };
        let join = |films: &[Film]| {
            let mut all = films[0].clone();
            films[1..].iter().for_each(|f| all.add_film(f));
            all
        };
        // The pilot split by samples (4 and 12 samples) and merged: one pilot's moments.
        let pilot = join(&[part((0, 4), None, None), part((4, 16), None, None)]);
        assert_eq!((pilot.spp, pilot.counts()), (16, None));
        // Past the pilot, shares of the way to each pixel's count, off block boundaries.
        let split = join(&[pilot.clone(), part((16, 37), None, Some(&pilot)), part((37, 64), None, Some(&pilot))]);
        assert_eq!(split.counts(), whole.counts(), "{b:?}: the split's counts differ");
        assert!(split.sums() == whole.sums(), "{b:?}: split by samples differs from one render");
        // By crops in both phases: each window's pilot part and its part past the pilot.
        let mut by_crop = Film::cropped(40, 36, Window::full(40, 36), radiant::integrator::LAYERS);
        for w in [top, bottom] {
            by_crop.paste(&join(&[part((0, 16), Some(w), None), part((16, 64), Some(w), Some(&pilot))]));
        }
        assert_eq!(by_crop.counts(), whole.counts(), "{b:?}: the crops' counts differ");
        assert!(by_crop.sums() == whole.sums(), "{b:?}: split by crops differs from one render");
        // A part past the pilot without it, or with only a crop of it, is refused.
        let opts = RenderOptions { adaptive_part: Some((16, 64)), ..whole_opts };
        let e =
            render_part_from(&scene, acc.as_ref(), &opts, Film::new(40, 36, radiant::integrator::LAYERS), None, |_| {
                true
            });
        assert!(format!("{:#}", e.unwrap_err()).contains("need the merged pilot"));
        let crop_pilot = part((0, 16), Some(top), None);
        let e = render_part_from(
            &scene,
            acc.as_ref(),
            &opts,
            Film::new(40, 36, radiant::integrator::LAYERS),
            Some(&crop_pilot),
            |_| true,
        );
        assert!(format!("{:#}", e.unwrap_err()).contains("not the whole 40x36 image"));
    }
}

#[test]
fn adaptive_counts_spend_the_budget_and_follow_the_noise() {
    let scene = Scene::cornell_box();
    let film = render_opts(&scene, Backend::Bvh, &adaptive(48, 48, 64, 3, 2));
    let counts = film.counts().expect("an adaptive film has per-pixel counts");
    assert_eq!(counts.iter().map(|&c| c as u64).sum::<u64>(), 64 * 48 * 48, "the budget, exactly");
    assert_eq!(film.spp, 64);
    // The pilot is a quarter: no pixel has fewer; the noisiest have several times the mean.
    assert!(counts.iter().all(|&c| (16..=8 * 64).contains(&c)));
    let max = *counts.iter().max().unwrap();
    let below = counts.iter().filter(|&&c| c < 64).count();
    assert!(max >= 128 && below > 48 * 48 / 4, "max {max}, {below} pixels below the mean");
    assert!(film.beauty().iter().all(|c| c.is_finite()));
}

#[test]
fn adaptive_image_is_bit_identical_for_any_thread_count() {
    let scene = Scene::cornell_box();
    for b in backends() {
        for s in SAMPLERS {
            // 40×36: 9 tiles cut by the image's edge; 64 spp: a pilot block, then counts
            // that end inside blocks.
            let opts = |threads| RenderOptions { sampler: s, ..adaptive(40, 36, 64, 7, threads) };
            let one = render_opts(&scene, b, &opts(1));
            for t in [2, 4] {
                let other = render_opts(&scene, b, &opts(t));
                assert!(one.sums() == other.sums(), "{b:?} {s:?}: 1 and {t} threads differ");
                assert_eq!(one.counts(), other.counts(), "{b:?} {s:?}: counts differ");
            }
        }
    }
}

#[test]
fn a_stopped_adaptive_render_holds_each_pixels_first_samples() {
    // A time limit or a stop ends an adaptive render between runs of tiles of its passes.
    // Stopped after its pilot and two of `PASSES` passes (48×48: 9 tiles, one run a pass),
    // every pixel has its pass-2 count of the full render's allocation, and (Sobol numbers
    // depend on the pixel and the index alone) its sums are a uniform render's at that count.
    use radiant::render::{adaptive, render_from};
    let scene = Scene::cornell_box();
    let (acc, _) = accel::build(&scene, &BuildOptions::new(Backend::Bvh)).expect("accelerator");
    let opts = RenderOptions { time_limit: Some(1e9), ..adaptive(48, 48, 64, 5, 2) };
    let full = render(&scene, acc.as_ref(), &opts).unwrap();
    let untimed = render(&scene, acc.as_ref(), &RenderOptions { time_limit: None, ..opts }).unwrap();
    assert!(full.sums() == untimed.sums() && full.counts() == untimed.counts(), "one pass or PASSES: the same");
    let mut calls = 0;
    let empty = Film::cropped(48, 48, opts.window(), radiant::integrator::LAYERS);
    let stopped = render_from(&scene, acc.as_ref(), &opts, empty, |_| {
        calls += 1;
        calls < 3
    })
    .unwrap();
    assert_eq!(calls, 3, "the pilot's block, then two passes");
    let (want, got) = (full.counts().unwrap(), stopped.counts().expect("per-pixel counts"));
    let pilot = adaptive::pilot_spp(64, 16);
    for (i, (&n, &c)) in want.iter().zip(got).enumerate() {
        assert_eq!(c, adaptive::pass_count(pilot, n, 2, adaptive::PASSES), "pixel {i}: full count {n}");
    }
    assert!(got.iter().any(|&c| c > pilot) && got.iter().zip(want).any(|(c, n)| c < n));
    // Each distinct count of a sample of pixels, against the uniform render at that count.
    let mut checked = std::collections::BTreeSet::new();
    for i in (0..got.len()).step_by(97) {
        if !checked.insert(got[i]) {
            continue;
        }
        let uniform =
            render(&scene, acc.as_ref(), &RenderOptions { spp: got[i], adaptive: false, time_limit: None, ..opts })
                .unwrap();
        for k in (0..got.len()).filter(|&k| got[k] == got[i]) {
            assert_eq!(stopped.sums()[k], uniform.sums()[k], "pixel {k} at {} samples", got[i]);
        }
    }
    assert!(checked.len() >= 3, "counts checked: {checked:?}");
    assert!(stopped.beauty().iter().all(|c| c.is_finite()));
}

#[test]
fn an_adaptive_render_with_a_time_limit_and_no_count_adapts() {
    // No count (u32::MAX, as the command line passes it): the first block's speed sets the
    // mean, a quarter of it the pilot, so the pilot ends inside the limit and the rest is
    // allocated (per-pixel counts), whatever this machine's speed.
    let scene = Scene::cornell_box();
    let (acc, _) = accel::build(&scene, &BuildOptions::new(Backend::Bvh)).expect("accelerator");
    let opts = RenderOptions { spp: u32::MAX, time_limit: Some(0.5), ..adaptive(32, 32, 0, 2, 2) };
    let film = render(&scene, acc.as_ref(), &opts).unwrap();
    let counts = film.counts().expect("past the pilot: per-pixel counts");
    let pilot = *counts.iter().min().unwrap();
    assert!(pilot >= 16 && counts.iter().any(|&c| c > pilot), "counts {pilot}..");
    assert!(film.beauty().iter().all(|c| c.is_finite()));
    // Without a limit, or resumed, there is no count to aim at: refused.
    let e = render(&scene, acc.as_ref(), &RenderOptions { time_limit: None, ..opts }).unwrap_err();
    assert!(format!("{e}").contains("needs a time limit"), "{e}");
}

/// Mean relMSE of `opts`'s beauty against `reference` over `seeds` seeds, and the mean
/// luminance of each seed's image.
fn error_over_seeds(scene: &Scene, opts: &RenderOptions, reference: &ExrImage, seeds: u64) -> (f64, Vec<f64>) {
    let (acc, _) = accel::build(scene, &BuildOptions::new(Backend::Bvh)).expect("accelerator");
    let (mut err, mut means) = (0.0, Vec::new());
    for seed in 0..seeds {
        let film = render(scene, acc.as_ref(), &RenderOptions { seed: 100 + seed, ..*opts }).unwrap();
        let d = compare(&ExrImage::from_film(&film), reference).unwrap();
        err += d.iter().find(|l| l.layer == "beauty").unwrap().rel_mse / seeds as f64;
        let b = film.beauty();
        means.push(b.iter().map(|c| radiant::luminance(*c) as f64).sum::<f64>() / b.len() as f64);
    }
    (err, means)
}

#[test]
fn adaptive_sampling_lowers_the_error_and_keeps_the_mean() {
    // The Cornell box at 32×32: its ceiling is lit only indirectly and is several times
    // noisier, relative to its value, than the floor.
    let scene = Scene::cornell_box();
    let (w, h) = (32, 32);
    let reference = ExrImage::from_film(&render_opts(
        &scene,
        Backend::Bvh,
        &RenderOptions { width: w, height: h, spp: 4096, seed: 9, ..Default::default() },
    ));
    let uniform = RenderOptions { width: w, height: h, spp: 64, ..Default::default() };
    let seeds = 12;
    let (e_uniform, m_uniform) = error_over_seeds(&scene, &uniform, &reference, seeds);
    let (e_adaptive, m_adaptive) =
        error_over_seeds(&scene, &RenderOptions { adaptive: true, ..uniform }, &reference, seeds);
    // Measured: 0.875x the uniform error (the reference's own noise, 1/64 of the uniform
    // render's, is in both). Samples spread the opposite way (∝ 1/√v) give 1.65x, and
    // uniform counts through the same path give the uniform render's bits, 1.0x. The seeds
    // are fixed, so the test is deterministic; 0.92 leaves room for the seeds' noise.
    let ratio = e_adaptive / e_uniform;
    assert!(ratio < 0.92, "adaptive relMSE {e_adaptive:.3e} is {ratio:.3}x the uniform {e_uniform:.3e}");
    // The mean: the image's mean luminance agrees with the reference's. z-test over the 12
    // seeds at |z| < 4 (two-sided significance 6e-5); a count chosen from the samples it
    // averages could bias noisy pixels low.
    let ref_mean = {
        let (r, g, b) = (&reference.channels["R"], &reference.channels["G"], &reference.channels["B"]);
        (0..r.len()).map(|i| radiant::luminance(glam::Vec3A::new(r[i], g[i], b[i])) as f64).sum::<f64>()
            / r.len() as f64
    };
    for (name, m) in [("adaptive", &m_adaptive), ("uniform", &m_uniform)] {
        let mean = m.iter().sum::<f64>() / m.len() as f64;
        let var = m.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m.len() - 1) as f64;
        let z = (mean - ref_mean) / (var / m.len() as f64).sqrt();
        assert!(z.abs() < 4.0, "{name}: image mean {mean:.5} against the reference's {ref_mean:.5}, z = {z:.2}");
    }
}

/// A whole render of `w` × `h` with a target error (and no cap).
fn target_opts(w: u32, h: u32, target: f64) -> RenderOptions {
    RenderOptions {
        width: w,
        height: h,
        spp: u32::MAX,
        adaptive: true,
        target_relmse: Some(target),
        ..Default::default()
    }
}

/// The relMSE that `--target-relmse` renders `opts` of `scene` with seeds 1..=`seeds` reach
/// against a `reference_spp` reference, over the target, one a seed; each render's estimate
/// is checked to be at most the target. The reference's own error is in every measurement,
/// so this errs high.
fn target_renders(scene: &Scene, opts: &RenderOptions, seeds: u64, reference_spp: u32) -> Vec<f64> {
    let backend = Backend::default_available();
    let (w, h, target) = (opts.width, opts.height, opts.target_relmse.expect("a target"));
    let reference = ExrImage::from_film(&render_opts(
        scene,
        backend,
        &RenderOptions { width: w, height: h, spp: reference_spp, seed: 9, ..Default::default() },
    ));
    let (acc, _) = accel::build(scene, &BuildOptions::new(backend)).expect("accelerator");
    let reached: Vec<f64> = (1..=seeds)
        .map(|seed| {
            let film = render(scene, acc.as_ref(), &RenderOptions { seed, ..*opts }).unwrap();
            let est = film.estimated_relmse.expect("a render with a target reports its estimate");
            assert!(est <= target && film.counts().is_some(), "seed {seed}: estimated {est:.3e} at {} spp", film.spp);
            let d = compare(&ExrImage::from_film(&film), &reference).unwrap();
            d.iter().find(|l| l.layer == "beauty").unwrap().rel_mse / target
        })
        .collect();
    eprintln!("--target-relmse {target:e} at {w}x{h} ({:?}): the renders reached {reached:.3?} of it", opts.sampler);
    reached
}

/// The mean of `target_renders` of `scene` at `w` × `h` with the default sampler.
fn target_reached(scene: &Scene, (w, h): (u32, u32), target: f64, seeds: u64, reference_spp: u32) -> f64 {
    let reached = target_renders(scene, &target_opts(w, h, target), seeds, reference_spp);
    reached.iter().sum::<f64>() / reached.len() as f64
}

#[test]
fn a_target_relmse_is_met_where_bright_outliers_hide_from_a_pixels_own_mean() {
    // The glossy box lit by a point light: its indirect light comes in rare bright samples,
    // and a pixel's own mean rises with them, so errors relative to it come out low. At this
    // size and target, the chosen means (64–128 spp) reached 0.85–1.01 of the target against
    // an 8192-spp reference (4 seeds); errors relative to each pixel's own mean reached 1.24–1.40.
    // With the prediction at counts without each pixel's own error
    // (`adaptive::PredictionAllocation::spp_for_error`) these 4 seeds reach 0.795 on average, 0.968 before.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell_glossy_point.toml");
    let scene = Scene::load(&path).unwrap();
    let (w, h, target) = (32, 32, 5e-3);
    // The seeds are fixed, so the test is deterministic; 1.1 leaves room for their noise, and
    // the own-mean errors (1.33 of the target on average) fail it.
    let reached = target_reached(&scene, (w, h), target, 4, 4096);
    assert!((0.5..=1.1).contains(&reached), "mean relMSE {reached:.3} of the target {target:.1e}");
    let opts = target_opts(w, h, target);
    let (acc, _) = accel::build(&scene, &BuildOptions::new(Backend::default_available())).expect("accelerator");
    // The count is chosen from exact sums, so the image is bit-identical for any thread count.
    let [one, two] =
        [1, 2].map(|threads| render(&scene, acc.as_ref(), &RenderOptions { seed: 1, threads, ..opts }).unwrap());
    assert_eq!((one.spp, one.counts()), (two.spp, two.counts()), "the same counts on 1 and 2 threads");
    assert!(one.sums() == two.sums(), "the same sums on 1 and 2 threads");
    // Without a count, resumed or as a part: refused (the count comes from the first samples).
    let mut started = Film::cropped(w, h, radiant::film::Window::full(w, h), radiant::integrator::LAYERS);
    started.spp = 16;
    let e = radiant::render::render_part_from(&scene, acc.as_ref(), &opts, started, None, |_| true).unwrap_err();
    assert!(format!("{e}").contains("cannot be resumed"), "{e}");
    let part = RenderOptions { spp: 64, adaptive_part: Some((0, 16)), ..opts };
    let e = render(&scene, acc.as_ref(), &part).unwrap_err();
    assert!(format!("{e}").contains("not a part or a resumed one"), "{e}");
}

#[test]
fn a_target_relmse_with_sobol_points_is_met_without_samples_to_spare() {
    // The built-in box, whose Sobol means' error falls faster than one over the count: its
    // pilot's 4-sample groups, taken as independent, overstate its error 1.4–1.7×. With the
    // halves' scale (`adaptive::stratification`) switched off these renders reached 0.646 of
    // the target, with it 0.904, 0.924 with the mean chosen to the sample, and 0.850 with the
    // prediction at counts without each pixel's own error.
    let reached = target_reached(&Scene::cornell_box(), (48, 48), 5e-4, 4, 4096);
    assert!((0.75..=1.1).contains(&reached), "mean relMSE {reached:.3} of the target 5e-4");
}

#[test]
fn a_target_relmse_with_independent_numbers_is_met_by_every_render() {
    // Independent numbers have no stratification to spare, so the estimate must not err low.
    // Predicted at each render's own counts, it did: a pixel whose pilot error came out low
    // got fewer samples, and its low error then predicted its share too. So 2 of these 4
    // seeds went over the target (1.078 and 1.063), and with a pixel's own error weighing 4
    // in its count (`adaptive::OWN_WEIGHT`) 3 did (up to 1.035). Predicted at counts that
    // leave each pixel's own error out: 0.875-0.956.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/mitsuba_cornell_box.toml");
    let opts = RenderOptions { sampler: SamplerKind::Independent, ..target_opts(64, 64, 4e-3) };
    for (seed, reached) in target_renders(&Scene::load(&path).unwrap(), &opts, 4, 4096).iter().enumerate() {
        assert!(*reached <= 1.0, "seed {}: relMSE {reached:.3} of the target 4e-3", seed + 1);
    }
}

#[test]
fn a_pilot_of_one_block_scales_its_estimate_by_its_halves() {
    // A target that a few dozen samples reach gives a pilot of one 16-sample block. Its two
    // halves of 8 samples scale its estimate as a longer pilot's halves do
    // (`adaptive::stratification`); before, the block was summed as one half (its count was
    // not known yet) and its estimate was not scaled.
    use radiant::render::adaptive::{pilot_errors, predicted_relmse, prediction_counts, prediction_errors, GROUP};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/mitsuba_cornell_box.toml");
    let scene = Scene::load(&path).unwrap();
    let (acc, _) = accel::build(&scene, &BuildOptions::new(Backend::default_available())).expect("accelerator");
    let (w, h) = (64, 64);
    let film = render(&scene, acc.as_ref(), &target_opts(w, h, 4.5e-3)).unwrap();
    assert_eq!(radiant::render::adaptive::pilot_spp(film.spp, 16), 16, "a pilot of one block: {} spp", film.spp);
    let counts = film.counts().expect("adaptive counts");
    let counts = prediction_counts(w, h, &pilot_errors(&film.moments, 16 / GROUP), 16, film.spp, counts);
    let estimate = |halves| {
        predicted_relmse(&prediction_errors(w, h, &film.moments, 16 / GROUP, halves, Some(&counts)), 16, &counts)
    };
    let (scaled, unscaled) = (estimate(true), estimate(false));
    assert_eq!(film.estimated_relmse, Some(scaled));
    assert!(scaled < 0.98 * unscaled, "the halves scale the estimate: {scaled:.4e} against {unscaled:.4e}");
}

#[test]
fn a_loose_target_relmse_is_met_from_a_pilot_of_one_block() {
    // A target a few dozen samples reach has a one-block pilot, whose estimate the halves
    // scale (above): it must still be met. These renders chose 45-47 spp and reached 0.811 of
    // the target (the reference's own error is about 2% of it; 48 spp and 0.722 with the mean
    // in whole blocks), and 0.718 since the own weight of 4 and the prediction without it.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/mitsuba_cornell_box.toml");
    let reached = target_reached(&Scene::load(&path).unwrap(), (128, 128), 4.5e-3, 4, 2048);
    assert!((0.6..=1.1).contains(&reached), "mean relMSE {reached:.3} of the target 4.5e-3");
}

fn radiant_cli(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_radiant")).args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn adaptive_exr_holds_the_counts_and_refuses_parts_without_a_mean() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.exr");
    let out_s = out.to_str().unwrap();
    let (code, err) =
        radiant_cli(&["render", "--resolution", "32x32", "--spp", "32", "--adaptive", "--backend", "bvh", "-o", out_s]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains(" samples a pixel, 32 on average; estimated relMSE "), "the counts' range is reported: {err}");
    let img = radiant::image_io::read_exr(&out).unwrap();
    assert_eq!(img.attributes.get("radiant:adaptive").map(String::as_str), Some("on"));
    let est: f64 = img.attributes["radiant:estimated_relmse"].parse().unwrap();
    assert!(est > 0.0 && est < 1.0, "{est}");
    let counts = &img.channels["samples.count"];
    assert_eq!(counts.iter().map(|&c| c as u64).sum::<u64>(), 32 * 32 * 32);
    assert!(counts.iter().all(|&c| c >= 16.0 && c.fract() == 0.0));
    // The beauty is still the sum of the layers (each pixel over its own count).
    let (b, parts) = (&img.channels["R"], ["emitted.R", "direct.R", "indirect.R"].map(|k| &img.channels[k]));
    for i in 0..b.len() {
        let sum = parts[0][i] + parts[1][i] + parts[2][i];
        assert!((sum - b[i]).abs() <= 4.0 * f32::EPSILON * b[i].abs().max(1e-30), "pixel {i}");
    }
    assert!(!dir.path().join("a.exr.checkpoint").exists());
    // A time limit it does not reach leaves the image as it is.
    let timed = dir.path().join("t.exr");
    let args = ["--resolution", "32x32", "--spp", "32", "--adaptive", "--time-limit", "600", "--backend", "bvh"];
    let (code, err) = radiant_cli(&[&["render"][..], &args, &["-o", timed.to_str().unwrap()]].concat());
    assert_eq!(code, Some(0), "{err}");
    let t = radiant::image_io::read_exr(&timed).unwrap();
    assert_eq!(t.channels["samples.count"], img.channels["samples.count"]);
    assert_eq!(t.channels["R"], img.channels["R"]);
    // A crop without a share, a share without the mean: refused (parts: the next test).
    for extra in [["--crop", "0,0,8,8"], ["--samples", "0..16"]] {
        let mut args = vec!["render", "--resolution", "32x32", "--adaptive", "--backend", "bvh", "-o", out_s];
        args.extend(extra);
        if extra[0] != "--samples" {
            args.extend(["--spp", "32"]);
        }
        let (code, err) = radiant_cli(&args);
        assert_eq!(code, Some(2), "{extra:?}: {err}");
        assert!(err.contains("--adaptive") && err.contains(extra[0]), "{extra:?}: {err}");
    }
}

#[test]
fn target_relmse_on_the_command_line_records_its_estimate_and_says_what_capped_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.exr");
    let base = ["render", "--resolution", "16x16", "--backend", "bvh", "-o", out.to_str().unwrap()];
    // A target no 32 spp reach: the cap holds, and the note says so.
    let (code, err) = radiant_cli(&[&base[..], &["--target-relmse", "1e-9", "--spp", "32"]].concat());
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("target relMSE 1.000e-9: estimated ") && err.contains("at a mean of 32 spp"), "{err}");
    assert!(err.contains("the target needs more samples: --spp 32 caps the mean"), "{err}");
    let img = radiant::image_io::read_exr(&out).unwrap();
    assert_eq!(img.attributes.get("radiant:adaptive").map(String::as_str), Some("on"), "implies --adaptive");
    assert_eq!(img.attributes.get("radiant:target_relmse").map(String::as_str), Some("1e-9"));
    let est: f64 = img.attributes["radiant:estimated_relmse"].parse().unwrap();
    assert!(est > 1e-9 && est.is_finite(), "{est}");
    assert_eq!(img.channels["samples.count"].iter().map(|&c| c as u64).sum::<u64>(), 32 * 16 * 16);
    assert!(!dir.path().join("t.exr.checkpoint").exists(), "not resumable, so no checkpoint");
    // A reachable one: no note that it needs more (only that so small an image's estimate is rough).
    let (code, err) = radiant_cli(&[&base[..], &["--target-relmse", "0.05"]].concat());
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("target relMSE 5.000e-2: estimated ") && !err.contains("needs more samples"), "{err}");
    assert!(err.contains("note: an estimate over 256 pixels is rough"), "{err}");
    // Not resumed, not a part, not a crop; a positive number.
    for extra in [&["--resume"][..], &["--samples", "0..16"], &["--crop", "0,0,8,8"], &[]] {
        let value = if extra.is_empty() { "0" } else { "1e-3" };
        let (code, err) = radiant_cli(&[&base[..], &["--target-relmse", value], extra].concat());
        assert_eq!(code, Some(2), "{extra:?}: {err}");
        assert!(err.contains("--target-relmse"), "{extra:?}: {err}");
    }
}

#[test]
fn the_farm_recipe_for_adaptive_renders_gives_the_whole_renders_image() {
    // README, "Adaptive renders on a farm": the pilot's parts, their merge, the parts past it
    // allocated from the merged pilot, and the final merge.
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let common = ["--resolution", "40x36", "--seed", "4", "--spp", "64", "--adaptive", "--backend", "bvh"];
    let run = |args: &[&str]| radiant_cli(&[&["render"][..], &common, args].concat());
    assert_eq!(run(&["-o", &p("whole.exr")]).0, Some(0));
    for (range, out) in [("0..8", "p0.exr"), ("8..16", "p1.exr")] {
        let (code, err) = run(&["--samples", range, "-o", &p(out)]);
        assert_eq!(code, Some(0), "{err}");
    }
    let (code, err) = radiant_cli(&["merge", &p("p0.exr"), &p("p1.exr"), "-o", &p("pilot.exr")]);
    assert_eq!(code, Some(0), "{err}");
    for (range, out) in [("16..40", "a.exr"), ("40..64", "b.exr")] {
        let (code, err) = run(&["--samples", range, "--pilot", &p("pilot.exr"), "-o", &p(out)]);
        assert_eq!(code, Some(0), "{err}");
    }
    let (code, err) =
        radiant_cli(&["merge", &p("pilot.exr"), &p("a.exr"), &p("b.exr"), "--samples", "0..64", "-o", &p("final.exr")]);
    assert_eq!(code, Some(0), "{err}");
    let (whole, merged) = (
        radiant::image_io::read_exr(&dir.path().join("whole.exr")).unwrap(),
        radiant::image_io::read_exr(&dir.path().join("final.exr")).unwrap(),
    );
    for (name, values) in &whole.channels {
        assert!(merged.channels.get(name) == Some(values), "channel {name} differs from the whole render's");
    }
    assert!(whole.channels.contains_key("samples.count"));
    // What a farm gets wrong is refused with the file or the range: a share across the
    // pilot's end, a part past it without the pilot or with another render's, a missing part.
    let refusals: [(&[&str], &str); 4] = [
        (&["--samples", "8..24"], "crosses the end of the pilot (sample 16"),
        (&["--samples", "16..40"], "give the merged pilot with --pilot"),
        (&["--samples", "16..40", "--pilot", &p("p0.exr")], "not the whole pilot (samples 0..16)"),
        (
            &["--samples", "16..40", "--pilot", &p("pilot.exr"), "--max-depth", "3"],
            "made with max_depth = 0, this render has 3",
        ),
    ];
    for (args, want) in refusals {
        let (code, err) = run(&[args, &["-o", &p("x.exr")]].concat());
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let (code, err) = radiant_cli(&["merge", &p("pilot.exr"), &p("a.exr"), "--samples", "0..64", "-o", &p("x.exr")]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("samples 40..64 are missing"), "{err}");
}
