//! `radiant info`: what a scene holds and which backends this build has.

use super::load_scene;
use anyhow::Result;
use clap::Args;
use radiant::accel::embree;
use radiant::light::Lights;
use radiant::scene::CORNELL_BOX_NAME;
use std::io::Write;
use std::path::PathBuf;

#[derive(Args)]
pub struct InfoArgs {
    /// Scene file (TOML); without one, the built-in Cornell box.
    pub scene: Option<PathBuf>,
}

pub fn run(args: InfoArgs) -> Result<()> {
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
    out!("backends:   {}bvh (radiant's own BVH, pure Rust)", if embree::AVAILABLE { "embree (default), " } else { "" });
    print_embree()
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
