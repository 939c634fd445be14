//! The checks behind kdray's fuzz targets, one function per target, each
//! taking the raw input bytes and panicking on a bug.
//!
//! The same file is compiled into the fuzz crate (`kdray-fuzz`, whose
//! targets call these functions) and into the main crate's
//! `tests/fuzz_corpus.rs` (which replays every committed corpus file on the
//! stable toolchain), so it uses only kdray's public API and `std`.
//!
//! Every value is decoded from the bytes deterministically by [`Input`]:
//! past the end of the input every read gives zero, so every byte string is
//! a valid input and short ones mean "the defaults".
//!
//! - [`check_build`] (target `build_tree`; cargo forbids a binary named
//!   `build`): a [`BuildConfig`] whose fields may be out of range,
//!   and triangles as raw `f32` bit patterns or as small integers on a
//!   scaled grid (degenerate, coincident and axis-aligned cases are common).
//!   A bad config must be [`Error::Config`] from both builders, a bad mesh an
//!   error from [`Mesh::new`]; otherwise both trees validate and agree with
//!   brute force on rays through the input's vertices and edge midpoints.
//! - [`check_traverse`]: arbitrary rays (NaN, infinite, `-0.0` and denormal
//!   parts, any interval) against fixed trees of a hostile scene, single
//!   rays and 4x4 packets, against brute force.
//! - [`check_obj`]: the bytes as an OBJ file, and split at NUL bytes into an
//!   OBJ, the MTL file it names and a texture; any error is fine, a panic is
//!   a bug, and whatever loads must build, validate and render.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use kdray::build::{build_exact, BuildConfig, Builder, MAX_BINS};
use kdray::kdtree::packet::{LaneMask, PACKET_LANES};
use kdray::kdtree::BruteForce;
use kdray::render::{Camera, RenderSettings, Renderer};
use kdray::runtime::MAX_THREADS;
use kdray::{Aabb, Error, Hit, KdTree, Mesh, Ray, Vec3};

/// The most triangles a `build` input makes, so that every input runs in
/// milliseconds.
const MAX_FUZZ_TRIANGLES: usize = 256;
/// The most triangles whose vertices and edge midpoints get rays.
const RAY_TRIANGLES: usize = 24;
/// Rays through one triangle's points (`rays_through`): 7 points, up to
/// 3 rays each.
const RAYS_PER_TRIANGLE: usize = 21;
/// The largest mesh whose trees are built a second time, by a rebuild and
/// by the exact builder on one thread, to check they come out the same.
const REBUILD_CHECK_TRIANGLES: usize = 96;
/// Brute-force triangle tests one `build` input may spend on its rays
/// (rays times triangles), so that the checks grow with the input no
/// faster than the build does and the target runs hundreds of inputs a
/// second: a mesh of 2,000 triangles gets a few dozen rays, one of 20 gets
/// hundreds.
const BRUTE_FORCE_BUDGET: usize = 24_000;
/// The most rays read from the input's tail in `build`, and ray records in
/// `traverse`.
const MAX_INPUT_RAYS: usize = 64;
/// The largest OBJ input loaded (tobj keeps everything in memory).
const MAX_OBJ_BYTES: usize = 1 << 16;

// ---------------------------------------------------------------------------
// Decoding bytes

/// A reader of values from fuzz input; past the end every read is zero.
struct Input<'a> {
    bytes: &'a [u8],
}

impl<'a> Input<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Input { bytes }
    }

    fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        let n = N.min(self.bytes.len());
        out[..n].copy_from_slice(&self.bytes[..n]);
        self.bytes = &self.bytes[n..];
        out
    }

    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }

    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }

    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }

    /// An `f32` from its raw bits: NaNs, infinities, denormals, anything.
    fn f32_bits(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }

    /// A float that is usually interesting: a special value, a quarter-step
    /// grid value, or raw bits.
    fn float(&mut self) -> f32 {
        const SPECIAL: [f32; 16] = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
            1e-45,
            f32::MAX,
            f32::EPSILON,
            1e-20,
            1e20,
            16_777_216.0,
            -f32::MIN_POSITIVE / 4.0,
        ];
        let tag = self.u8();
        match tag >> 6 {
            0 => SPECIAL[(tag & 15) as usize],
            1 | 2 => (self.u8() as i8) as f32 * 0.25,
            _ => self.f32_bits(),
        }
    }
}

/// A hit as comparable bits: the triangle and the bits of `t`.
fn hit_key(h: Option<Hit>) -> Option<(u32, u32)> {
    h.map(|h| (h.prim, h.t.to_bits()))
}

/// A hit with every field as bits (packets promise `u` and `v` too).
fn hit_bits(h: Option<Hit>) -> Option<(u32, u32, u32, u32)> {
    h.map(|h| (h.prim, h.t.to_bits(), h.u.to_bits(), h.v.to_bits()))
}

fn has_nan(ray: &Ray) -> bool {
    ray.origin.is_nan() || ray.dir.is_nan() || ray.t_min.is_nan() || ray.t_max.is_nan()
}

// ---------------------------------------------------------------------------
// Checking one tree against brute force

/// Check `tree` (built over `mesh`) against brute force on every ray:
/// the same closest hit (triangle and bits of `t`), `occluded` exactly when
/// there is a hit, and nothing at all for untraceable rays.
fn check_tree(what: &str, mesh: &Mesh, tree: &KdTree, reference: &BruteForce, rays: &[Ray]) {
    if let Err(e) = tree.validate(mesh) {
        panic!("{what}: the tree does not validate: {e}");
    }
    assert_eq!(
        tree.stats().prims,
        mesh.len(),
        "{what}: stats count the prims"
    );
    for ray in rays {
        let want = reference.intersect(ray);
        let got = tree.intersect(ray);
        let occluded = tree.occluded(ray);
        assert_eq!(
            hit_key(got),
            hit_key(want),
            "{what}: intersect differs from brute force for {ray:?}: tree {got:?}, brute force {want:?}"
        );
        assert_eq!(
            occluded,
            want.is_some(),
            "{what}: occluded is {occluded} for {ray:?}, brute force hits {want:?}"
        );
        assert_eq!(
            reference.occluded(ray),
            want.is_some(),
            "{what}: brute-force occluded disagrees with its intersect for {ray:?}"
        );
        if !ray.is_traceable() || has_nan(ray) {
            assert!(
                want.is_none() && got.is_none() && !occluded,
                "{what}: an untraceable ray {ray:?} hit {got:?}"
            );
        }
        if let Some(h) = got {
            assert!(
                h.t > ray.t_min && h.t < ray.t_max && (h.prim as usize) < mesh.len(),
                "{what}: hit {h:?} outside the ray's interval or the mesh for {ray:?}"
            );
        }
    }
}

/// Rays through the vertices, edge midpoints and centroids of up to
/// `triangles` (at most [`RAY_TRIANGLES`]) triangles spread over the mesh:
/// from points around the mesh's box, and along each axis.
fn rays_through(mesh: &Mesh, triangles: usize) -> Vec<Ray> {
    let n = mesh.len();
    if n == 0 {
        return Vec::new();
    }
    let bounds = mesh.bounds();
    let center = bounds.center();
    let reach = bounds.extent().length().max(1.0);
    // Origins a diagonal away in directions that are axis-aligned, diagonal
    // and skew, so every sign pattern and dominant axis comes up.
    let away = [
        Vec3::new(1.0, 1.0, 1.0),
        Vec3::new(-1.0, 0.5, 0.25),
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::new(0.3, -1.0, 0.7),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(-0.7, -0.2, -1.0),
    ];
    let stride = n.div_ceil(triangles.clamp(1, RAY_TRIANGLES)).max(1);
    let mut rays = Vec::new();
    for (k, i) in (0..n).step_by(stride).enumerate() {
        let [a, b, c] = mesh.triangle(i);
        let targets = [
            a,
            b,
            c,
            (a + b) * 0.5,
            (b + c) * 0.5,
            (c + a) * 0.5,
            (a + b + c) / 3.0,
        ];
        for (j, target) in targets.into_iter().enumerate() {
            let origin = center + away[(k + j) % away.len()] * reach;
            let dir = target - origin;
            if dir != Vec3::ZERO {
                rays.push(Ray::new(origin, dir));
            }
            // Along an axis, through the target: in split planes when the
            // geometry is axis-aligned.
            let axis = (k + j) % 3;
            let mut d = Vec3::ZERO;
            d[axis] = if j % 2 == 0 { 1.0 } else { -1.0 };
            rays.push(Ray::new(target - d * reach, d));
            // From the centre, with a finite interval ending at the target.
            let dir = target - center;
            if dir != Vec3::ZERO {
                rays.push(Ray::with_interval(center, dir, 0.0, 1.0 + f32::EPSILON));
            }
        }
    }
    rays
}

/// Up to `max` rays from the rest of the input.
fn rays_from(input: &mut Input, bounds: Aabb, max: usize) -> Vec<Ray> {
    let mut rays = Vec::new();
    while !input.is_empty() && rays.len() < max {
        rays.push(read_ray(input, bounds));
    }
    rays
}

/// One ray: free, aimed into `bounds`, or with an interval (the tag's
/// bits say which).
fn read_ray(input: &mut Input, bounds: Aabb) -> Ray {
    let tag = input.u8();
    let origin = Vec3::new(input.float(), input.float(), input.float());
    let dir = if tag & 1 == 0 {
        Vec3::new(input.float(), input.float(), input.float())
    } else {
        // Aimed at a point of the box given in 1/255 steps per axis.
        let t = Vec3::new(input.u8() as f32, input.u8() as f32, input.u8() as f32) / 255.0;
        bounds.min + (bounds.max - bounds.min) * t - origin
    };
    let (t_min, t_max) = if tag & 2 == 0 {
        (0.0, f32::INFINITY)
    } else {
        (input.float(), input.float())
    };
    Ray::with_interval(origin, dir, t_min, t_max)
}

// ---------------------------------------------------------------------------
// The `build` target

/// Decode a [`BuildConfig`]: a preset, then any field (chosen by a 16-bit
/// mask) set to a value that may be out of its range.
fn read_config(input: &mut Input) -> BuildConfig {
    let mut config = match input.u8() % 3 {
        0 => BuildConfig::fast(),
        1 => BuildConfig::balanced(),
        // What the removed `BuildConfig::exact()` preset was, so the corpus
        // decodes to the configurations it was found with.
        _ => {
            let mut c = BuildConfig::fast().with_bins(256).with_skipping(false);
            c.sweep_threshold = 256;
            c
        }
    };
    // One thread unless asked: a pool per input would dominate the run time.
    config.threads = 1;
    let mask = input.u16();
    let set = |bit: u32| mask & (1 << bit) != 0;
    if set(0) {
        config.threads = match input.u8() % 6 {
            5 => MAX_THREADS + 1,
            t => t as usize,
        };
    }
    if set(1) {
        config.cost.cost_traversal = input.float();
    }
    if set(2) {
        config.cost.cost_intersect = input.float();
    }
    if set(3) {
        config.empty_bonus = input.float();
    }
    if set(4) {
        config.bins = input.u16() as usize % (MAX_BINS + 4);
    }
    if set(5) {
        config.skipping = !config.skipping;
    }
    if set(6) {
        config.sweep_threshold = input.u16() as usize % (MAX_BINS + 4);
    }
    if set(7) {
        config.max_leaf_prims = match input.u8() {
            255 => (1 << 20) + 1,
            v => v as usize % 40,
        };
    }
    if set(8) {
        config.max_depth = match input.u8() {
            255 => None,
            v => Some(v as usize % 70),
        };
    }
    if set(9) {
        config.cluster_bins_per_thread = input.u32() as usize % ((1 << 16) + 4);
    }
    if set(10) {
        config.cluster_factor = input.u8() as usize % 70;
    }
    if set(11) {
        config.task_pool_capacity = match input.u16() {
            u16::MAX => (1 << 20) + 1,
            v => v as usize,
        };
    }
    if set(12) {
        config.spawn_depth = input.u8() as usize % 20;
    }
    if set(13) {
        config.serial_threshold = input.u16() as usize;
    }
    if set(14) {
        config.memory_budget = match input.u32() {
            u32::MAX => None,
            v => Some(v as usize),
        };
    }
    if set(15) {
        // From below 1 (an error) through small bounds to none at all.
        config.max_duplication = match input.u8() {
            255 => f32::INFINITY,
            v => v as f32 / 16.0,
        };
    }
    config
}

/// The vertices and triangles of a `build` input, before [`Mesh::new`]
/// checks them.
struct RawMesh {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

impl RawMesh {
    /// Whether [`Mesh::new`] must accept it: every coordinate finite and
    /// every index in range.
    fn is_valid(&self) -> bool {
        let n = self.positions.len();
        self.positions.iter().all(|p| p.is_finite())
            && self.triangles.iter().flatten().all(|&v| (v as usize) < n)
    }
}

/// Decode the geometry. A header byte picks raw `f32` bits or grid
/// coordinates (a signed byte times a scale, plus an offset), a triangle
/// soup or indexed triangles, and how many shifted copies to make.
fn read_mesh(input: &mut Input) -> RawMesh {
    const SCALES: [f32; 8] = [1.0, 0.25, 1.0 / 3.0, 1e-3, 1e3, 1e-30, 1e30, 1e-41];
    const OFFSETS: [f32; 4] = [0.0, -3.5, 16_777_216.0, 1e20];
    let header = input.u8();
    let raw = header & 1 != 0;
    let indexed = header & 2 != 0;
    let scale = SCALES[((header >> 2) & 7) as usize];
    let offset = OFFSETS[((header >> 5) & 3) as usize];
    let copies = if header & 0x80 != 0 {
        1 + input.u8() as usize * 8
    } else {
        1
    };
    let coord = |input: &mut Input| {
        if raw {
            input.f32_bits()
        } else {
            (input.u8() as i8) as f32 * scale + offset
        }
    };
    let point = |input: &mut Input| Vec3::new(coord(input), coord(input), coord(input));
    let count = |input: &mut Input| match input.u8() {
        255 => input.u16() as usize % (MAX_FUZZ_TRIANGLES + 1),
        n => n as usize,
    };

    let mut mesh = RawMesh {
        positions: Vec::new(),
        triangles: Vec::new(),
    };
    if indexed {
        // Vertices, then triangles as byte indices; 255 is out of range.
        let vertices = count(input);
        mesh.positions = (0..vertices).map(|_| point(input)).collect();
        let triangles = count(input).min(MAX_FUZZ_TRIANGLES);
        let index = |input: &mut Input| match input.u8() {
            255 => vertices as u32 + input.u8() as u32,
            v => v as u32 % vertices.max(1) as u32,
        };
        mesh.triangles = (0..triangles)
            .map(|_| [index(input), index(input), index(input)])
            .collect();
    } else {
        let triangles = count(input).min(MAX_FUZZ_TRIANGLES);
        for i in 0..triangles as u32 {
            mesh.positions
                .extend([point(input), point(input), point(input)]);
            mesh.triangles.push([3 * i, 3 * i + 1, 3 * i + 2]);
        }
    }

    // Shifted copies on a lattice of the grid step: many triangles from a
    // short input, with shared planes and touching boxes.
    let copies = copies.min(MAX_FUZZ_TRIANGLES / mesh.triangles.len().max(1));
    if copies > 1 {
        let step = if raw { 1.0 } else { scale * 4.0 };
        let (positions, triangles) = (mesh.positions.clone(), mesh.triangles.clone());
        for c in 1..copies {
            let shift = Vec3::new((c % 7) as f32, (c / 7 % 5) as f32, (c / 35) as f32) * step;
            let base = mesh.positions.len() as u32;
            mesh.positions.extend(positions.iter().map(|&p| p + shift));
            mesh.triangles
                .extend(triangles.iter().map(|t| t.map(|v| v.wrapping_add(base))));
        }
    }
    mesh
}

/// What a build may fail with when its config and mesh are valid: only a
/// resource limit the config set.
fn check_build_error(what: &str, config: &BuildConfig, e: &Error) {
    match e {
        Error::ResourceLimit { .. } if config.memory_budget.is_some() => {}
        _ => panic!("{what}: a valid config and mesh failed to build: {e} ({config:?})"),
    }
}

/// The `build` target: decode a config and a mesh, build with both
/// builders, and hold the trees to the validator and to brute force.
pub fn check_build(data: &[u8]) {
    let mut input = Input::new(data);
    let config = read_config(&mut input);
    let raw = read_mesh(&mut input);

    // A bad mesh is an error, never a panic, and only a bad mesh is.
    let valid = raw.is_valid();
    let mesh = match Mesh::new(raw.positions, raw.triangles) {
        Ok(mesh) => {
            assert!(valid, "Mesh::new accepted non-finite or out-of-range input");
            mesh
        }
        Err(e) => {
            assert!(!valid, "Mesh::new rejected a valid mesh: {e}");
            return;
        }
    };

    // A bad config is Error::Config from both builders.
    let builder = Builder::new(config.clone());
    let fast = builder.build(&mesh);
    let exact = build_exact(&mesh, &config);
    if let Err(e) = config.validate() {
        assert!(matches!(e, Error::Config { .. }), "validate: {e}");
        for (what, result) in [("Builder::build", &fast), ("build_exact", &exact)] {
            match result {
                Err(Error::Config { .. }) => {}
                Err(other) => {
                    panic!("{what}: bad config {config:?} gave {other}, not Error::Config")
                }
                Ok(_) => panic!("{what}: accepted a bad config {config:?} ({e})"),
            }
        }
        return;
    }

    // Both trees validate and agree with brute force.
    // Rays within the brute-force budget: half through the mesh's own
    // points (a few triangles' worth at least), half from the input.
    let affordable = BRUTE_FORCE_BUDGET / mesh.len().max(1);
    let mut rays = rays_through(&mesh, (affordable / 2 / RAYS_PER_TRIANGLE).max(2));
    let from_input = (affordable / 2).clamp(8, MAX_INPUT_RAYS);
    rays.extend(rays_from(&mut input, mesh.bounds(), from_input));
    let reference = BruteForce::new(&mesh);
    match &fast {
        Ok(tree) => {
            check_tree("Builder::build", &mesh, tree, &reference, &rays);
            // A rebuild into the same tree makes the same tree (checked on
            // the smaller meshes, where it costs little next to the rest).
            if mesh.len() <= REBUILD_CHECK_TRIANGLES {
                let mut again = tree.clone();
                match builder.rebuild(&mesh, &mut again) {
                    Ok(()) => assert!(again == *tree, "Builder::rebuild made a different tree"),
                    Err(e) => check_build_error("Builder::rebuild", &config, &e),
                }
            }
        }
        Err(e) => check_build_error("Builder::build", &config, e),
    }
    match &exact {
        Ok(tree) => {
            check_tree("build_exact", &mesh, tree, &reference, &rays);
            // The exact tree does not depend on the thread count.
            if config.threads != 1
                && mesh.len() >= config.serial_threshold
                && mesh.len() <= REBUILD_CHECK_TRIANGLES
            {
                let serial = build_exact(&mesh, &config.clone().with_threads(1));
                if let Ok(serial) = serial {
                    assert!(
                        serial == *tree,
                        "build_exact on {} threads differs from one thread",
                        config.threads
                    );
                }
            }
        }
        Err(e) => check_build_error("build_exact", &config, e),
    }
}

// ---------------------------------------------------------------------------
// The `traverse` target

/// The fixed scene of `traverse` and its trees, built once.
struct Fixture {
    mesh: Mesh,
    reference: BruteForce,
    trees: Vec<(&'static str, KdTree)>,
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        use kdray::generate;
        // Hostile geometry in and around the unit cube: a closed sphere,
        // squares in the planes x, y, z = i/4, a soup, coincident, zero-area
        // and needle triangles, and the cube itself.
        let sphere = generate::icosphere(2)
            .transformed(0.5, Vec3::splat(0.5))
            .expect("finite");
        let mesh = Mesh::concat(&[
            &sphere,
            &generate::axis_grid(4),
            &generate::random_soup(150, 7),
            &generate::coincident(4),
            &generate::zero_area_mix(24, 3),
            &generate::needles(16, 5),
            &generate::cube(),
        ])
        .expect("finite");
        let build = |config: BuildConfig| Builder::new(config).build(&mesh).expect("builds");
        let mut leafy = BuildConfig::balanced().with_threads(1);
        leafy.max_leaf_prims = 4;
        leafy.empty_bonus = 0.0;
        let trees = vec![
            ("fast", build(BuildConfig::fast().with_threads(1))),
            ("balanced, 4 per leaf", build(leafy)),
            (
                "exact",
                build_exact(&mesh, &BuildConfig::default().with_threads(1)).expect("builds"),
            ),
        ];
        for (what, tree) in &trees {
            tree.validate(&mesh)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
        }
        Fixture {
            reference: BruteForce::new(&mesh),
            mesh,
            trees,
        }
    })
}

/// A packet of 16 rays: a base ray and small per-lane changes of its origin
/// and direction (so the lanes mostly agree and the packet path runs), and
/// a lane mask.
fn read_packet(input: &mut Input, bounds: Aabb) -> ([Ray; PACKET_LANES], LaneMask) {
    let base = read_ray(input, bounds);
    let mask = input.u16();
    let spread = input.float().abs();
    let rays = std::array::from_fn(|_| {
        let mut nudge = || (input.u8() as i8) as f32 / 128.0 * spread;
        let mut ray = base;
        ray.origin += Vec3::new(nudge(), nudge(), 0.0);
        ray.dir += Vec3::new(0.0, nudge(), nudge());
        ray
    });
    (rays, mask)
}

/// The `traverse` target: rays from the bytes against fixed trees and brute
/// force; every fourth record is a 4x4 packet.
pub fn check_traverse(data: &[u8]) {
    let fx = fixture();
    let bounds = fx.mesh.bounds();
    let mut input = Input::new(data);
    let mut records = 0;
    while !input.is_empty() && records < MAX_INPUT_RAYS {
        records += 1;
        if input.u8() % 4 != 3 {
            // A single ray, and the same ray in every lane of a packet.
            let ray = read_ray(&mut input, bounds);
            for (what, tree) in &fx.trees {
                check_tree(what, &fx.mesh, tree, &fx.reference, &[ray]);
            }
            continue;
        }
        let (rays, mask) = read_packet(&mut input, bounds);
        for (what, tree) in &fx.trees {
            check_tree(what, &fx.mesh, tree, &fx.reference, &rays);
            check_packet(what, tree, &rays, mask);
        }
    }
}

/// Packets answer, lane for lane, exactly what single rays answer.
fn check_packet(what: &str, tree: &KdTree, rays: &[Ray; PACKET_LANES], mask: LaneMask) {
    let hits = tree.intersect_packet(rays, mask);
    let occluded = tree.occluded_packet(rays, mask);
    for (lane, ray) in rays.iter().enumerate() {
        let on = mask & (1 << lane) != 0;
        let want = if on { tree.intersect(ray) } else { None };
        assert_eq!(
            hit_bits(hits.hits[lane]),
            hit_bits(want),
            "{what}: packet lane {lane} (mask {mask:#06x}) differs from the single ray {ray:?}"
        );
        let want = on && tree.occluded(ray);
        assert_eq!(
            occluded.occluded & (1 << lane) != 0,
            want,
            "{what}: packet occlusion of lane {lane} (mask {mask:#06x}) differs from the single ray {ray:?}"
        );
    }
}

// ---------------------------------------------------------------------------
// The `obj` target

/// A folder of its own for each call, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Scratch {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("kdray-fuzz-obj-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("make a scratch folder");
        Scratch(dir)
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.0.join(name);
        std::fs::write(&path, bytes).expect("write a scratch file");
        path
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The `obj` target: the bytes as an OBJ file alone, and split at the
/// first two NUL bytes into an OBJ (with `mtllib fuzz.mtl` put first), its
/// MTL file and a texture `t.png`.
pub fn check_obj(data: &[u8]) {
    // Files the input could name that block or never end when read.
    let names_device = ["/dev", "/proc", "/sys", "/run"]
        .iter()
        .any(|d| data.windows(d.len()).any(|w| w == d.as_bytes()));
    if data.len() > MAX_OBJ_BYTES || names_device {
        return;
    }
    let scratch = Scratch::new();

    // The bytes as one OBJ file.
    let path = scratch.write("alone.obj", data);
    check_obj_file(&path);

    // OBJ, MTL and texture.
    let mut parts = data.splitn(3, |&b| b == 0);
    let (obj, mtl, texture) = (
        parts.next().unwrap_or_default(),
        parts.next().unwrap_or_default(),
        parts.next().unwrap_or_default(),
    );
    let mut text = b"mtllib fuzz.mtl\n".to_vec();
    text.extend_from_slice(obj);
    scratch.write("fuzz.mtl", mtl);
    scratch.write("t.png", texture);
    let path = scratch.write("with-mtl.obj", &text);
    check_obj_file(&path);
}

/// Load one OBJ file both ways; whatever loads must agree, build, validate
/// and render.
fn check_obj_file(path: &Path) {
    let mesh = kdray::scene::obj::load_mesh(path);
    let scene = kdray::scene::obj::load_scene(path);
    match (&mesh, &scene) {
        // The same triangles in the same order (tobj may split the
        // vertices into models differently when it knows the materials).
        (Ok(mesh), Ok(loaded)) => {
            let scene_mesh = loaded.scene.mesh();
            assert_eq!(
                scene_mesh.len(),
                mesh.len(),
                "load_scene and load_mesh count different triangles"
            );
            for i in 0..mesh.len() {
                assert_eq!(
                    scene_mesh.triangle(i),
                    mesh.triangle(i),
                    "load_scene and load_mesh differ at triangle {i}"
                );
            }
        }
        (Err(e), Ok(_)) => panic!("load_mesh failed ({e}) where load_scene loaded"),
        _ => {}
    }
    if let Ok(mesh) = &mesh {
        let tree = Builder::new(BuildConfig::fast().with_threads(1))
            .build(mesh)
            .unwrap_or_else(|e| panic!("a loaded mesh does not build: {e}"));
        let rays = rays_through(mesh, RAY_TRIANGLES);
        check_tree("loaded mesh", mesh, &tree, &BruteForce::new(mesh), &rays);
        if let Ok(loaded) = &scene {
            render_small(&tree, loaded);
        }
    }
}

/// Render a tiny frame of a loaded scene (materials, normals, texture
/// coordinates and textures all as the file gave them).
fn render_small(tree: &KdTree, loaded: &kdray::scene::obj::LoadedScene) {
    thread_local! {
        static RENDERER: RefCell<Option<Renderer>> = const { RefCell::new(None) };
    }
    // With two lights, so shading and shadow rays run too.
    let mut scene = loaded.scene.clone();
    scene.lights = Camera::standard_lights(scene.mesh().bounds(), 2);
    let camera = Camera::standard_view(scene.mesh().bounds(), 4, 4);
    RENDERER.with(|r| {
        let mut r = r.borrow_mut();
        let renderer = r.get_or_insert_with(|| {
            Renderer::new(RenderSettings::default(), 1).expect("a one-thread renderer")
        });
        let frame = renderer
            .render(tree, &scene, &camera)
            .unwrap_or_else(|e| panic!("rendering a loaded scene failed: {e}"));
        assert_eq!(frame.pixels().len(), 16, "a 4x4 frame has 16 pixels");
    });
}

// ---------------------------------------------------------------------------
// The `prims` target

/// The most primitives a `prims` input makes.
const MAX_FUZZ_PRIMS: usize = 256;

/// One primitive of `prims`: its box, and the triangle inside it that a
/// ray hits (none for an empty box).
struct BoxedTriangle {
    bounds: Aabb,
    triangle: Option<[Vec3; 3]>,
}

/// Decode a primitive: two points (special values, grid values or raw
/// bits) make a box, ordered, as given (possibly inverted, so empty), a
/// point, or the empty box; its triangle spans the box corner to corner or
/// sits inside it.
fn read_boxed_triangle(input: &mut Input) -> BoxedTriangle {
    let tag = input.u8();
    let mut point = || Vec3::new(input.float(), input.float(), input.float());
    let (a, b) = (point(), point());
    let bounds = match tag & 3 {
        0 => Aabb::new(a.min(b), a.max(b)),
        1 => Aabb::new(a, b),
        2 => Aabb::new(a, a),
        _ => Aabb::EMPTY,
    };
    if bounds.is_empty() || !bounds.is_finite() {
        return BoxedTriangle {
            bounds,
            triangle: None,
        };
    }
    // Corners at fractions of the box, by weights that cannot overflow,
    // clamped into it (denormal products round out of it).
    let at =
        |f: Vec3| (bounds.min * (Vec3::ONE - f) + bounds.max * f).clamp(bounds.min, bounds.max);
    let triangle = if tag & 4 == 0 {
        // From corner to corner: the triangle's box is the box.
        [
            bounds.min,
            bounds.max,
            Vec3::new(bounds.max.x, bounds.min.y, bounds.max.z),
        ]
    } else {
        [
            at(Vec3::new(0.25, 0.5, 0.75)),
            at(Vec3::new(0.75, 0.25, 0.5)),
            at(Vec3::new(0.5, 0.75, 0.25)),
        ]
    };
    BoxedTriangle {
        bounds,
        triangle: Some(triangle),
    }
}

/// The `prims` target: a config and boxes, each with a triangle inside it,
/// built with [`Builder::build_prims`] (the `Primitives` path, boxes only).
/// A bad config is [`Error::Config`], a box that is neither empty nor
/// finite an [`Error::Geometry`]; otherwise the tree validates against the
/// boxes, never offers a primitive with an empty box, and its closest hit
/// and occlusion over the triangles equal brute force over them, bit for
/// bit.
pub fn check_prims(data: &[u8]) {
    let mut input = Input::new(data);
    let config = read_config(&mut input);
    let n = match input.u8() {
        255 => input.u16() as usize % (MAX_FUZZ_PRIMS + 1),
        n => n as usize % (MAX_FUZZ_PRIMS + 1),
    };
    let prims: Vec<BoxedTriangle> = (0..n).map(|_| read_boxed_triangle(&mut input)).collect();
    let boxes: Vec<Aabb> = prims.iter().map(|p| p.bounds).collect();
    let builder = Builder::new(config.clone());
    let result = builder.build_prims(&boxes[..]);
    if let Err(e) = config.validate() {
        assert!(
            matches!(result, Err(Error::Config { .. })),
            "build_prims: bad config {config:?} ({e}) gave {result:?}"
        );
        return;
    }
    let bad = boxes
        .iter()
        .position(|b| b.min.is_nan() || b.max.is_nan() || (!b.is_empty() && !b.is_finite()));
    let tree = match (result, bad) {
        (Err(Error::Geometry(_)), Some(_)) => return,
        (other, Some(i)) => panic!("build_prims: box {i} {:?} gave {other:?}", boxes[i]),
        (Err(e), None) => return check_build_error("build_prims", &config, &e),
        (Ok(tree), None) => tree,
    };
    if let Err(e) = tree.validate_with(n, |i| boxes[i]) {
        panic!("build_prims: the tree does not validate: {e}");
    }
    // The triangles as a mesh, for rays through their points.
    let hittable: Vec<(u32, [Vec3; 3])> = prims
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.triangle.map(|t| (i as u32, t)))
        .collect();
    let positions: Vec<Vec3> = hittable.iter().flat_map(|(_, t)| *t).collect();
    let indices = (0..hittable.len() as u32)
        .map(|k| [3 * k, 3 * k + 1, 3 * k + 2])
        .collect();
    let mesh = Mesh::new(positions, indices).expect("finite triangles");
    let affordable = BRUTE_FORCE_BUDGET / mesh.len().max(1);
    let mut rays = rays_through(&mesh, (affordable / 2 / RAYS_PER_TRIANGLE).max(2));
    let bounds = if mesh.is_empty() {
        Aabb::new(Vec3::ZERO, Vec3::ONE)
    } else {
        mesh.bounds()
    };
    rays.extend(rays_from(
        &mut input,
        bounds,
        (affordable / 2).clamp(8, MAX_INPUT_RAYS),
    ));
    let one = |i: u32, ray: &Ray| {
        let t = prims[i as usize]
            .triangle
            .unwrap_or_else(|| panic!("the tree offered primitive {i}, whose box is empty"));
        kdray::kdtree::brute_force_intersect_triangles(std::iter::once((i, t)), ray)
    };
    for ray in &rays {
        let want = kdray::kdtree::brute_force_intersect_triangles(hittable.iter().copied(), ray);
        let got = tree.intersect_with(ray, |i| one(i, ray));
        assert_eq!(
            hit_bits(got),
            hit_bits(want),
            "build_prims: intersect_with differs from brute force for {ray:?}: tree {got:?}, brute force {want:?}"
        );
        let occluded = tree.occluded_with(ray, |i| one(i, ray).is_some());
        assert_eq!(
            occluded,
            want.is_some(),
            "build_prims: occluded_with is {occluded} for {ray:?}, brute force hits {want:?}"
        );
    }
    // A rebuild into the same tree makes the same tree.
    if n <= REBUILD_CHECK_TRIANGLES {
        let mut again = tree.clone();
        match builder.rebuild_prims(&boxes[..], &mut again) {
            Ok(()) => assert!(again == tree, "rebuild_prims made a different tree"),
            Err(e) => check_build_error("rebuild_prims", &config, &e),
        }
    }
}

// ---------------------------------------------------------------------------
// The `instances` target

/// The most instances an `instances` input places.
const MAX_FUZZ_INSTANCES: usize = 24;

/// How far from the scene (in scene extents) the rays of `instances` start:
/// the two-level structure is exact out to about 60 (see
/// `kdray::scene::instance::PAD_REACH`).
const INSTANCE_RAY_REACH: f32 = 40.0;

/// The objects of `instances`, their exact trees built once: a cube, a
/// sphere, a needle-and-zero-area mix, and an empty object.
fn instance_objects() -> &'static [KdTree] {
    static OBJECTS: OnceLock<Vec<KdTree>> = OnceLock::new();
    OBJECTS.get_or_init(|| {
        use kdray::generate;
        let config = BuildConfig::default().with_threads(1);
        [
            generate::cube(),
            generate::icosphere(1),
            Mesh::concat(&[&generate::needles(6, 2), &generate::zero_area_mix(6, 3)])
                .expect("finite"),
        ]
        .iter()
        .map(|m| build_exact(m, &config).expect("builds"))
        .chain([KdTree::empty()])
        .collect()
    })
}

/// One transform: a rotation, scale and translation from grid values; any
/// twelve numbers (special values and raw bits); a singular one (a zero
/// scale on an axis); or a huge or tiny scale.
fn read_transform(input: &mut Input) -> kdray::glam::Affine3A {
    use kdray::glam::{Affine3A, Quat};
    let tag = input.u8();
    let grid = |input: &mut Input| (input.u8() as i8) as f32 * 0.25;
    let turned = |input: &mut Input, scale: Vec3| {
        let axis = Vec3::new(grid(input), grid(input), grid(input)).normalize_or(Vec3::Y);
        let angle = grid(input);
        let at = Vec3::new(grid(input), grid(input), grid(input)) * 4.0;
        Affine3A::from_scale_rotation_translation(scale, Quat::from_axis_angle(axis, angle), at)
    };
    match tag % 4 {
        0 => {
            let s = |input: &mut Input| 0.25 + (input.u8() % 32) as f32 * 0.125;
            let scale = Vec3::new(s(input), s(input), s(input));
            turned(input, scale)
        }
        1 => Affine3A::from_cols_array(&std::array::from_fn(|_| input.float())),
        2 => {
            let mut scale = Vec3::ONE;
            scale[(input.u8() % 3) as usize] = 0.0;
            turned(input, scale)
        }
        _ => {
            const SCALES: [f32; 4] = [1e20, 1e-20, 1e12, 1e-12];
            let scale = Vec3::splat(SCALES[(input.u8() % 4) as usize]);
            turned(input, scale)
        }
    }
}

/// True for a transform the structure must accept: finite, with a linear
/// part far from singular and well conditioned (so its inverse is close to
/// the true one) and a translation far from overflow (so the world boxes
/// are finite).
fn plainly_invertible(a: &kdray::glam::Affine3A) -> bool {
    let det = a.matrix3.determinant().abs();
    let size = a
        .matrix3
        .to_cols_array()
        .iter()
        .fold(0f32, |m, x| m.max(x.abs()));
    // The condition number `‖L‖∞ ‖L⁻¹‖∞`, in f64, well under
    // `kdray::scene::instance::MAX_CONDITION`.
    let l = a.matrix3.as_dmat3();
    let norm =
        |m: kdray::glam::DMat3| (m.x_axis.abs() + m.y_axis.abs() + m.z_axis.abs()).max_element();
    let condition = norm(l) * norm(l.inverse());
    a.is_finite()
        && (1e-6..=1e6).contains(&det)
        && size <= 1e3
        && condition <= 1e5
        && a.translation.abs().max_element() <= 1e30
}

/// The `instances` target: instances of fixed objects placed by transforms
/// from the bytes (including singular, huge and non-finite ones), then
/// moved by a second set. A bad object index or a transform that is not
/// finite and invertible is an [`Error::Geometry`] (and a failed update
/// leaves the structure as it was); a plainly invertible set is accepted,
/// and whatever is accepted validates and answers exactly as the two-level
/// brute force ([`Instances::brute_force_intersect`]) on rays aimed at the
/// instances and rays from the input, starting within
/// [`INSTANCE_RAY_REACH`] scene extents.
pub fn check_instances(data: &[u8]) {
    use kdray::scene::instance::Instances;
    let objects = instance_objects();
    let mut input = Input::new(data);
    let count = input.u8() as usize % (MAX_FUZZ_INSTANCES + 1);
    let which: Vec<usize> = (0..count)
        .map(|_| input.u8() as usize % (objects.len() + 1))
        .collect();
    let transforms: Vec<kdray::glam::Affine3A> =
        (0..count).map(|_| read_transform(&mut input)).collect();
    let builder = Builder::new(BuildConfig::default().with_threads(1));
    let result = Instances::new(builder, objects.to_vec(), &which, &transforms);
    let in_range = which.iter().all(|&o| o < objects.len());
    let plain = transforms.iter().all(plainly_invertible);
    let mut scene = match result {
        Ok(scene) => {
            assert!(in_range, "Instances::new accepted an object out of range");
            scene
        }
        Err(Error::Geometry(e)) => {
            assert!(
                !(in_range && plain),
                "Instances::new refused plain transforms: {e}"
            );
            return;
        }
        Err(e) => panic!("Instances::new failed with {e}, not a geometry error"),
    };
    check_instance_rays(&scene, &mut input);
    // A second frame: refused and left as it was, or moved and exact.
    let moved: Vec<kdray::glam::Affine3A> =
        (0..count).map(|_| read_transform(&mut input)).collect();
    let before = (scene.instances().to_vec(), scene.world_boxes().to_vec());
    match scene.update(&moved) {
        Ok(()) => check_instance_rays(&scene, &mut input),
        Err(Error::Geometry(e)) => {
            assert!(
                !moved.iter().all(plainly_invertible),
                "update refused plain transforms: {e}"
            );
            assert!(
                before == (scene.instances().to_vec(), scene.world_boxes().to_vec()),
                "a failed update changed the structure"
            );
        }
        Err(e) => panic!("Instances::update failed with {e}, not a geometry error"),
    }
}

/// Validate `scene` and hold it to its brute force on rays at its
/// instances and rays from the input.
fn check_instance_rays(scene: &kdray::scene::instance::Instances, input: &mut Input) {
    if let Err(e) = scene.validate() {
        panic!("instances: the structure does not validate: {e}");
    }
    if scene.prim_count() == 0 {
        return;
    }
    let bounds = scene.bounds();
    let centre = bounds.center();
    let extent = bounds.extent().max_element();
    if !(centre.is_finite() && extent.is_finite()) {
        return;
    }
    // At a few triangles of every instance, from a few extents away.
    let mut rays = Vec::new();
    let step = (scene.prim_count() / 48).max(1);
    for (k, prim) in (0..scene.prim_count() as u32).step_by(step).enumerate() {
        let [a, b, c] = scene.triangle(prim);
        let target = (a + b + c) / 3.0;
        let away = Vec3::new((k % 3) as f32 - 1.0, 1.0, (k % 5) as f32 * 0.5 - 1.0);
        let origin = centre + away * (2.0 * extent);
        rays.push(Ray::new(origin, target - origin));
    }
    // From the input: origins within the reach, any direction.
    while !input.is_empty() && rays.len() < 48 + MAX_INPUT_RAYS {
        let f = |input: &mut Input| (input.u8() as i8) as f32 / 127.0 * INSTANCE_RAY_REACH;
        let origin = centre + Vec3::new(f(input), f(input), f(input)) * extent;
        let dir = Vec3::new(input.float(), input.float(), input.float());
        rays.push(Ray::new(origin, dir));
    }
    for ray in &rays {
        let want = scene.brute_force_intersect(ray);
        let got = scene.intersect(ray);
        assert_eq!(
            hit_bits(got),
            hit_bits(want),
            "instances: intersect differs from the two-level brute force for {ray:?}: {got:?} against {want:?}"
        );
        assert_eq!(
            scene.occluded(ray),
            want.is_some(),
            "instances: occluded disagrees with brute force for {ray:?} ({want:?})"
        );
    }
}
