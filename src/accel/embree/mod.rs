//! The Intel Embree 3 backend (Debian's libembree-dev 3.13): a thin safe layer over our own
//! FFI (`sys`, generated from the installed headers). Embree builds the BVH and traverses
//! it; triangles are Embree's native primitives on shared buffers (with AVX-512 and without
//! the robust flag, two triangles that share an edge as one of its quads, `geometry::pairs`);
//! quads are ONE user geometry whose callbacks run radiant's Lagae–Dutré test over 1, 4, 8 or
//! 16 lanes (`quads`).
//!
//! All of radiant's `unsafe` lives in this module, each block with a `// SAFETY:` line.

#[cfg(has_embree)]
mod user;
#[cfg(has_embree)]
#[rustfmt::skip]
mod sys;

#[cfg(has_embree)]
pub use imp::*;

/// What `render` and `info` print when this build has no Embree.
pub const MISSING: &str =
    "Embree is not in this build (libembree-dev was not installed when it was compiled): using the bvh backend; `apt-get install libembree-dev` and rebuild to add it";

/// Whether this binary was built with Embree.
pub const AVAILABLE: bool = cfg!(has_embree);

/// Sets flush-to-zero and denormals-are-zero in this thread's MXCSR, as Embree recommends
/// for every thread that traces rays (denormals are slow and never matter for radiance).
/// Set for both backends so their shading arithmetic is the same.
pub fn enable_ftz_daz() {
    #[cfg(target_arch = "x86_64")]
    {
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr/ldmxcsr read and write this thread's SSE control register through a
        // valid pointer to a local; setting FTZ (bit 15) and DAZ (bit 6) changes only how
        // denormals round, never memory safety.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
            csr |= (1 << 15) | (1 << 6);
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly));
        }
    }
}

/// The widest ISA Embree's runtime dispatch selects on this CPU (Debian's build carries
/// SSE2, SSE4.2, AVX, AVX2 and AVX-512 kernels); mirrors Embree's own feature tests.
pub fn selected_isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") && has!("avx512cd") && has!("avx512dq") && has!("avx512bw") && has!("avx512vl") {
            return "AVX-512 (SKX)";
        }
        if has!("avx2") && has!("fma") && has!("bmi1") && has!("bmi2") && has!("lzcnt") && has!("f16c") {
            return "AVX2";
        }
        if has!("avx") {
            return "AVX";
        }
        if has!("sse4.2") {
            return "SSE4.2";
        }
        "SSE2"
    }
    #[cfg(not(target_arch = "x86_64"))]
    "NEON (through Embree's SSE emulation)"
}

/// How the backend represents quads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum QuadMode {
    /// One user geometry running radiant's Lagae–Dutré test (the default with
    /// RTC_SCENE_FLAG_ROBUST).
    User,
    /// Embree's native quads (the default without RTC_SCENE_FLAG_ROBUST where Embree runs
    /// its AVX-512 kernels, whose quad test is the fastest there).
    Native,
    /// Each quad as two native triangles in the triangles' BVH (the default without
    /// RTC_SCENE_FLAG_ROBUST elsewhere, where Embree's fast triangle kernel beats the rest).
    Triangles,
    /// The quads outside Embree, every one tested against 16 rays at once as the flat
    /// backend tests them, and Embree's tree holding the triangles alone, traced up to the
    /// nearest quad's hit: the default where the quads are at most `flat::MAX_RECORDS`
    /// pieces and the CPU vectorises them (`EmbreeOptions::quad_mode_for`).
    Flat,
}

/// How the backend represents triangles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TriangleMode {
    /// Embree's native quads, each two triangles that share an edge (`geometry::pairs`): the
    /// default without the robust flag where Embree runs its AVX-512 kernels
    /// (`triangle_mode`).
    Pairs,
    /// Embree's native triangles, one each: the default elsewhere.
    Native,
    /// One user geometry running radiant's watertight test (Woop et al.): no ray escapes
    /// closed meshes, where Embree's own test lets ~3 in 1e6 vertex-aimed rays through.
    User,
}

#[derive(Clone, Copy, Debug)]
pub struct EmbreeOptions {
    /// How quads are represented; `None` picks the faster for `robust` and the CPU
    /// (`quad_mode`).
    pub quads: Option<QuadMode>,
    /// How triangles are represented; `None` picks the faster for the CPU (`triangle_mode`).
    pub triangles: Option<TriangleMode>,
    /// RTC_SCENE_FLAG_ROBUST: watertight traversal. On by default: the default test lets
    /// rays escape closed meshes (DESIGN §7: 1–3 per 1M), for a few percent of speed.
    pub robust: bool,
    /// Packet width for coherent rays: 4, 8 or 16, 1 for single rays, or `AUTO_PACKET`.
    pub packet: usize,
}

impl EmbreeOptions {
    /// The quads' representation on a CPU whose widest native Embree packet is `widest`
    /// (`Device::widest_native_packet`): the one asked for, else the faster exact one for the
    /// robust flag (docs/performance.md, "Quads without the robust flag" and "Embree's own
    /// quads on AVX-512"): radiant's user geometry with it (Embree's robust triangle kernel is
    /// slow); without it Embree's own quads where its AVX-512 kernels run (1.07x two triangles
    /// a quad in 16-wide packets, 1.21x in single rays), two Embree triangles a quad elsewhere
    /// (on AVX2 1.05–1.12× the user geometry, Embree's quads 0.93× the triangles).
    pub fn quad_mode(&self, widest: usize) -> QuadMode {
        self.quads.unwrap_or(match (self.robust, widest) {
            (true, _) => QuadMode::User,
            (false, 16) => QuadMode::Native,
            (false, _) => QuadMode::Triangles,
        })
    }

    /// The quads' representation for `scene`: the one asked for, else `Flat` where the quads
    /// are few enough and vectorised and the scene has triangles (without them the flat
    /// backend takes it whole), else `quad_mode`. On Mitsuba's box with the 81,920-triangle
    /// blob bounce rays cost 17 + 50–68 ns this way against 131–140 ns with the quads in
    /// Embree's tree (docs/performance.md, "A flat backend for small scenes").
    pub fn quad_mode_for(&self, scene: &crate::scene::Scene, widest: usize) -> QuadMode {
        use crate::accel::flat;
        let few = scene.quads.len() <= flat::MAX_RECORDS
            && flat::quad_record_count(scene) <= flat::MAX_RECORDS
            && flat::vectorised();
        match self.quads {
            None if few && !scene.quads.is_empty() && !scene.triangles.is_empty() => QuadMode::Flat,
            _ => self.quad_mode(widest),
        }
    }

    /// The triangles' representation on a CPU whose widest native Embree packet is `widest`:
    /// the one asked for, else two triangles a quad without the robust flag where Embree's
    /// AVX-512 kernels run (a 500,000-triangle height field 1.245× one Embree triangle each;
    /// the 81,920-triangle blob pairs nothing and keeps its bits; docs/performance.md,
    /// "Triangles in pairs"), one each elsewhere: with the flag the height field rendered
    /// 0.99–1.05× and a million-triangle one's single rays traced 0.87–0.99× as fast, and
    /// without AVX-512 Embree's quads lose to its triangles, as the quads' default says.
    pub fn triangle_mode(&self, widest: usize) -> TriangleMode {
        let pairs = widest == 16 && !self.robust;
        self.triangles.unwrap_or(if pairs { TriangleMode::Pairs } else { TriangleMode::Native })
    }

    /// "embree", then each option that changes the bits and is not the default: how images
    /// and parts record the backend (`Intersector::settings`), with the quads of `quads`
    /// (`quad_mode_for`) and, for a scene with triangles (`triangles`), those of
    /// `triangle_mode`.
    pub fn settings(&self, quads: QuadMode, widest: usize, triangles: bool) -> String {
        let mut s = String::from("embree");
        match quads {
            QuadMode::User => {}
            QuadMode::Native => s += ", quads native",
            QuadMode::Triangles => s += ", quads triangles",
            QuadMode::Flat => s += ", quads flat",
        }
        match self.triangle_mode(widest) {
            _ if !triangles => {}
            TriangleMode::Pairs => s += ", triangles in pairs",
            TriangleMode::Native => {}
            TriangleMode::User => s += ", triangles user",
        }
        if !self.robust {
            s += ", robust off";
        }
        s
    }
}

impl Default for EmbreeOptions {
    fn default() -> Self {
        EmbreeOptions { quads: None, triangles: None, robust: true, packet: AUTO_PACKET }
    }
}

/// `EmbreeOptions::packet` for the widest packets the library runs natively on this CPU: 16
/// lanes with AVX-512, 8 with AVX or AVX2 (there 8-wide camera rays ran 1.3-1.5x the 16-wide ones,
/// which Embree runs as two halves; docs/performance.md).
pub const AUTO_PACKET: usize = 0;

#[cfg(has_embree)]
mod imp {
    use super::sys::*;
    use super::user::{self, PrimSet};
    use super::{EmbreeOptions, QuadMode, TriangleMode, AUTO_PACKET};
    use crate::accel::Intersector;
    use crate::geometry::{Hit, Ray};
    use crate::scene::Scene;
    use glam::Vec3A;
    use std::ffi::{c_char, c_void, CStr};
    use std::sync::{Arc, Mutex};

    const INVALID_ID: u32 = u32::MAX; // RTC_INVALID_GEOMETRY_ID, a macro bindgen skips

    #[derive(Debug, thiserror::Error)]
    #[error("Embree: {0}")]
    pub struct EmbreeError(pub String);

    /// An Embree device; errors reported through its callback are collected here.
    pub struct Device {
        raw: RTCDevice,
        errors: Box<Mutex<Vec<String>>>,
    }

    // SAFETY: an RTCDevice is thread-safe by Embree's contract (all API calls on it may come
    // from any thread); the error list is behind a Mutex.
    unsafe impl Send for Device {}
    // SAFETY: as above.
    unsafe impl Sync for Device {}

    /// The error callback: never panics (a panic cannot cross the FFI boundary).
    unsafe extern "C" fn on_error(user: *mut c_void, code: RTCError, msg: *const c_char) {
        let text = if msg.is_null() {
            String::new()
        } else {
            // SAFETY: Embree passes a NUL-terminated message valid for this call.
            unsafe { CStr::from_ptr(msg) }.to_string_lossy().into_owned()
        };
        // SAFETY: `user` is the Mutex boxed in the Device that registered this callback, which
        // outlives the device handle.
        let errors = unsafe { &*(user as *const Mutex<Vec<String>>) };
        let mut list = errors.lock().unwrap_or_else(|e| e.into_inner());
        list.push(format!("error {code}: {text}"));
    }

    impl Device {
        pub fn new() -> Result<Arc<Device>, EmbreeError> {
            // SAFETY: a null config string asks for the default configuration.
            let raw = unsafe { rtcNewDevice(std::ptr::null()) };
            if raw.is_null() {
                // SAFETY: rtcGetDeviceError accepts a null device for creation errors.
                let code = unsafe { rtcGetDeviceError(std::ptr::null_mut()) };
                return Err(EmbreeError(format!("cannot create a device (error {code})")));
            }
            let errors = Box::new(Mutex::new(Vec::new()));
            let user = &*errors as *const Mutex<Vec<String>> as *mut c_void;
            // SAFETY: `raw` is a live device; `user` points into a Box owned by the Device and
            // freed only after rtcReleaseDevice in Drop.
            unsafe { rtcSetDeviceErrorFunction(raw, Some(on_error), user) };
            Ok(Arc::new(Device { raw, errors }))
        }

        pub(super) fn raw_handle(&self) -> RTCDevice {
            self.raw
        }

        /// "major.minor.patch" of the loaded library.
        pub fn version(&self) -> String {
            // SAFETY: `raw` is a live device; these properties are plain integers.
            let p = |k| unsafe { rtcGetDeviceProperty(self.raw, k) };
            format!(
                "{}.{}.{}",
                p(RTC_DEVICE_PROPERTY_VERSION_MAJOR),
                p(RTC_DEVICE_PROPERTY_VERSION_MINOR),
                p(RTC_DEVICE_PROPERTY_VERSION_PATCH)
            )
        }

        /// Whether the library has native 4/8/16-wide packet kernels.
        pub fn native_packets(&self) -> [bool; 3] {
            // SAFETY: as in `version`.
            let p = |k| unsafe { rtcGetDeviceProperty(self.raw, k) } != 0;
            [
                p(RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED),
                p(RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED),
                p(RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED),
            ]
        }

        /// What `--packet auto` means here: the widest native width (4 without AVX).
        pub fn widest_native_packet(&self) -> usize {
            match self.native_packets() {
                [_, _, true] => 16,
                [_, true, false] => 8,
                _ => 4,
            }
        }

        /// Takes the errors reported since the last call, plus the device's sticky error code.
        fn check(&self) -> Result<(), EmbreeError> {
            let mut list = std::mem::take(&mut *self.errors.lock().unwrap_or_else(|e| e.into_inner()));
            // SAFETY: `raw` is a live device.
            let code = unsafe { rtcGetDeviceError(self.raw) };
            if code != RTC_ERROR_NONE && list.is_empty() {
                list.push(format!("error {code}"));
            }
            if list.is_empty() {
                Ok(())
            } else {
                Err(EmbreeError(list.join("; ")))
            }
        }
    }

    impl Drop for Device {
        fn drop(&mut self) {
            // SAFETY: the last reference to the device; every scene holds an Arc<Device>, so
            // all scenes are released before this runs.
            unsafe { rtcReleaseDevice(self.raw) };
        }
    }

    /// A committed Embree scene over a radiant scene, with the buffers it reads.
    pub struct EmbreeAccel {
        device: Arc<Device>,
        scene: RTCScene,
        /// The quads' geometry ID; a hit on any other geometry is a triangle's.
        quad_geom: u32,
        quad_mode: QuadMode,
        nquads: u32,
        packet: usize,
        /// Packet width for incoherent batches (a wavefront's bounce and shadow rays): `packet`
        /// where no geometry calls back into radiant, else 1 (`EmbreeAccel::build` says why).
        batch_packet: usize,
        settings: String,
        /// Where triangles go to Embree in pairs (as quads): each quad's two triangles.
        tri_pairs: Option<Vec<[u32; 2]>>,
        /// The quads, where they stay outside Embree (`QuadMode::Flat`).
        flat: Option<crate::accel::flat::Flat>,
        /// The primitives that can block a shadow ray between surface points
        /// (`occluders::blockers`), for `shadowed`, `occluded_batch` and `occluded_coherent`;
        /// `scene` itself where that is all of them.
        shadow_scene: RTCScene,
        // Buffers Embree reads while the scenes live: never touched after attachment. Embree
        // holds each PrimSet's address, which a box keeps still while its Vec grows.
        #[allow(clippy::vec_box)]
        _quads: Vec<Box<PrimSet<crate::geometry::Quad>>>,
        #[allow(clippy::vec_box)]
        _triangles: Vec<Box<PrimSet<crate::geometry::Triangle>>>,
        _buffers: Vec<Box<[u32]>>,
    }

    // SAFETY: a committed RTCScene may be traversed from any number of threads at once
    // (Embree's contract); nothing here mutates after `build` returns.
    unsafe impl Send for EmbreeAccel {}
    // SAFETY: as above.
    unsafe impl Sync for EmbreeAccel {}

    /// The largest origin coordinate Embree takes (its `FLT_LARGE`).
    const FLT_LARGE: f32 = 1.844e18;

    /// Whether Embree accepts the ray: Debian's build asserts (aborting the process) on a
    /// non-finite origin or direction or on tfar < tnear, so such rays never reach it.
    #[inline]
    fn valid_ray(ray: &Ray, tmin: f32, tmax: f32) -> bool {
        // Lane-wise compares, which are false for NaN (a max over the lanes can drop a NaN).
        let finite = |v: Vec3A, bound: f32| v.abs().cmple(Vec3A::splat(bound)).all();
        finite(ray.o, FLT_LARGE) && finite(ray.d, f32::MAX) && tmin >= 0.0 && tmin <= tmax
    }

    fn rtc_ray(ray: &Ray, tmin: f32, tmax: f32) -> RTCRay {
        RTCRay {
            org_x: ray.o.x,
            org_y: ray.o.y,
            org_z: ray.o.z,
            tnear: tmin,
            dir_x: ray.d.x,
            dir_y: ray.d.y,
            dir_z: ray.d.z,
            time: 0.0,
            tfar: tmax,
            mask: u32::MAX,
            id: 0,
            flags: 0,
        }
    }

    /// `rtc_ray` with an empty hit (no geometry), as rtcIntersect1 and rtcIntersect1M take it.
    fn rtc_rayhit(ray: &Ray, tmin: f32, tmax: f32) -> RTCRayHit {
        let hit = RTCHit {
            Ng_x: 0.0,
            Ng_y: 0.0,
            Ng_z: 0.0,
            u: 0.0,
            v: 0.0,
            primID: INVALID_ID,
            geomID: INVALID_ID,
            instID: [INVALID_ID],
        };
        RTCRayHit { ray: rtc_ray(ray, tmin, tmax), hit }
    }

    fn context(flags: RTCIntersectContextFlags) -> RTCIntersectContext {
        // rtcInitIntersectContext is force-inlined in C, so bindgen cannot bind it.
        RTCIntersectContext { flags, filter: None, instID: [INVALID_ID] }
    }

    /// Vertex data as 32-bit words with the 4 bytes of padding Embree reads past the end.
    fn padded(words: impl Iterator<Item = u32>) -> Box<[u32]> {
        let mut v: Vec<u32> = words.collect();
        v.push(0);
        v.into_boxed_slice()
    }

    impl EmbreeAccel {
        pub fn build(scene: &Scene, opts: EmbreeOptions) -> Result<EmbreeAccel, EmbreeError> {
            if ![AUTO_PACKET, 1, 4, 8, 16].contains(&opts.packet) {
                return Err(EmbreeError(format!("packet width {} is not 1, 4, 8 or 16", opts.packet)));
            }
            let device = Device::new()?;
            let widest = device.widest_native_packet();
            let quad_mode = opts.quad_mode_for(scene, widest);
            if quad_mode == QuadMode::Flat {
                let pieces = crate::accel::flat::quad_record_count(scene);
                if pieces > crate::accel::flat::MAX_RECORDS {
                    return Err(EmbreeError(format!(
                        "--quads flat takes scenes whose quads are at most {} flat pieces (a parallelogram is one, \
                         any other quad two); this one's are {pieces}",
                        crate::accel::flat::MAX_RECORDS
                    )));
                }
            }
            // Found once for both shadow sets: the flat quads' and the shadow tree's.
            let blockers = crate::accel::occluders::blockers(scene);
            let triangle_mode = opts.triangle_mode(widest);
            let packet = if opts.packet == AUTO_PACKET { widest } else { opts.packet };
            // Incoherent rays go as packets only where Embree's own kernels test every
            // primitive: on an AVX-512 EPYC 16-wide packets of a wavefront's bounce and shadow
            // rays rendered Mitsuba's box 1.17-1.19x as fast as single rays (on a Zen 2 AVX2
            // EPYC 8-wide ones 0.998x), while through the user geometry's callbacks they ran 0.96x
            // (docs/performance.md, "Incoherent packets on AVX-512").
            let callbacks = quad_mode == QuadMode::User && !scene.quads.is_empty()
                || triangle_mode == TriangleMode::User && !scene.triangles.is_empty();
            let batch_packet = if callbacks { 1 } else { packet };
            let mut accel = EmbreeAccel {
                device: device.clone(),
                scene: std::ptr::null_mut(),
                quad_geom: INVALID_ID,
                quad_mode,
                nquads: scene.quads.len() as u32,
                packet,
                batch_packet,
                settings: opts.settings(quad_mode, widest, !scene.triangles.is_empty()),
                tri_pairs: None,
                flat: (quad_mode == QuadMode::Flat).then(|| crate::accel::flat::Flat::quads(scene, &blockers)),
                shadow_scene: std::ptr::null_mut(),
                _quads: Vec::new(),
                _triangles: Vec::new(),
                _buffers: Vec::new(),
            };
            accel.scene = accel.new_scene(opts.robust);
            (accel.quad_geom, accel.tri_pairs) =
                accel.populate(accel.scene, &scene.quads, &scene.triangles, triangle_mode);
            // SAFETY: a live scene whose geometries are committed and whose buffers are owned
            // by `accel`.
            unsafe { rtcCommitScene(accel.scene) };
            accel.shadow_scene = match crate::accel::occluders::shapes_of(scene, &blockers) {
                None => accel.scene,
                Some((quads, triangles)) => {
                    // Where the scene's triangles did not pair, these (the same, or fewer) are
                    // not paired again: on the 81,920-triangle blob that took 30 ms of the
                    // build (277 against 309 ms, medians of 5) and found nothing.
                    let unpaired = triangle_mode == TriangleMode::Pairs && accel.tri_pairs.is_none();
                    let mode = if unpaired { TriangleMode::Native } else { triangle_mode };
                    let raw = accel.new_scene(opts.robust);
                    accel.populate(raw, &quads, &triangles, mode);
                    // SAFETY: as above.
                    unsafe { rtcCommitScene(raw) };
                    raw
                }
            };
            device.check()?;
            Ok(accel)
        }

        /// An empty scene with the robust flag or not, at the build quality radiant uses.
        fn new_scene(&self, robust: bool) -> RTCScene {
            // SAFETY: a live device.
            let raw = unsafe { rtcNewScene(self.device.raw) };
            let flags = if robust { RTC_SCENE_FLAG_ROBUST } else { RTC_SCENE_FLAG_NONE };
            // SAFETY: a live scene; flags and quality are valid enum values.
            unsafe {
                rtcSetSceneFlags(raw, flags);
                // HIGH (spatial splits for triangles) measured 1.3x faster random-ray traversal
                // than MEDIUM on the 1M-triangle bench mesh, at no extra build time there.
                rtcSetSceneBuildQuality(raw, RTC_BUILD_QUALITY_HIGH);
            }
            raw
        }

        /// Attaches `quads` and `triangles` to `raw` in this accelerator's modes, and returns
        /// the quads' geometry ID and, where triangles went in pairs, each Embree quad's two
        /// triangles.
        fn populate(
            &mut self,
            raw: RTCScene,
            quads: &[crate::geometry::Quad],
            triangles: &[crate::geometry::Triangle],
            triangle_mode: TriangleMode,
        ) -> (u32, Option<Vec<[u32; 2]>>) {
            let (mut quad_geom, mut tri_pairs) = (INVALID_ID, None);
            let f = |v: glam::Vec3A| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
            if !quads.is_empty() && self.quad_mode != QuadMode::Flat {
                quad_geom = match self.quad_mode {
                    QuadMode::User => {
                        let set = Box::new(PrimSet { prims: quads.to_vec() });
                        let id = user::attach(&self.device, raw, &set);
                        self._quads.push(set);
                        id
                    }
                    QuadMode::Native => {
                        let verts = padded(quads.iter().flat_map(|q| q.vertices().into_iter().flat_map(f)));
                        let index = padded(0..4 * quads.len() as u32);
                        self.attach_mesh(raw, RTC_GEOMETRY_TYPE_QUAD, verts, index, 4, quads.len())
                    }
                    QuadMode::Triangles => {
                        let tris = quads.iter().flat_map(|q| q.triangles());
                        let verts = padded(tris.flat_map(|t| t.v.into_iter().flat_map(f)));
                        let index = padded(0..6 * quads.len() as u32);
                        self.attach_mesh(raw, RTC_GEOMETRY_TYPE_TRIANGLE, verts, index, 3, 2 * quads.len())
                    }
                    QuadMode::Flat => unreachable!("flat quads stay out of Embree"),
                };
            }
            if !triangles.is_empty() {
                // Where at least half the triangles pair, all go as Embree's quads (a triangle
                // alone as the quad (v0, v1, v2, v2)): one BVH. Elsewhere the pairs are too
                // few to pay, and the triangles go one each, as `Native` (the same bits); a
                // second BVH for the triangles left alone rendered a height field 0.87× as fast.
                let pairing = (triangle_mode == TriangleMode::Pairs)
                    .then(|| crate::geometry::pairs::pair_triangles(triangles))
                    .filter(|p| 2 * p.pairs.len() >= p.alone.len());
                // The triangles' geometry ID is not kept: every other hit is theirs.
                let _ = match (triangle_mode, pairing) {
                    (TriangleMode::Pairs, Some(mut p)) => {
                        for &i in &p.alone {
                            let v = triangles[i as usize].v;
                            p.quads.push([v[0], v[1], v[2], v[2]]);
                            p.pairs.push([i; 2]);
                        }
                        let verts = padded(p.quads.iter().flat_map(|q| q.iter().flat_map(|&v| f(v))));
                        let index = padded(0..4 * p.quads.len() as u32);
                        tri_pairs = Some(p.pairs);
                        self.attach_mesh(raw, RTC_GEOMETRY_TYPE_QUAD, verts, index, 4, p.quads.len())
                    }
                    (TriangleMode::Pairs | TriangleMode::Native, _) => {
                        let verts = padded(triangles.iter().flat_map(|t| t.v.into_iter().flat_map(f)));
                        let index = padded(0..3 * triangles.len() as u32);
                        self.attach_mesh(raw, RTC_GEOMETRY_TYPE_TRIANGLE, verts, index, 3, triangles.len())
                    }
                    (TriangleMode::User, _) => {
                        let set = Box::new(PrimSet { prims: triangles.to_vec() });
                        let id = user::attach(&self.device, raw, &set);
                        self._triangles.push(set);
                        id
                    }
                };
            }
            (quad_geom, tri_pairs)
        }

        /// Attaches a native triangle or quad mesh on shared buffers (`per` vertices a
        /// primitive, one vertex per corner) and returns its geometry ID.
        fn attach_mesh(
            &mut self,
            raw: RTCScene,
            kind: RTCGeometryType,
            verts: Box<[u32]>,
            index: Box<[u32]>,
            per: usize,
            prims: usize,
        ) -> u32 {
            let (vfmt, ifmt) = (RTC_FORMAT_FLOAT3, if per == 4 { RTC_FORMAT_UINT4 } else { RTC_FORMAT_UINT3 });
            // SAFETY: the device is live; the buffers hold `per * prims` vertices of 12 bytes
            // (plus 4 bytes of padding) and `prims` index tuples, and are kept in
            // `self._buffers` (boxed slices never move) for as long as the scene lives.
            unsafe {
                let g = rtcNewGeometry(self.device.raw, kind);
                rtcSetSharedGeometryBuffer(
                    g,
                    RTC_BUFFER_TYPE_VERTEX,
                    0,
                    vfmt,
                    verts.as_ptr() as *const c_void,
                    0,
                    12,
                    per * prims,
                );
                rtcSetSharedGeometryBuffer(
                    g,
                    RTC_BUFFER_TYPE_INDEX,
                    0,
                    ifmt,
                    index.as_ptr() as *const c_void,
                    0,
                    4 * per,
                    prims,
                );
                rtcCommitGeometry(g);
                let id = rtcAttachGeometry(raw, g);
                rtcReleaseGeometry(g);
                self._buffers.push(verts);
                self._buffers.push(index);
                id
            }
        }

        /// Global primitive index of an Embree hit.
        #[inline]
        fn prim_of(&self, geom: u32, prim: u32, u: f32, v: f32) -> u32 {
            if geom == self.quad_geom {
                if self.quad_mode == QuadMode::Triangles {
                    prim / 2
                } else {
                    prim
                }
            } else if let Some(pairs) = &self.tri_pairs {
                // Embree's quad (v0, v1, v2, v3) is the triangles (v0, v1, v3), where
                // u + v <= 1, and (v2, v3, v1).
                self.nquads + pairs[prim as usize][(u + v > 1.0) as usize]
            } else {
                self.nquads + prim
            }
        }

        #[inline]
        fn hit_of(&self, geom: u32, prim: u32, t: f32, u: f32, v: f32) -> Option<Hit> {
            (geom != INVALID_ID).then(|| Hit { t, prim: self.prim_of(geom, prim, u, v), u, v })
        }

        /// Closest hits (t in (0, ∞)) of `rays` in packets of `width`, or one at a time (1).
        /// With flat quads, those first; Embree's rays then end at the quads' hits.
        fn closest_hits(&self, width: usize, rays: &[Ray], hits: &mut [Option<Hit>], coherent: bool) {
            if width == 1 {
                for (r, h) in rays.iter().zip(hits.iter_mut()) {
                    *h = self.intersect(r, 0.0, f32::INFINITY);
                }
                return;
            }
            match &self.flat {
                Some(f) => f.intersect_batch(rays, hits),
                None => hits.fill(None),
            }
            self.closer_packets(width, rays, 0.0, hits, coherent);
        }

        /// Occlusion of shadow rays between surface points with t in (0, `tmax`), in packets
        /// of `width` or one at a time (1), past the primitives that cannot block them. With
        /// flat quads, those first; Embree traces only the rays they leave unblocked.
        fn occlusions(&self, width: usize, rays: &[Ray], tmax: &[f32], blocked: &mut [bool]) {
            match &self.flat {
                Some(f) => f.occluded_batch(rays, tmax, blocked),
                None => blocked.fill(false),
            }
            if width == 1 {
                for ((r, &t), b) in rays.iter().zip(tmax).zip(blocked.iter_mut()) {
                    *b = *b || self.occluded_in(self.shadow_scene, r, 0.0, t);
                }
            } else {
                self.unblocked_packets_in(self.shadow_scene, width, rays, 0.0, tmax, blocked);
            }
        }

        /// `occluded` in `raw`, the scene or the shadow scene.
        fn occluded_in(&self, raw: RTCScene, ray: &Ray, tmin: f32, tmax: f32) -> bool {
            if !valid_ray(ray, tmin, tmax) {
                return false;
            }
            let mut r = rtc_ray(ray, tmin, tmax);
            let mut ctx = context(RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT);
            // SAFETY: a committed scene and a properly initialised RTCRay.
            unsafe { rtcOccluded1(raw, &mut ctx, &mut r) };
            r.tfar == f32::NEG_INFINITY
        }

        /// The packet width of `intersect_batch` and `occluded_batch` (1: single rays).
        pub fn batch_packet(&self) -> usize {
            self.batch_packet
        }

        /// Closest hits of `rays` traced as packets of `width` (4, 8 or 16) lanes (flat quads,
        /// where the scene has them, one ray at a time first).
        pub fn intersect_packets(
            &self,
            width: usize,
            rays: &[Ray],
            tmin: f32,
            hits: &mut [Option<Hit>],
            coherent: bool,
        ) {
            for (r, h) in rays.iter().zip(hits.iter_mut()) {
                *h = self.flat.as_ref().and_then(|f| f.intersect(r, tmin, f32::INFINITY));
            }
            self.closer_packets(width, rays, tmin, hits, coherent);
        }

        /// `intersect_packets` for rays that may have a hit already (a flat quad's): each ends
        /// there, and Embree's hit, which is then closer, replaces it.
        fn closer_packets(&self, width: usize, rays: &[Ray], tmin: f32, hits: &mut [Option<Hit>], coherent: bool) {
            let flags =
                if coherent { RTC_INTERSECT_CONTEXT_FLAG_COHERENT } else { RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT };
            match width {
                4 => packet!(self, rays, tmin, hits, flags, 4, RTCRayHit4, Valid4, rtcIntersect4),
                8 => packet!(self, rays, tmin, hits, flags, 8, RTCRayHit8, Valid8, rtcIntersect8),
                _ => packet!(self, rays, tmin, hits, flags, 16, RTCRayHit16, Valid16, rtcIntersect16),
            }
        }

        /// Closest hits of `rays` (from t = 0) through `rtcIntersect1M`, a stream of single
        /// rays: one call per `STREAM` rays instead of one a ray.
        pub fn intersect_stream(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
            let mut buf = [rtc_rayhit(&Ray { o: glam::Vec3A::ZERO, d: glam::Vec3A::X }, 0.0, 0.0); STREAM];
            let mut at = [0usize; STREAM];
            for (rs, hs) in rays.chunks(STREAM).zip(hits.chunks_mut(STREAM)) {
                // Invalid rays (`intersect` refuses them) stay out of the stream.
                let mut m = 0;
                for (i, (r, h)) in rs.iter().zip(hs.iter_mut()).enumerate() {
                    *h = None;
                    if valid_ray(r, 0.0, f32::INFINITY) {
                        // Flat quads first: the ray ends at their hit.
                        *h = self.flat.as_ref().and_then(|f| f.intersect(r, 0.0, f32::INFINITY));
                        buf[m] = rtc_rayhit(r, 0.0, h.map_or(f32::INFINITY, |h| h.t));
                        at[m] = i;
                        m += 1;
                    }
                }
                let mut ctx = context(RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT);
                // SAFETY: a committed scene; `buf` holds `m` initialised, 16-byte-aligned
                // RTCRayHit structs at a stride of their size.
                unsafe { rtcIntersect1M(self.scene, &mut ctx, buf.as_mut_ptr(), m as u32, size_of::<RTCRayHit>()) };
                for (b, &i) in buf[..m].iter().zip(&at[..m]) {
                    hs[i] = self.hit_of(b.hit.geomID, b.hit.primID, b.ray.tfar, b.hit.u, b.hit.v).or(hs[i]);
                }
            }
        }

        /// Occlusion of `rays` up to `tmax[i]` through `rtcOccluded1M`.
        pub fn occluded_stream(&self, rays: &[Ray], tmax: &[f32], out: &mut [bool]) {
            let mut buf = [rtc_ray(&Ray { o: glam::Vec3A::ZERO, d: glam::Vec3A::X }, 0.0, 0.0); STREAM];
            let mut at = [0usize; STREAM];
            for ((rs, ts), os) in rays.chunks(STREAM).zip(tmax.chunks(STREAM)).zip(out.chunks_mut(STREAM)) {
                let mut m = 0;
                for (i, ((r, &t), o)) in rs.iter().zip(ts).zip(os.iter_mut()).enumerate() {
                    // Flat quads first: a ray they block stays out of the stream.
                    *o = self.flat.as_ref().is_some_and(|f| f.occluded(r, 0.0, t));
                    if !*o && valid_ray(r, 0.0, t) {
                        buf[m] = rtc_ray(r, 0.0, t);
                        at[m] = i;
                        m += 1;
                    }
                }
                let mut ctx = context(RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT);
                // SAFETY: a committed scene; `buf` holds `m` initialised, 16-byte-aligned
                // RTCRay structs at a stride of their size.
                unsafe { rtcOccluded1M(self.scene, &mut ctx, buf.as_mut_ptr(), m as u32, size_of::<RTCRay>()) };
                for (b, &i) in buf[..m].iter().zip(&at[..m]) {
                    os[i] = b.tfar == f32::NEG_INFINITY;
                }
            }
        }

        /// Occlusion of `rays` up to `tmax[i]`, traced as packets of `width` lanes (flat quads,
        /// where the scene has them, one ray at a time first).
        pub fn occluded_packets(&self, width: usize, rays: &[Ray], tmin: f32, tmax: &[f32], out: &mut [bool]) {
            for ((r, &t), o) in rays.iter().zip(tmax).zip(out.iter_mut()) {
                *o = self.flat.as_ref().is_some_and(|f| f.occluded(r, tmin, t));
            }
            self.unblocked_packets_in(self.scene, width, rays, tmin, tmax, out)
        }

        /// `occluded_packets` in `raw`, the scene or the shadow scene, for the rays not already
        /// `out` (blocked by a flat quad): those stay out of the packets.
        fn unblocked_packets_in(
            &self,
            raw: RTCScene,
            width: usize,
            rays: &[Ray],
            tmin: f32,
            tmax: &[f32],
            out: &mut [bool],
        ) {
            match width {
                4 => occlusion_packet!(raw, rays, tmin, tmax, out, 4, RTCRay4, Valid4, rtcOccluded4),
                8 => occlusion_packet!(raw, rays, tmin, tmax, out, 8, RTCRay8, Valid8, rtcOccluded8),
                _ => occlusion_packet!(raw, rays, tmin, tmax, out, 16, RTCRay16, Valid16, rtcOccluded16),
            }
        }
    }

    /// Rays per `rtcIntersect1M`/`rtcOccluded1M` call (a stack buffer of 5 KiB).
    const STREAM: usize = 64;

    #[repr(C, align(16))]
    struct Valid4([i32; 4]);
    #[repr(C, align(32))]
    struct Valid8([i32; 8]);
    #[repr(C, align(64))]
    struct Valid16([i32; 16]);

    /// Fills the lanes of a structure-of-arrays ray from `rays` (at most the packet's width),
    /// four at a time: each ray's origin and direction are a register of four lanes already,
    /// so a 4×4 transpose writes four lanes of a coordinate with one store, where lane by lane
    /// took nine stores a ray. Sets `valid` as `valid_ray` decides, lanes past `rays` off;
    /// `tmax(i)` is lane i's far end.
    macro_rules! set_lanes {
        ($r:expr, $valid:expr, $rays:expr, $tmin:expr, $tmax:expr) => {{
            use crate::geometry::as_lanes;
            use wide::{f32x4, CmpLe};
            let (r, valid, rays) = (&mut $r, &mut $valid, $rays);
            for (c, chunk) in rays.chunks(4).enumerate() {
                let i = 4 * c;
                // A short last chunk repeats its last ray in lanes that stay off.
                let ray = |j: usize| &chunk[j.min(chunk.len() - 1)];
                let [ox, oy, oz, _] = f32x4::transpose(std::array::from_fn(|j| as_lanes(ray(j).o)));
                let [dx, dy, dz, _] = f32x4::transpose(std::array::from_fn(|j| as_lanes(ray(j).d)));
                let tfar = f32x4::new(std::array::from_fn(|j| $tmax(i + j.min(chunk.len() - 1))));
                let tnear = f32x4::splat($tmin);
                // valid_ray, lane by lane: compares are false for NaN, so NaN is refused.
                let (large, max) = (f32x4::splat(FLT_LARGE), f32x4::splat(f32::MAX));
                let ok = ox.abs().cmp_le(large)
                    & oy.abs().cmp_le(large)
                    & oz.abs().cmp_le(large)
                    & dx.abs().cmp_le(max)
                    & dy.abs().cmp_le(max)
                    & dz.abs().cmp_le(max)
                    & f32x4::ZERO.cmp_le(tnear)
                    & tnear.cmp_le(tfar);
                let ok = ok.move_mask();
                let four = i..i + 4;
                r.org_x[four.clone()].copy_from_slice(ox.as_array_ref());
                r.org_y[four.clone()].copy_from_slice(oy.as_array_ref());
                r.org_z[four.clone()].copy_from_slice(oz.as_array_ref());
                r.dir_x[four.clone()].copy_from_slice(dx.as_array_ref());
                r.dir_y[four.clone()].copy_from_slice(dy.as_array_ref());
                r.dir_z[four.clone()].copy_from_slice(dz.as_array_ref());
                r.tnear[four.clone()].copy_from_slice(tnear.as_array_ref());
                r.tfar[four.clone()].copy_from_slice(tfar.as_array_ref());
                r.mask[four.clone()].fill(u32::MAX);
                for j in 0..4 {
                    valid.0[i + j] = if j < chunk.len() && ok & (1 << j) != 0 { -1 } else { 0 };
                }
            }
        }};
    }

    macro_rules! packet {
        ($self:ident, $rays:ident, $tmin:ident, $hits:ident, $flags:ident, $n:literal, $rh:ident, $valid:ident, $call:ident) => {{
            // One packet for the batch, zeroed once: each chunk sets every field that Embree
            // reads (`set_lanes`, and geomID), the rest (time, id, flags) stay zero.
            // SAFETY: RTCRayHitN is plain old data (floats and integers): all-zero is valid.
            let mut rh: $rh = unsafe { std::mem::zeroed() };
            for (rays, hits) in $rays.chunks($n).zip($hits.chunks_mut($n)) {
                let mut valid = $valid([0; $n]);
                // A lane with a hit already (a flat quad's) ends there.
                set_lanes!(rh.ray, valid, rays, $tmin, |i: usize| hits[i].map_or(f32::INFINITY, |h: Hit| h.t));
                rh.hit.geomID = [INVALID_ID; $n];
                let mut ctx = context($flags);
                // SAFETY: `valid` and `rh` have the alignment Embree requires for this width
                // (repr(align) on both); the scene is committed; lanes past the chunk are
                // masked off by `valid`.
                unsafe { $call(valid.0.as_ptr(), $self.scene, &mut ctx, &mut rh) };
                for (i, h) in hits.iter_mut().enumerate() {
                    let e = $self.hit_of(rh.hit.geomID[i], rh.hit.primID[i], rh.ray.tfar[i], rh.hit.u[i], rh.hit.v[i]);
                    if e.is_some() {
                        *h = e;
                    }
                }
            }
        }};
    }

    macro_rules! occlusion_packet {
        ($scene:ident, $rays:ident, $tmin:ident, $tmax:ident, $out:ident, $n:literal, $r:ident, $valid:ident, $call:ident) => {{
            // Zeroed once, as for the intersection packets.
            // SAFETY: RTCRayN is plain old data: all-zero is valid.
            let mut r: $r = unsafe { std::mem::zeroed() };
            for ((rays, tmax), out) in $rays.chunks($n).zip($tmax.chunks($n)).zip($out.chunks_mut($n)) {
                let mut valid = $valid([0; $n]);
                // A lane blocked already (by a flat quad) gets a far end below its near one,
                // which `set_lanes` turns off.
                set_lanes!(r, valid, rays, $tmin, |i: usize| if out[i] { -1.0 } else { tmax[i] });
                let mut ctx = context(RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT);
                // SAFETY: as for the intersection packets.
                unsafe { $call(valid.0.as_ptr(), $scene, &mut ctx, &mut r) };
                for (i, o) in out.iter_mut().enumerate() {
                    *o = *o || r.tfar[i] == f32::NEG_INFINITY;
                }
            }
        }};
    }
    use {occlusion_packet, packet, set_lanes};

    impl Intersector for EmbreeAccel {
        fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
            if !valid_ray(ray, tmin, tmax) {
                return None;
            }
            // Flat quads first; Embree's ray then ends at their hit, and a hit of its is closer.
            let quad = self.flat.as_ref().and_then(|f| f.intersect(ray, tmin, tmax));
            let mut rh = rtc_rayhit(ray, tmin, quad.map_or(tmax, |h| h.t));
            let mut ctx = context(RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT);
            // SAFETY: a committed scene and properly initialised, 16-byte-aligned RTCRayHit.
            unsafe { rtcIntersect1(self.scene, &mut ctx, &mut rh) };
            self.hit_of(rh.hit.geomID, rh.hit.primID, rh.ray.tfar, rh.hit.u, rh.hit.v).or(quad)
        }

        fn occluded(&self, ray: &Ray, tmin: f32, tmax: f32) -> bool {
            self.flat.as_ref().is_some_and(|f| f.occluded(ray, tmin, tmax))
                || self.occluded_in(self.scene, ray, tmin, tmax)
        }

        fn shadowed(&self, ray: &Ray, tmax: f32) -> bool {
            self.flat.as_ref().is_some_and(|f| f.shadowed(ray, tmax))
                || self.occluded_in(self.shadow_scene, ray, 0.0, tmax)
        }

        fn intersect_coherent(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
            self.closest_hits(self.packet, rays, hits, true);
        }

        fn occluded_coherent(&self, rays: &[Ray], tmax: &[f32], blocked: &mut [bool]) {
            self.occlusions(self.packet, rays, tmax, blocked);
        }

        fn intersect_batch(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
            self.closest_hits(self.batch_packet, rays, hits, false);
        }

        fn occluded_batch(&self, rays: &[Ray], tmax: &[f32], blocked: &mut [bool]) {
            self.occlusions(self.batch_packet, rays, tmax, blocked);
        }

        fn name(&self) -> &'static str {
            "embree"
        }

        fn settings(&self) -> String {
            self.settings.clone()
        }
    }

    impl Drop for EmbreeAccel {
        fn drop(&mut self) {
            // SAFETY: each scene is released exactly once, before the buffers it reads (fields
            // drop after this body) and before the device (held by Arc).
            unsafe {
                if self.shadow_scene != self.scene {
                    rtcReleaseScene(self.shadow_scene);
                }
                rtcReleaseScene(self.scene);
            }
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn valid_ray_refuses_nan_and_inf_in_every_component() {
            let ok = Ray { o: Vec3A::new(1.0, -2.0, 3.0), d: Vec3A::new(0.0, 0.6, 0.8) };
            assert!(valid_ray(&ok, 0.0, f32::INFINITY));
            for bad in [f32::NAN, f32::INFINITY, -f32::INFINITY, 1e19] {
                for k in 0..3 {
                    let (mut o, mut d) = (ok, ok);
                    o.o[k] = bad;
                    d.d[k] = bad;
                    assert!(!valid_ray(&o, 0.0, f32::INFINITY), "origin component {k} = {bad}");
                    // A large but finite direction is fine; only non-finite ones are refused.
                    assert_eq!(valid_ray(&d, 0.0, f32::INFINITY), bad.is_finite(), "direction component {k} = {bad}");
                }
            }
            assert!(!valid_ray(&ok, 2.0, 1.0) && !valid_ray(&ok, -1.0, 1.0) && !valid_ray(&ok, 0.0, f32::NAN));
        }

        #[test]
        fn embree_errors_become_rust_errors() {
            let d = Device::new().unwrap();
            assert!(d.check().is_ok());
            // SAFETY: an unknown geometry type is reported through the error callback and
            // returns null; nothing is created.
            let g = unsafe { rtcNewGeometry(d.raw, 9999) };
            assert!(g.is_null());
            let e = d.check().unwrap_err().to_string();
            assert!(e.starts_with("Embree: error"), "{e}");
            assert!(d.check().is_ok(), "each error is reported once");
        }

        #[test]
        fn device_reports_version_3_13() {
            assert!(Device::new().unwrap().version().starts_with("3.13."));
        }

        #[test]
        fn auto_packet_is_the_widest_native_width() {
            let native = Device::new().unwrap().native_packets();
            let widest = [16, 8, 4].into_iter().zip(native.into_iter().rev()).find(|&(_, n)| n).map_or(4, |(w, _)| w);
            let scene = Scene::cornell_box();
            let auto = EmbreeAccel::build(&scene, EmbreeOptions::default()).unwrap();
            assert_eq!(auto.packet, widest, "native 4/8/16: {native:?}");
            for w in [1, 4, 8, 16] {
                let e = EmbreeAccel::build(&scene, EmbreeOptions { packet: w, ..Default::default() }).unwrap();
                assert_eq!(e.packet, w, "an explicit width is kept");
            }
            assert!(EmbreeAccel::build(&scene, EmbreeOptions { packet: 2, ..Default::default() }).is_err());
        }

        #[test]
        fn triangles_pair_by_default_only_without_the_robust_flag_on_avx512() {
            // Embree's quads beat its triangles only in its AVX-512 kernels and without the
            // robust flag; a choice made is kept; the header names the pairs only where a
            // scene has triangles.
            let d = EmbreeOptions::default();
            let fast = EmbreeOptions { robust: false, ..d };
            assert_eq!([16, 8, 4].map(|w| d.triangle_mode(w)), [TriangleMode::Native; 3]);
            let want = [TriangleMode::Pairs, TriangleMode::Native, TriangleMode::Native];
            assert_eq!([16, 8, 4].map(|w| fast.triangle_mode(w)), want);
            for m in [TriangleMode::Pairs, TriangleMode::Native, TriangleMode::User] {
                for o in [d, fast] {
                    assert_eq!(EmbreeOptions { triangles: Some(m), ..o }.triangle_mode(16), m);
                    assert_eq!(EmbreeOptions { triangles: Some(m), ..o }.triangle_mode(8), m);
                }
            }
            assert_eq!(
                fast.settings(fast.quad_mode(16), 16, true),
                "embree, quads native, triangles in pairs, robust off"
            );
            assert_eq!(fast.settings(fast.quad_mode(16), 16, false), "embree, quads native, robust off");
            assert_eq!(fast.settings(fast.quad_mode(8), 8, true), "embree, quads triangles, robust off");
            assert_eq!(d.settings(d.quad_mode(16), 16, true), "embree");
        }
    }
}
