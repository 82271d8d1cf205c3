//! Radiance regression functions (Ren et al. 2013): for a fixed scene lit by one moving point
//! light, small neural networks map a surface point's attributes and the light's position to
//! the indirect radiance leaving the point toward the viewer. Training data is radiant's own
//! `indirect` layer (`PathTracer::li` on camera rays); direct light stays exact (a shadow ray).
//!
//! The input space is partitioned per object (each planar quad; each material's triangles) by
//! a kd-tree over the sample positions with midpoint splits; a leaf is split only while its
//! network misses the error target, and each leaf takes the smallest network that meets it.

pub mod mlp;

use crate::accel::Intersector;
use crate::camera::{Camera, CameraDesc};
use crate::geometry::{offset_origin, Aabb, Hit, Ray};
use crate::integrator::{point_light, Layers, PathTracer};
use crate::light::Lights;
use crate::rng::Rng;
use crate::sampler::Sampler;
use crate::scene::{CameraRegion, Scene};
use crate::Color;
use glam::Vec3A;
use mlp::{train_lm, weight_count, Mlp};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The model file's format tag and version; a file of another version is refused. Version 3:
/// the scene hash is taken over the geometry's float bits (version 2 hashed its text).
pub const FORMAT: &str = "radiant-rrf";
pub const VERSION: u32 = 3;
/// Per-sample inputs: position x, view direction v, light position l, shading normal n. The
/// paper's BRDF parameters are constant inside an object (each leaf is one material), so as
/// inputs they carry nothing and are left out.
pub const FEATURES: usize = 12;
/// Hidden layer sizes tried per leaf, smallest first: the first that meets the target wins.
pub const HIDDEN: [[usize; 2]; 3] = [[5, 3], [10, 5], [20, 10]];
/// Training samples per weight (the paper's 8–10×).
pub const SAMPLES_PER_WEIGHT: usize = 10;

#[derive(Clone, Copy, Debug)]
pub struct TrainConfig {
    /// Light positions, a Latin hypercube in the scene's light box.
    pub lights: usize,
    /// Camera-ray points per light position.
    pub points: usize,
    /// Paths per point for its indirect radiance.
    pub paths: u32,
    /// Relative RMS validation error (noise removed) a leaf must reach.
    pub target: f64,
    /// Deepest kd-tree split.
    pub max_depth: u32,
    pub seed: u64,
    /// Levenberg–Marquardt iterations per network at most.
    pub max_iter: usize,
    /// Path depth bound of the indirect estimate (0 = Russian roulette only).
    pub path_depth: u32,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            lights: 64,
            points: 1000,
            paths: 512,
            target: 0.05,
            max_depth: 6,
            seed: 1,
            max_iter: 60,
            path_depth: 0,
        }
    }
}

/// One training sample: inputs, the estimated indirect radiance and the variance of that
/// estimate (its noise, which no network can fit).
#[derive(Clone, Debug)]
pub struct Sample {
    pub prim: u32,
    /// Seen from the side its geometric normal points to.
    pub front: bool,
    pub x: [f64; FEATURES],
    pub y: [f64; 3],
    pub noise: [f64; 3],
}

/// Inputs kept by a leaf and their map to [−1, 1].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Scaler {
    pub dims: Vec<usize>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl Scaler {
    fn fit(samples: &[&Sample]) -> Scaler {
        let (mut dims, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
        for d in 0..FEATURES {
            let (a, b) =
                samples.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| (a.min(s.x[d]), b.max(s.x[d])));
            // A constant input (a planar object's normal) carries nothing: drop it.
            if b - a > 1e-6 * (a.abs() + b.abs()).max(1e-6) {
                dims.push(d);
                lo.push(a);
                hi.push(b);
            }
        }
        Scaler { dims, lo, hi }
    }

    fn apply_f32(&self, x: &[f64; FEATURES], out: &mut [f32; FEATURES]) -> usize {
        for (k, (&d, (lo, hi))) in self.dims.iter().zip(self.lo.iter().zip(&self.hi)).enumerate() {
            out[k] = (2.0 * (x[d] - lo) / (hi - lo) - 1.0) as f32;
        }
        self.dims.len()
    }

    fn apply(&self, x: &[f64; FEATURES], out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.dims
                .iter()
                .zip(self.lo.iter().zip(&self.hi))
                .map(|(&d, (lo, hi))| 2.0 * (x[d] - lo) / (hi - lo) - 1.0),
        );
    }
}

/// A kd-tree leaf: a network with its input and output scaling, or nothing (zero indirect).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Leaf {
    pub net: Option<Mlp>,
    pub scaler: Scaler,
    /// Outputs are radiance divided by these (per channel RMS of the targets).
    pub out_scale: [f64; 3],
    pub samples: usize,
    /// Relative RMS validation error with the targets' noise removed, and with it.
    pub rel_error: f64,
    pub rel_error_raw: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Node {
    Split { axis: usize, at: f64, lo: u32, hi: u32 },
    Leaf(Leaf),
}

/// The kd-tree of one object; node 0 is the root.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Tree {
    pub object: String,
    pub nodes: Vec<Node>,
    /// The sides its samples saw (front: where the geometric normal points, back). A side
    /// never seen has no data at all (a wall's outside, from a camera outside the region): its
    /// indirect light is zero rather than a network's extrapolation across the surface.
    pub sides: [bool; 2],
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Model {
    pub format: String,
    pub version: u32,
    pub radiant_version: String,
    /// `Scene::world_hash` of the scene it was trained on (everything but the camera), in hex.
    pub scene_hash: String,
    /// The point light's intensity it was trained with (radiance scales linearly with it).
    pub intensity: [f32; 3],
    pub light_min: [f32; 3],
    pub light_max: [f32; 3],
    /// The cameras it was trained through: the scene's `[rrf]` camera region (eye box and
    /// target box: min, max, min, max), or `None` for the scene's camera alone, `camera`.
    pub camera_region: Option<[[f32; 3]; 4]>,
    pub camera: CameraTrained,
    pub trees: Vec<Tree>,
    /// Tree index per primitive, or `u32::MAX` (never seen in training: no indirect light).
    pub prim_tree: Vec<u32>,
    pub training: TrainingStats,
}

/// The scene camera at training time: where a model without a camera region is right.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CameraTrained {
    pub position: [f32; 3],
    pub look_at: [f32; 3],
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct TrainingStats {
    pub lights: usize,
    pub points_per_light: usize,
    pub paths_per_point: u32,
    pub samples: usize,
    pub target: f64,
    /// Mean over samples of the target's noise variance over its mean square (signal).
    pub noise_to_signal: f64,
    pub sampling_seconds: f64,
    pub training_seconds: f64,
}

impl Model {
    pub fn networks(&self) -> usize {
        self.leaves().filter(|l| l.net.is_some()).count()
    }

    pub fn weights(&self) -> usize {
        self.leaves().filter_map(|l| l.net.as_ref()).map(|n| n.weights.len()).sum()
    }

    pub fn leaves(&self) -> impl Iterator<Item = &Leaf> {
        self.trees.iter().flat_map(|t| t.nodes.iter()).filter_map(|n| match n {
            Node::Leaf(l) => Some(l),
            Node::Split { .. } => None,
        })
    }

    /// Checks that the model belongs to `scene`.
    pub fn check(&self, scene: &Scene) -> Result<(), String> {
        if self.format != FORMAT || self.version != VERSION {
            return Err(format!(
                "is a {} version {} file; this radiant reads {FORMAT} version {VERSION}",
                self.format, self.version
            ));
        }
        let hash = format!("{:016x}", scene.world_hash());
        if self.scene_hash != hash {
            return Err(format!(
                "was trained on another scene (scene hash {} , this scene {hash}): retrain it with `radiant rrf train`",
                self.scene_hash
            ));
        }
        if self.prim_tree.len() != scene.prim_count() {
            return Err("has another primitive count than the scene".into());
        }
        self.validate()
    }

    /// The cameras it was trained through, as a region (`None`: the scene camera alone).
    pub fn region(&self) -> Option<CameraRegion> {
        self.camera_region.map(|[a, b, c, d]| CameraRegion {
            eye: Aabb { min: a.into(), max: b.into() },
            target: Aabb { min: c.into(), max: d.into() },
        })
    }

    /// Why `camera` may render badly with this model (outside the cameras it was trained
    /// through), or `None`.
    pub fn camera_warning(&self, camera: &CameraDesc) -> Option<String> {
        let v = |a: [f32; 3]| format!("({}, {}, {})", a[0], a[1], a[2]);
        let this = format!("the camera at {} looking at {}", v(camera.position.into()), v(camera.look_at.into()));
        match self.region() {
            Some(r) if !r.contains(camera) => Some(format!(
                "{this} is outside the cameras the model was trained through (eye in {} to {}, looking into {} to {}): expect large errors",
                v(r.eye.min.into()),
                v(r.eye.max.into()),
                v(r.target.min.into()),
                v(r.target.max.into())
            )),
            None if (camera.position.to_array(), camera.look_at.to_array()) != (self.camera.position, self.camera.look_at) => {
                Some(format!(
                    "{this} is not the one camera the model was trained through (at {} looking at {}): expect errors where the view differs (an [rrf] camera region trains for walkthroughs)",
                    v(self.camera.position),
                    v(self.camera.look_at)
                ))
            }
            _ => None,
        }
    }

    /// Checks the structure a file could get wrong, so that rendering cannot index out of
    /// bounds or loop: children after their parent, networks whose weights fit their sizes,
    /// scalers that match the network's inputs.
    pub fn validate(&self) -> Result<(), String> {
        for (ti, tree) in self.trees.iter().enumerate() {
            if tree.nodes.is_empty() {
                return Err(format!("tree {ti} ({}) has no nodes", tree.object));
            }
            for (i, node) in tree.nodes.iter().enumerate() {
                let bad = |m: String| Err(format!("tree {ti} ({}) node {i}: {m}", tree.object));
                match node {
                    Node::Split { axis, at, lo, hi } => {
                        let ok = |c: u32| (c as usize) > i && (c as usize) < tree.nodes.len();
                        if *axis >= 3 || !at.is_finite() || !ok(*lo) || !ok(*hi) {
                            return bad(format!("a split on axis {axis} at {at} to nodes {lo}, {hi} is not valid"));
                        }
                    }
                    Node::Leaf(leaf) => {
                        let sc = &leaf.scaler;
                        if sc.lo.len() != sc.dims.len()
                            || sc.hi.len() != sc.dims.len()
                            || sc.dims.iter().any(|&d| d >= FEATURES)
                            || sc.lo.iter().chain(&sc.hi).any(|v| !v.is_finite())
                            || leaf.out_scale.iter().any(|v| !v.is_finite())
                        {
                            return bad("its input or output scaling is not valid".into());
                        }
                        if let Some(net) = &leaf.net {
                            let s = &net.sizes;
                            if s.len() < 2
                                || s.iter().any(|&n| n == 0 || n > 32)
                                || s[0] != sc.dims.len()
                                || s[s.len() - 1] != 3
                                || net.weights.len() != weight_count(s)
                                || net.weights.iter().any(|w| !w.is_finite())
                            {
                                return bad(format!("its network {s:?} does not fit its weights or inputs"));
                            }
                        }
                    }
                }
            }
        }
        if let Some(&t) = self.prim_tree.iter().find(|&&t| t != u32::MAX && t as usize >= self.trees.len()) {
            return Err(format!("names tree {t} of {}", self.trees.len()));
        }
        Ok(())
    }

    /// Indirect radiance toward the viewer for the sample inputs `x` on `prim`, seen from its
    /// `front` (where the geometric normal points) or its back.
    pub fn eval(&self, prim: u32, front: bool, x: &[f64; FEATURES]) -> Color {
        let Some(&t) = self.prim_tree.get(prim as usize) else { return Color::ZERO };
        let Some(tree) = self.trees.get(t as usize) else { return Color::ZERO };
        if !tree.sides[usize::from(!front)] {
            return Color::ZERO;
        }
        let mut i = 0usize;
        loop {
            match &tree.nodes[i] {
                Node::Split { axis, at, lo, hi } => i = if x[*axis] < *at { *lo as usize } else { *hi as usize },
                Node::Leaf(leaf) => {
                    let Some(net) = &leaf.net else { return Color::ZERO };
                    let mut input = [0.0f32; FEATURES];
                    let n = leaf.scaler.apply_f32(x, &mut input);
                    let mut y = [0.0f32; 3];
                    net.eval_f32(&input[..n], &mut y);
                    // Radiance is never negative; the network's linear output can be.
                    let c = |k: usize| (y[k] as f64 * leaf.out_scale[k]).max(0.0) as f32;
                    return Color::new(c(0), c(1), c(2));
                }
            }
        }
    }
}

/// The scene's one point light, or why the scene does not fit radiance regression.
pub fn check_scene(scene: &Scene) -> Result<(), String> {
    if scene.point_lights.len() != 1 {
        return Err(format!(
            "radiance regression needs exactly one point light ([[point_lights]]); the scene has {}",
            scene.point_lights.len()
        ));
    }
    let emitting = (0..scene.prim_count() as u32).filter(|&p| scene.material(p).emission.max_element() > 0.0).count();
    if emitting > 0 {
        return Err(format!(
            "radiance regression models one moving point light; the scene also has {emitting} emitting primitives (remove their emission)"
        ));
    }
    Ok(())
}

/// The scene with its point light moved to `p`.
pub fn with_light(scene: &Scene, p: Vec3A) -> Scene {
    let mut s = scene.clone();
    if let Some(l) = s.point_lights.first_mut() {
        l.position = p;
    }
    s
}

/// The tree of a primitive: each quad is its own object (a planar piece), a material's
/// triangles form one (a mesh).
fn object_of(scene: &Scene, prim: u32) -> (u64, String) {
    if (prim as usize) < scene.quads.len() {
        (prim as u64, format!("quad {prim}"))
    } else {
        let m = scene.material(prim);
        (1 << 40 | prim_material(scene, prim) as u64, format!("triangles of '{}'", m.name))
    }
}

fn prim_material(scene: &Scene, prim: u32) -> u32 {
    let p = prim as usize;
    if p < scene.quads.len() {
        scene.quad_materials[p]
    } else {
        scene.triangle_materials[p - scene.quads.len()]
    }
}

/// The inputs of a shading point: x, v (toward the viewer), l, n (facing v).
pub fn features(x: Vec3A, v: Vec3A, light: Vec3A, n: Vec3A) -> [f64; FEATURES] {
    let mut f = [0.0; FEATURES];
    for (i, c) in [x, v, light, n].iter().enumerate() {
        f[3 * i] = c.x as f64;
        f[3 * i + 1] = c.y as f64;
        f[3 * i + 2] = c.z as f64;
    }
    f
}

/// Light positions: a Latin hypercube of `n` points in `b` (one per stratum along each axis).
pub fn latin_hypercube(b: &Aabb, n: usize, rng: &mut Rng) -> Vec<Vec3A> {
    let mut axes: Vec<Vec<f32>> = Vec::new();
    for _ in 0..3 {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = ((rng.next_f32() * (i + 1) as f32) as usize).min(i);
            perm.swap(i, j);
        }
        axes.push(perm.iter().map(|&k| (k as f32 + rng.next_f32()) / n as f32).collect());
    }
    (0..n).map(|i| b.min + (b.max - b.min) * Vec3A::new(axes[0][i], axes[1][i], axes[2][i])).collect()
}

/// Training cameras, one per light position: a Latin hypercube over the eye box and the
/// target box together (6-D; with the light's own 3-D hypercube, drawn with independent
/// permutations, the pairs form a 9-D Latin hypercube over light and camera), or the scene's
/// camera for all when there is no region. Up and field of view are the scene camera's; a draw
/// whose view would be degenerate (along up, or onto its own eye) looks at the target box's
/// centre instead.
pub fn training_cameras(scene: &Scene, n: usize, rng: &mut Rng) -> Vec<CameraDesc> {
    let Some(r) = scene.camera_region else { return vec![scene.camera; n] };
    let eyes = latin_hypercube(&r.eye, n, rng);
    let targets = latin_hypercube(&r.target, n, rng);
    let up = scene.camera.up.normalize();
    let fine = |e: Vec3A, t: Vec3A| (t - e).length_squared() > 0.0 && (t - e).normalize().cross(up).length() > 1e-3;
    eyes.into_iter()
        .zip(targets)
        .map(|(position, t)| {
            let look_at = if fine(position, t) { t } else { (r.target.min + r.target.max) * 0.5 };
            CameraDesc { position, look_at, ..scene.camera }
        })
        .collect()
}

/// Training samples: for each light position, camera rays of its camera through random points
/// of the image (so samples fall where the images have pixels), and the mean of `paths`
/// indirect estimates at each hit.
pub fn gather(
    scene: &Scene,
    accel: &dyn Intersector,
    lights: &[Vec3A],
    cameras: &[CameraDesc],
    cfg: &TrainConfig,
    progress: &(dyn Fn() + Sync),
) -> Vec<Sample> {
    let (w, h) = (scene.settings.width, scene.settings.height);
    let mut tracer = PathTracer::new(scene, cfg.path_depth);
    tracer.rr_depth = Some(3);
    let per_light: Vec<Vec<Sample>> = lights
        .par_iter()
        .enumerate()
        .map(|(li, &l)| {
            crate::accel::embree::enable_ftz_daz();
            let camera = Camera::new(&cameras[li], w, h);
            let lit = with_light(scene, l);
            let lights = Lights::new(&lit);
            let mut rng = Rng::for_stream(cfg.seed, li as u32, u32::MAX);
            let mut out = Vec::with_capacity(cfg.points);
            for _ in 0..cfg.points {
                let ray = camera.ray(rng.next_f32() * w as f32, rng.next_f32() * h as f32);
                let Some(hit) = accel.intersect(&ray, 0.0, f32::INFINITY) else { continue };
                let (mut sum, mut sq) = ([0.0f64; 3], [0.0f64; 3]);
                for _ in 0..cfg.paths {
                    let ind = tracer.li(&lit, &lights, accel, ray, Some(hit), &mut Sampler::Independent(&mut rng))[2];
                    for c in 0..3 {
                        let v = ind[c] as f64;
                        if v.is_finite() {
                            sum[c] += v;
                            sq[c] += v * v;
                        }
                    }
                }
                let m = cfg.paths as f64;
                let y = sum.map(|s| s / m);
                let noise = [0, 1, 2].map(|c| ((sq[c] / m - y[c] * y[c]).max(0.0) * m / (m - 1.0).max(1.0)) / m);
                let (x, v, info) = (ray.o + ray.d * hit.t, -ray.d, tracer.prim(hit.prim));
                let front = info.normal.dot(v) > 0.0;
                let n = if front { info.normal } else { -info.normal };
                // The normal the path tracer shades with (a mesh's interpolated one), as `shade` does.
                let (ns, _) = tracer.shading(&lit, hit.prim, info, x, n, offset_origin(x, n, info.scale), v);
                out.push(Sample { prim: hit.prim, front, x: features(x, v, l, ns), y, noise });
            }
            progress();
            out
        })
        .collect();
    per_light.into_iter().flatten().collect()
}

/// Fits one leaf: the smallest network that meets the target, else the best one tried.
/// Also returns the leaf's validation squared error (noise removed) and signal, in radiance.
fn fit_leaf(samples: &[&Sample], cfg: &TrainConfig, seed: u64) -> (Leaf, bool, f64, f64) {
    let n = samples.len();
    let zero = samples.iter().all(|s| s.y.iter().all(|&y| y == 0.0));
    let scaler = Scaler::fit(samples);
    if zero || n < 8 {
        // No indirect light here (or too little data to say more than its mean: zero).
        let leaf = Leaf { net: None, scaler, out_scale: [1.0; 3], samples: n, rel_error: 0.0, rel_error_raw: 0.0 };
        let signal: f64 = samples.iter().map(|s| s.y.iter().map(|y| y * y).sum::<f64>()).sum();
        let noise: f64 = samples.iter().map(|s| s.noise.iter().sum::<f64>()).sum();
        // Predicting zero misses all of the signal there is.
        return (leaf, zero, (signal - noise).max(0.0), signal);
    }
    // A fixed shuffle, then 70% to train and 30% to validate.
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = Rng::for_stream(seed, n as u32, 7);
    for i in (1..n).rev() {
        order.swap(i, ((rng.next_f32() * (i + 1) as f32) as usize).min(i));
    }
    let n_train = (n * 7).div_ceil(10);
    let (tr, va) = order.split_at(n_train);
    let mut out_scale = [0.0f64; 3];
    for &i in tr {
        for (o, y) in out_scale.iter_mut().zip(samples[i].y) {
            *o += y * y;
        }
    }
    let peak = out_scale.iter().fold(0.0f64, |a, &b| a.max(b));
    let out_scale =
        out_scale.map(|s| (s / tr.len() as f64).sqrt().max(1e-6 * (peak / tr.len() as f64).sqrt()).max(1e-30));
    let mut buf = Vec::new();
    let prep = |idx: &[usize], buf: &mut Vec<f64>| -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        idx.iter()
            .map(|&i| {
                scaler.apply(&samples[i].x, buf);
                (buf.clone(), (0..3).map(|c| samples[i].y[c] / out_scale[c]).collect())
            })
            .unzip()
    };
    let (vx, vy) = prep(va, &mut buf);
    // Validation error in radiance, and the part of it that is the targets' own noise.
    let signal: f64 = va.iter().map(|&i| samples[i].y.iter().map(|y| y * y).sum::<f64>()).sum();
    let noise: f64 = va.iter().map(|&i| samples[i].noise.iter().sum::<f64>()).sum();
    let rel = |net: &Mlp| {
        let mut se = 0.0;
        let mut y = [0.0; 3];
        for (x, &i) in vx.iter().zip(va) {
            net.eval_into(x, &mut y);
            se += (0..3).map(|c| (y[c] * out_scale[c] - samples[i].y[c]).powi(2)).sum::<f64>();
        }
        let raw = (se / signal.max(1e-300)).sqrt();
        let model = ((se - noise).max(0.0) / signal.max(1e-300)).sqrt();
        (model, raw)
    };
    let inputs = scaler.dims.len();
    let mut best: Option<(f64, f64, Mlp)> = None;
    for (k, hidden) in HIDDEN.iter().enumerate() {
        let sizes = [inputs, hidden[0], hidden[1], 3];
        let weights = weight_count(&sizes);
        // Too few samples for this size (the smallest is always tried).
        if k > 0 && n_train < 8 * weights {
            break;
        }
        // At most SAMPLES_PER_WEIGHT × weights to train: more adds cost, not accuracy.
        let cap = (SAMPLES_PER_WEIGHT * weights).min(tr.len());
        let (tx, ty) = prep(&tr[..cap], &mut buf);
        let mut net = Mlp::new(&sizes, &mut Rng::for_stream(seed, k as u32, 11));
        train_lm(&mut net, (&tx, &ty), (&vx, &vy), cfg.max_iter);
        let (e, raw) = rel(&net);
        if best.as_ref().is_none_or(|b| e < b.0) {
            best = Some((e, raw, net));
        }
        if e <= cfg.target {
            break;
        }
    }
    let (e, raw, net) = best.expect("the smallest network is always trained");
    let leaf = Leaf { net: Some(net), scaler, out_scale, samples: n, rel_error: e, rel_error_raw: raw };
    // The validation error, as a share of the signal, carried over to all the leaf's samples.
    let all: f64 = samples.iter().map(|s| s.y.iter().map(|y| y * y).sum::<f64>()).sum();
    (leaf, e <= cfg.target, e * e * all, all)
}

/// Builds the kd-tree of one object: fit, and split at the midpoint of the points' longest
/// axis while the error target is missed and the halves still have data for a network. A
/// split that does not lower the error (the halves' smaller networks do no better) is undone.
/// Returns the node and its subtree's validation squared error and signal.
fn build_tree(
    samples: Vec<&Sample>,
    cfg: &TrainConfig,
    seed: u64,
    depth: u32,
    nodes: &mut Vec<Node>,
) -> (u32, f64, f64) {
    let id = nodes.len() as u32;
    nodes.push(Node::Split { axis: 0, at: 0.0, lo: 0, hi: 0 });
    let (leaf, ok, se, signal) = fit_leaf(&samples, cfg, seed);
    let min_split = 2 * 8 * weight_count(&[9, HIDDEN[0][0], HIDDEN[0][1], 3]);
    let split = (!ok && depth < cfg.max_depth && samples.len() >= min_split).then(|| {
        let (lo, hi) = samples.iter().fold(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]), |(mut lo, mut hi), s| {
            for d in 0..3 {
                lo[d] = lo[d].min(s.x[d]);
                hi[d] = hi[d].max(s.x[d]);
            }
            (lo, hi)
        });
        let axis = (0..3).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b]))).unwrap_or(0);
        (axis, 0.5 * (lo[axis] + hi[axis]))
    });
    if let Some((axis, at)) = split {
        let (a, b): (Vec<&Sample>, Vec<&Sample>) = samples.into_iter().partition(|s| s.x[axis] < at);
        if !a.is_empty() && !b.is_empty() {
            let (lo, se_a, sig_a) = build_tree(a, cfg, seed.wrapping_mul(31).wrapping_add(1), depth + 1, nodes);
            let (hi, se_b, sig_b) = build_tree(b, cfg, seed.wrapping_mul(31).wrapping_add(2), depth + 1, nodes);
            let (se_split, sig_split) = (se_a + se_b, sig_a + sig_b);
            if se_split / sig_split.max(1e-300) < se / signal.max(1e-300) {
                nodes[id as usize] = Node::Split { axis, at, lo, hi };
                return (id, se_split, sig_split);
            }
            nodes.truncate(id as usize + 1);
        }
    }
    nodes[id as usize] = Node::Leaf(leaf);
    (id, se, signal)
}

/// Partitions the samples by object and trains every object's tree (in parallel).
pub fn train(
    scene: &Scene,
    samples: &[Sample],
    cfg: &TrainConfig,
    done: &(dyn Fn(&Tree) + Sync),
) -> (Vec<Tree>, Vec<u32>) {
    let mut objects: std::collections::BTreeMap<u64, (String, Vec<&Sample>)> = Default::default();
    for s in samples {
        let (key, name) = object_of(scene, s.prim);
        objects.entry(key).or_insert_with(|| (name, Vec::new())).1.push(s);
    }
    let keys: Vec<u64> = objects.keys().copied().collect();
    let trees: Vec<Tree> = objects
        .into_iter()
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(key, (object, group))| {
            let mut nodes = Vec::new();
            let sides = [group.iter().any(|s| s.front), group.iter().any(|s| !s.front)];
            build_tree(group, cfg, cfg.seed ^ key.wrapping_mul(0x9E37_79B9), 0, &mut nodes);
            let tree = Tree { object, nodes, sides };
            done(&tree);
            tree
        })
        .collect();
    let prim_tree = (0..scene.prim_count() as u32)
        .map(|p| keys.binary_search(&object_of(scene, p).0).map_or(u32::MAX, |i| i as u32))
        .collect();
    (trees, prim_tree)
}

/// One RRF sample along a camera ray: emitted light seen directly, direct light by a shadow
/// ray to the point light, indirect light from the model times `scale` (the light's
/// intensity over the trained one: indirect light is linear in it).
#[allow(clippy::too_many_arguments)]
fn shade(
    scene: &Scene,
    tracer: &PathTracer,
    lights: &Lights,
    accel: &dyn Intersector,
    model: &Model,
    scale: Color,
    ray: Ray,
    hit: Option<Hit>,
) -> Layers {
    let mut out = [Color::ZERO; 3];
    let Some(hit) = hit else { return out };
    let x = ray.o + ray.d * hit.t;
    let wo = -ray.d;
    let info = tracer.prim(hit.prim);
    let mat = scene.material(hit.prim);
    let front = info.normal.dot(wo) > 0.0;
    if front {
        out[0] = mat.emission;
    } else if !mat.reflects(front) {
        // Black from behind, as the path tracer sees it.
        return out;
    }
    let n = if front { info.normal } else { -info.normal };
    // Shaded as the path tracer shades: a mesh's interpolated normal, shadow rays from the
    // point lifted onto the smooth surface (flat primitives keep n and the offset point).
    let (ns, shadow_origin) = tracer.shading(scene, hit.prim, info, x, n, offset_origin(x, n, info.scale), wo);
    out[1] = point_light(lights, accel, mat, x, shadow_origin, ns, wo, 0.0);
    let Some(light) = lights.points().first() else { return out };
    out[2] = model.eval(hit.prim, front, &features(x, wo, light.position, ns)) * scale;
    out
}

/// Everything `radiant rrf train` does: light positions, samples, trees, the model. Calls
/// `on_light` after each light position's samples and `on_tree` after each object's tree.
pub fn fit(
    scene: &Scene,
    accel: &dyn Intersector,
    cfg: &TrainConfig,
    on_light: &(dyn Fn() + Sync),
    on_tree: &(dyn Fn(&Tree) + Sync),
) -> Result<Model, String> {
    check_scene(scene)?;
    let light_box = scene.light_box.ok_or("no [rrf] table with light_min and light_max: where does the light move?")?;
    let t0 = std::time::Instant::now();
    let lights = latin_hypercube(&light_box, cfg.lights, &mut Rng::for_stream(cfg.seed, u32::MAX, 0));
    let cameras = training_cameras(scene, cfg.lights, &mut Rng::for_stream(cfg.seed, u32::MAX, 1));
    let samples = gather(scene, accel, &lights, &cameras, cfg, on_light);
    let sampling_seconds = t0.elapsed().as_secs_f64();
    let signal: f64 = samples.iter().map(|s| s.y.iter().map(|y| y * y).sum::<f64>()).sum();
    let noise: f64 = samples.iter().map(|s| s.noise.iter().sum::<f64>()).sum();
    let t1 = std::time::Instant::now();
    let (trees, prim_tree) = train(scene, &samples, cfg, on_tree);
    let l = scene.point_lights[0].intensity;
    Ok(Model {
        format: FORMAT.into(),
        version: VERSION,
        radiant_version: env!("CARGO_PKG_VERSION").into(),
        scene_hash: format!("{:016x}", scene.world_hash()),
        intensity: [l.x, l.y, l.z],
        light_min: light_box.min.to_array(),
        light_max: light_box.max.to_array(),
        camera_region: scene
            .camera_region
            .map(|r| [r.eye.min, r.eye.max, r.target.min, r.target.max].map(|v| v.to_array())),
        camera: CameraTrained { position: scene.camera.position.into(), look_at: scene.camera.look_at.into() },
        trees,
        prim_tree,
        training: TrainingStats {
            lights: cfg.lights,
            points_per_light: cfg.points,
            paths_per_point: cfg.paths,
            samples: samples.len(),
            target: cfg.target,
            noise_to_signal: noise / signal.max(1e-300),
            sampling_seconds,
            training_seconds: t1.elapsed().as_secs_f64(),
        },
    })
}

/// Renders `scene` (its point light where it is) with `model` through the tile scheduler:
/// the same layers, film and determinism as the path tracer.
pub fn render(
    scene: &Scene,
    accel: &dyn Intersector,
    model: &Model,
    opts: &crate::render::RenderOptions,
) -> anyhow::Result<crate::film::Film> {
    model.check(scene).map_err(anyhow::Error::msg)?;
    render_checked(scene, accel, model, opts)
}

/// `render` for a model the caller has checked against this scene's shapes and materials
/// (`Model::check`): a walkthrough checks once, not once a frame (the check hashes the whole
/// scene, which costs more than a small frame on a large mesh).
pub fn render_checked(
    scene: &Scene,
    accel: &dyn Intersector,
    model: &Model,
    opts: &crate::render::RenderOptions,
) -> anyhow::Result<crate::film::Film> {
    let lights = Lights::new(scene);
    let tracer = PathTracer::new(scene, 1);
    let trained = Color::from(model.intensity);
    let scale = match lights.points().first() {
        Some(l) => Color::select(trained.cmpgt(Color::ZERO), l.intensity / trained, Color::ZERO),
        None => Color::ZERO,
    };
    let shade = crate::render::per_sample(|ray, hit, _: &mut Sampler| {
        shade(scene, &tracer, &lights, accel, model, scale, ray, hit)
    });
    let film = crate::film::Film::cropped(opts.width, opts.height, opts.window(), crate::integrator::LAYERS);
    crate::render::render_shaded(&scene.camera, accel, opts, film, None, |_| true, &shade)
}
