//! `radiant converge`: error falls as 1/samples for an unbiased renderer, and the tool's
//! outputs.

use radiant::accel::Backend;
use radiant::converge::{log_log_fit, means, measure, Config};
use radiant::image_io::ExrImage;
use radiant::integrator::Estimator;
use radiant::render::{render, RenderOptions};
use radiant::sampler::SamplerKind;
use radiant::scene::Scene;
use std::process::Command;

/// Slopes of ln(mean relMSE over `runs` seeds) against ln(spp) of `layers`.
fn log_slopes<const N: usize>(
    scene: &Scene,
    reference: &ExrImage,
    opts: &RenderOptions,
    spps: &[u32],
    runs: u32,
    layers: [&str; N],
) -> [f64; N] {
    let configs = [Config {
        backend: Backend::default_available(),
        estimator: Estimator::Mis,
        sampler: opts.sampler,
        packet: 16,
        adaptive: false,
    }];
    let pts = measure(scene, reference, &configs, spps, runs, opts, |_, _| {}).unwrap();
    layers.map(|layer| {
        let m = means(&pts, 0, layer);
        log_log_fit(&m.iter().map(|&(spp, _, e, _)| (spp as f64, e)).collect::<Vec<_>>()).0
    })
}

#[test]
fn relmse_falls_as_one_over_samples_and_bias_flattens_it() {
    // Per sample, not per second (no timing in tests): relMSE ∝ spp^-1 over 1.8 decades
    // (4 to 256 spp) against a 16384-spp reference, whose own error adds ≤ 2% at 256 spp.
    // The direct and indirect layers: the emitted layer's relMSE comes from the handful of
    // pixels on the light's edge and is so skewed across runs (8e-3 to 9.6e-2 at 16 spp over
    // 16 runs) that 4 runs do not estimate its mean.
    // Independent samples: stratified ones converge faster (the next test).
    let scene = Scene::cornell_box();
    let opts = RenderOptions { width: 16, height: 16, sampler: SamplerKind::Independent, ..Default::default() };
    let (acc, _) =
        radiant::accel::build(&scene, &radiant::accel::BuildOptions::new(Backend::default_available())).unwrap();
    let reference =
        ExrImage::from_film(&render(&scene, acc.as_ref(), &RenderOptions { spp: 16384, seed: 5, ..opts }).unwrap());
    let slopes = log_slopes(&scene, &reference, &opts, &[4, 16, 64, 256], 4, ["direct", "indirect"]);
    eprintln!("slopes (direct, indirect) {slopes:?}");
    for s in slopes {
        assert!((s + 1.0).abs() < 0.1, "slopes {slopes:?}");
    }
    // A biased render (paths cut at 2 bounces against the unbounded reference) flattens the
    // indirect layer's curve: its error stops falling.
    let biased = log_slopes(
        &scene,
        &reference,
        &RenderOptions { max_depth: 2, ..opts },
        &[4, 16, 64, 256],
        4,
        ["direct", "indirect"],
    );
    eprintln!("biased slopes {biased:?}");
    assert!(biased[1] > -0.6, "biased indirect slope {} should flatten", biased[1]);
}

#[test]
fn sobol_emitted_and_direct_layers_converge_faster_than_one_over_samples() {
    // Stratified points beat Monte Carlo's spp^-1 where the integrand has few dimensions:
    // the emitted layer (pixel jitter alone) and the direct layer (jitter and a point on the
    // light, then an unstratified light choice that a one-light box does not use). The
    // indirect layer (many more dimensions, padded) must be no worse than spp^-1. Slopes over
    // 16..1024 spp (1.8 decades), 4 seeds each, against a 65536-spp reference.
    let scene = Scene::cornell_box();
    let opts = RenderOptions { width: 16, height: 16, sampler: SamplerKind::Sobol, ..Default::default() };
    let (acc, _) =
        radiant::accel::build(&scene, &radiant::accel::BuildOptions::new(Backend::default_available())).unwrap();
    let reference =
        ExrImage::from_film(&render(&scene, acc.as_ref(), &RenderOptions { spp: 65536, seed: 5, ..opts }).unwrap());
    let s = log_slopes(&scene, &reference, &opts, &[16, 64, 256, 1024], 4, ["emitted", "direct", "indirect"]);
    eprintln!("sobol slopes (emitted, direct, indirect) {s:?}");
    assert!(s[0] <= -1.1 && s[1] <= -1.1, "emitted and direct slopes {s:?} not steeper than -1.1");
    assert!(s[2] <= -0.9, "indirect slope {} flatter than spp^-1", s[2]);
}

#[test]
fn converge_writes_csv_and_chart() {
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_radiant");
    let reference = dir.path().join("ref.exr");
    let ok = Command::new(bin)
        .args(["render", "--resolution", "8x8", "--spp", "256", "-o"])
        .arg(&reference)
        .output()
        .unwrap();
    assert!(ok.status.success());
    let csv = dir.path().join("c.csv");
    let png = dir.path().join("c.png");
    let o = Command::new(bin)
        .args(["converge", "--reference"])
        .arg(&reference)
        .args(["--spp", "1,4", "--estimator", "mis,light", "--backend", "bvh", "--runs", "2", "-o"])
        .arg(&csv)
        .arg("--plot")
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    // 2 configs × 2 spp × 2 runs × 4 layers, plus the header.
    assert_eq!(text.lines().count(), 1 + 2 * 2 * 2 * 4);
    assert!(text.lines().nth(1).unwrap().starts_with("bvh/mis/sobol,bvh,mis,sobol,1,1,0,"), "{text}");
    assert!(png.exists());
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("bvh/mis") && table.contains("bvh/light"), "{table}");
    // Uniform against adaptive: one configuration each, the adaptive ones labelled and
    // marked in the last column.
    let o = Command::new(bin)
        .args(["converge", "--reference"])
        .arg(&reference)
        .args(["--spp", "32", "--adaptive", "off,on", "--backend", "bvh", "--runs", "1", "-o"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 2 * 4, "{text}");
    assert!(rows[..4].iter().all(|r| r.starts_with("bvh/mis/sobol,") && r.ends_with(",off,")), "{text}");
    assert!(rows[4..].iter().all(|r| r.starts_with("bvh/mis/sobol/adaptive,") && r.contains(",on,")), "{text}");
    // The adaptive render's own estimate of its beauty's relMSE, beside the measured one.
    let beauty = rows[4..].iter().find(|r| r.contains(",beauty,")).expect("a beauty row");
    let est: f64 = beauty.rsplit(',').next().unwrap().parse().expect("an estimate");
    assert!(est > 0.0 && est.is_finite(), "{beauty}");
    assert!(rows[4..].iter().filter(|r| !r.contains(",beauty,")).all(|r| r.ends_with(",on,")), "{text}");
    // A missing reference is bad input: exit code 2, one line.
    let o = Command::new(bin).args(["converge", "--reference", "nope.exr", "--spp", "1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.exr"));
}
