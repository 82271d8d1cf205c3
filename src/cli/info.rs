//! `radiant info`: what a scene holds and which backends this build has, or what an image
//! radiant wrote holds and how it was made.

use super::load_scene;
use anyhow::Result;
use clap::Args;
use radiant::accel::embree;
use radiant::image_io;
use radiant::light::Lights;
use radiant::scene::{CORNELL_BOX_NAME, EXR_MAGIC};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct InfoArgs {
    /// Scene file (TOML or Mitsuba XML; without one, the built-in Cornell box), or an EXR image
    /// radiant wrote (its size, layers, samples and header).
    pub scene: Option<PathBuf>,
}

pub fn run(args: InfoArgs) -> Result<()> {
    if let Some(p) = args.scene.as_deref().filter(|p| is_exr(p)) {
        return describe_image(p);
    }
    let scene = load_scene(args.scene.as_deref())?;
    let lights = Lights::new(&scene);
    let b = scene.bounds();
    let name = if args.scene.is_none() { CORNELL_BOX_NAME.to_string() } else { scene.source.clone() };
    out!("scene:      {name}");
    out!("quads:      {}", scene.quads.len());
    out!("triangles:  {}", scene.triangles.len());
    out!("lights:     {} emitting primitives, {} point lights", lights.emitters().len(), lights.points().len());
    if !lights.mirrors().is_empty() {
        out!(
            "mirrors:    {} images of point lights in glossy faces (Phong exponent >= {}): bounces aim at them",
            lights.mirrors().len(),
            radiant::light::mirror::MIN_EXPONENT
        );
    }
    if let Some(lb) = scene.light_box {
        out!("rrf box:    {}", box_text(&lb));
    }
    if let Some(r) = scene.camera_region {
        out!("rrf eyes:   {}, looking into {}", box_text(&r.eye), box_text(&r.target));
    }
    out!("shadows:    {}", shadow_text(&scene));
    out!("materials:  {}", scene.materials.len());
    out!("bounds:     {}", box_text(&b));
    let s = scene.settings;
    out!(
        "render:     {}x{}, {} spp, max depth {}, seed {}, sampler {}, roulette from {}",
        s.width,
        s.height,
        s.spp,
        s.max_depth,
        s.seed,
        s.sampler.name(),
        s.rr_depth
    );
    out!("backends:   {}", backends_text(&scene));
    print_embree()
}

/// Whether the file at `p` starts as an OpenEXR file does (an unreadable one is left to the
/// scene loader, whose error names it).
fn is_exr(p: &Path) -> bool {
    let mut head = [0u8; 4];
    std::fs::File::open(p).and_then(|mut f| f.read_exact(&mut head)).is_ok() && head == EXR_MAGIC
}

/// An image's size, layers (their means, and any pixel that is not finite), samples and
/// radiant's header attributes (how it was rendered).
fn describe_image(path: &Path) -> Result<()> {
    // An image that cannot be read is bad input, as it is for `compare` (exit code 2).
    let img = image_io::read_exr(path).map_err(|e| super::InputError(format!("{e:#}")))?;
    let (w, h) = (img.width, img.height);
    out!("image:      {}", path.display());
    if (w, h) == img.display {
        out!("size:       {w}x{h}");
    } else {
        let (x, y) = img.position;
        out!(
            "size:       {w}x{h}, a crop: pixels {x},{y} to {},{} of a {}x{} image",
            x + w,
            y + h,
            img.display.0,
            img.display.1
        );
    }
    for layer in img.layers() {
        let Some(rgb) = img.rgb(&layer) else { continue };
        let n = (w * h).max(1) as f64;
        let mean = rgb.map(|c| c.iter().map(|&v| v as f64).filter(|v| v.is_finite()).sum::<f64>() / n);
        let bad = (0..w * h).filter(|&i| rgb.iter().any(|c| !c[i].is_finite())).count();
        let name = if layer.is_empty() { "beauty" } else { &layer };
        let bad = if bad > 0 { format!(", {bad} pixels not finite") } else { String::new() };
        out!("layer:      {name:<9} mean {:.6} {:.6} {:.6}{bad}", mean[0], mean[1], mean[2]);
    }
    if let Some(c) = img.channels.get("samples.count") {
        let (lo, hi) = c.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        let mean = c.iter().map(|&v| v as f64).sum::<f64>() / c.len().max(1) as f64;
        out!("samples:    {mean:.2} per pixel on average, {lo} to {hi} (adaptive: samples.count)");
    } else if let Some(spp) = img.attributes.get("radiant:spp") {
        out!("samples:    {spp} per pixel");
    }
    let exact = img.integer_channels.iter().any(|k| k.starts_with("radiant.sum."));
    let state = img.integer_channels.iter().any(|k| k.starts_with("radiant.moment.") || k == "radiant.count");
    match (exact, state) {
        (true, true) => {
            out!("sums:       exact, with an adaptive render's counts and pilot moments (a part, or a checkpoint)")
        }
        (true, false) => out!("sums:       exact (a part that `radiant merge` joins, or a checkpoint)"),
        _ => {}
    }
    let header: Vec<_> = img.attributes.iter().filter_map(|(k, v)| Some((k.strip_prefix("radiant:")?, v))).collect();
    if header.is_empty() {
        out!("header:     no radiant attributes (not an image radiant wrote)");
    }
    for (k, v) in header {
        out!("header:     {k} = {v}");
    }
    Ok(())
}

/// The backends this build has for `scene`, the default marked.
fn backends_text(scene: &radiant::scene::Scene) -> String {
    use radiant::accel::{flat, Backend};
    let default = Backend::default_for(scene);
    let mark = |b: Backend| if b == default { " (default)" } else { "" };
    let pieces = flat::record_count(scene);
    let flat = if !Backend::Flat.takes(scene) {
        format!("flat (not for this scene: {pieces} flat pieces, past {})", flat::MAX_RECORDS)
    } else if flat::vectorised() {
        let default = if default == Backend::Flat { "default; " } else { "" };
        format!("flat ({default}no tree: {pieces} flat pieces, each tested against 16 rays at once)")
    } else {
        format!("flat ({pieces} flat pieces, but this CPU has no AVX2 for its lanes)")
    };
    let embree = if embree::AVAILABLE { format!("embree{}, ", mark(Backend::Embree)) } else { String::new() };
    format!("{flat}, {embree}bvh{} (radiant's own BVH, pure Rust)", mark(Backend::Bvh))
}

/// Which primitives shadow rays toward area lights test (`accel::occluders`).
fn shadow_text(scene: &radiant::scene::Scene) -> String {
    use radiant::accel::occluders;
    let n = scene.prim_count();
    if n > occluders::MAX_PRIMS {
        return format!(
            "rays toward area lights test all {n} primitives (past {} the scene keeps one tree)",
            occluders::MAX_PRIMS
        );
    }
    match n - occluders::blockers(scene).len() {
        0 => format!("rays toward area lights test all {n} primitives (none lies on a plane with the whole scene on one side)"),
        skip => format!(
            "rays toward area lights skip {skip} of {n} primitives (on planes with the whole scene on one side, such as a room's walls: they can block no such ray)"
        ),
    }
}

fn box_text(b: &radiant::geometry::Aabb) -> String {
    let (lo, hi) = (b.min, b.max);
    format!("[{:.6}, {:.6}, {:.6}] to [{:.6}, {:.6}, {:.6}]", lo.x, lo.y, lo.z, hi.x, hi.y, hi.z)
}

#[cfg(has_embree)]
fn print_embree() -> Result<()> {
    match embree::Device::new() {
        Ok(d) => {
            let [p4, p8, p16] = d.native_packets();
            out!(
                "embree:     {} (ISA {}; native packets 4/8/16: {p4}/{p8}/{p16}; --packet auto = {})",
                d.version(),
                embree::selected_isa(),
                d.widest_native_packet()
            );
            out!(
                "bounces:    on the embree backend, bounce and later shadow rays in packets of {} where Embree's own \
                 kernels test every primitive (--no-robust's default), one at a time through radiant's callbacks \
                 (the default); on the flat backend, 16 at a time",
                d.widest_native_packet()
            );
            // What `--no-robust` hands the quads to on this CPU (`EmbreeOptions::quad_mode`).
            let fast = embree::EmbreeOptions { robust: false, ..Default::default() };
            let mode = match fast.quad_mode(d.widest_native_packet()) {
                embree::QuadMode::Native => "Embree's own quads (its AVX-512 kernels)",
                _ => "two Embree triangles each",
            };
            out!(
                "quad test:  on the embree backend radiant's Lagae–Dutré test in Embree's callbacks (the default), with \
                 --no-robust {mode}, and beside triangles, where the quads are at most 64 pieces, the flat test outside \
                 Embree (--quads flat); on the flat backend a parallelogram's plane and edges, any other quad as \
                 Lagae–Dutré's two triangles"
            );
        }
        Err(e) => out!("embree:     unavailable: {e}"),
    }
    Ok(())
}

#[cfg(not(has_embree))]
fn print_embree() -> Result<()> {
    out!("embree:     {}", embree::MISSING);
    Ok(())
}
