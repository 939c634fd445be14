//! `kdray animate`: an animated scene, its dynamic tree rebuilt from
//! scratch every frame, rendered to PNG frames, with per-frame build and
//! render times and a summary.
//!
//! With no model and no keyframes it animates the built-in scene; this is
//! also what `kdray` with no arguments (`cargo run --release`) does, for a
//! short run.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use kdray::build::{BuildConfig, Builder};
use kdray::metrics::ms;
use kdray::render::{Camera, Frame, RenderSettings, Renderer};
use kdray::runtime::WorkerPool;
use kdray::scene::animation::{Animation, Deform, Deformer, Keyframes};
use kdray::scene::crowd::Crowd;
use kdray::scene::dynamic::{DynamicPart, DynamicScene, InstancedCrowd};
use kdray::scene::{demo, obj};
use kdray::scene::{Material, SceneParts};
use kdray::{Error, Mesh};

/// The scene to animate: what `kdray animate` and `kdray view` share.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SceneArgs {
    /// The model to animate (an OBJ file); none: the built-in scene.
    #[arg(conflicts_with = "keyframes")]
    pub model: Option<PathBuf>,
    /// A folder of OBJ keyframes of one topology, in name order,
    /// interpolated linearly.
    #[arg(long, value_name = "DIR")]
    pub keyframes: Option<PathBuf>,
    /// Deform the model (default for a model: twist).
    #[arg(long, value_parser = ["twist", "wave", "explode"])]
    pub deform: Option<String>,
    /// A crowd of N copies of the model walking their own paths (instead
    /// of deforming it).
    #[arg(long, value_name = "N", conflicts_with_all = ["deform", "keyframes"],
          value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub crowd: Option<u32>,
    /// Trace the crowd (of --crowd, or the built-in scene's) as instances:
    /// a top-level kd-tree over the copies' object trees, rebuilt every
    /// frame, instead of one tree over every triangle.
    #[arg(long)]
    pub instanced: bool,
    /// Static geometry (an OBJ file with its materials), built once with
    /// the exact SAH builder and traced with the moving part.
    #[arg(long = "static", value_name = "FILE")]
    pub static_scene: Option<PathBuf>,
}

/// Flags of `kdray animate`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The scene.
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Frames to render.
    #[arg(long, default_value_t = 24, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub frames: u32,
    /// Folder for the PNG frames (made if missing), or a file name ending
    /// in `.gif` for one animated GIF.
    #[arg(short, long, default_value = "out")]
    pub output: PathBuf,
    /// Frames a second of the GIF (default: the rate the run achieved).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100))]
    pub fps: Option<u32>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: u32,
    /// Worker threads for builds and renders (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Write every K-th frame (the first always; 0: none).
    #[arg(long, default_value_t = 1, value_name = "K")]
    pub every: u32,
    /// Trace no shadow rays.
    #[arg(long)]
    pub no_shadows: bool,
}

impl Args {
    /// The short run of `kdray` with no arguments: the built-in scene.
    pub fn quick_demo() -> Args {
        Args {
            scene: SceneArgs::default(),
            frames: 10,
            output: PathBuf::from("out"),
            width: 512,
            height: 384,
            threads: 0,
            every: 1,
            no_shadows: false,
            fps: None,
        }
    }
}

/// The times of one frame.
#[derive(Clone, Copy, Debug, Default)]
struct FrameTimes {
    /// Moving the vertices (and their normals).
    update: Duration,
    /// Rebuilding the dynamic tree.
    build: Duration,
    /// Rendering.
    render: Duration,
}

impl FrameTimes {
    fn total(&self) -> Duration {
        self.update + self.build + self.render
    }
}

/// Run `kdray animate`.
pub fn run(args: &Args) -> Result<(), Error> {
    let (mut scene, camera, what) = make_scene(&args.scene, args.width, args.height)?;
    let pool = Arc::new(WorkerPool::new(args.threads)?);
    let builder = Builder::with_pool(BuildConfig::default(), pool.clone());
    let settings = RenderSettings {
        shadows: !args.no_shadows,
        ..RenderSettings::default()
    };
    let mut renderer = Renderer::with_pool(pool.clone(), settings);
    let gif = is_gif(&args.output);
    if args.fps.is_some() && !gif {
        return Err(Error::Config {
            field: "fps",
            message: "--fps sets the rate of a GIF: give -o NAME.gif".into(),
        });
    }
    // A GIF's file is made now, so that a bad path fails before the run.
    let mut gif_out = if gif {
        let file = std::fs::File::create(&args.output).map_err(|source| Error::Io {
            path: args.output.clone(),
            source,
        })?;
        Some((file, Vec::new()))
    } else {
        None
    };
    if args.every > 0 && !gif {
        std::fs::create_dir_all(&args.output).map_err(|source| Error::Io {
            path: args.output.clone(),
            source,
        })?;
    }
    println!(
        "kdray animate: {what}: {} static + {} moving triangles, {} frames at {} x {}, {} threads",
        scene.static_mesh().len(),
        scene.scene().prim_count() - scene.static_mesh().len(),
        args.frames,
        camera.width,
        camera.height,
        pool.threads()
    );
    // The static tree is built once, before the first frame, and not timed
    // as a frame.
    let start = Instant::now();
    scene.rebuild(&builder)?;
    println!(
        "static tree: {} triangles, exact SAH, built once in {:.1} ms",
        scene.static_mesh().len(),
        ms(start.elapsed())
    );

    let frames = args.frames as usize;
    let progress = Progress::new(frames as u64);
    let mut times = Vec::with_capacity(frames);
    let mut written = 0usize;
    for f in 0..frames {
        let time = kdray::scene::animation::frame_time(f, frames);
        let t0 = Instant::now();
        scene.set_time_on(&pool, time)?;
        let t1 = Instant::now();
        scene.rebuild(&builder)?;
        let t2 = Instant::now();
        let frame = renderer.render(&scene.layers(), scene.scene(), &camera)?;
        let t = FrameTimes {
            update: t1 - t0,
            build: t2 - t1,
            render: frame.render_time,
        };
        times.push(t);
        if args.every > 0 && f % args.every as usize == 0 {
            match &mut gif_out {
                Some((_, frames)) => frames.push(rgba(&frame)),
                None => save(&frame, &args.output, f)?,
            }
            written += 1;
        }
        progress.frame(&format!(
            "frame {:>4}/{frames}  update {:7.1} ms  build {:7.1} ms  render {:7.1} ms  {:6.2} FPS",
            f + 1,
            ms(t.update),
            ms(t.build),
            ms(t.render),
            1.0 / t.total().as_secs_f64()
        ));
    }
    progress.finish();
    if let Some((file, frames)) = gif_out {
        // The run's own rate, over the frames written.
        let mean =
            times.iter().map(FrameTimes::total).sum::<Duration>() / times.len().max(1) as u32;
        let step = mean * args.every.max(1);
        let fps = args
            .fps
            .map_or(1.0 / step.as_secs_f64().max(1e-3), f64::from);
        write_gif(file, &args.output, frames, fps)?;
        println!("GIF at {fps:.2} frames a second");
    }
    summary(&times, written, &args.output);
    Ok(())
}

/// Whether `path` names a GIF file.
fn is_gif(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gif"))
}

/// A frame as an RGBA image.
fn rgba(frame: &Frame) -> image::RgbaImage {
    let bytes: Vec<u8> = frame
        .pixels()
        .iter()
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect();
    image::RgbaImage::from_raw(frame.width(), frame.height(), bytes)
        .expect("a frame's pixels fill its size")
}

/// Write `frames` as a looping GIF at `fps` frames a second.
fn write_gif(
    file: std::fs::File,
    path: &Path,
    frames: Vec<image::RgbaImage>,
    fps: f64,
) -> Result<(), Error> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let io = |e: image::ImageError| Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    };
    // GIF delays are in hundredths of a second.
    let delay = image::Delay::from_numer_denom_ms((1000.0 / fps).round().max(10.0) as u32, 1);
    let mut encoder = GifEncoder::new_with_speed(std::io::BufWriter::new(file), 10);
    encoder.set_repeat(Repeat::Infinite).map_err(io)?;
    for f in frames {
        encoder
            .encode_frame(image::Frame::from_parts(f, 0, 0, delay))
            .map_err(io)?;
    }
    Ok(())
}

/// The scene, its camera and a name for it.
pub fn make_scene(
    args: &SceneArgs,
    w: u32,
    h: u32,
) -> Result<(DynamicScene, Camera, String), Error> {
    if args.model.is_none() && args.keyframes.is_none() {
        if args.deform.is_some() || args.static_scene.is_some() || args.crowd.is_some() {
            return Err(Error::Config {
                field: "model",
                message: "--deform, --crowd and --static need a model or --keyframes".into(),
            });
        }
        let (scene, what) = if args.instanced {
            (
                demo::default_scene_instanced()?,
                "the built-in scene, its crowd instanced",
            )
        } else {
            (demo::default_scene()?, "the built-in scene")
        };
        return Ok((
            scene,
            Camera::from_view(&demo::default_view(), w, h),
            what.into(),
        ));
    }
    if args.instanced && args.crowd.is_none() {
        return Err(Error::Config {
            field: "instanced",
            message: "--instanced needs --crowd N (or the built-in scene)".into(),
        });
    }
    // The moving part: keyframes, a deformed model, or a crowd of it
    // (flattened into the moving part, or instanced beside it).
    let mut crowd = None;
    let mut parts = Vec::new();
    let what = if let Some(dir) = &args.keyframes {
        let keys = Keyframes::load_dir(dir)?;
        let what = format!("{} keyframes from {}", keys.len(), dir.display());
        let (animation, what): (Box<dyn Animation + Send + Sync>, String) = match &args.deform {
            Some(name) => (
                Box::new(Deformer::new(keys.rest(), Deform::by_name(name)?)?),
                format!("{what}, the first deformed by {name}"),
            ),
            None => (Box::new(keys), what),
        };
        parts.push(DynamicPart::new(animation));
        what
    } else {
        let path = args.model.as_ref().expect("a model or keyframes");
        let mesh = obj::load_mesh(path)?;
        if let Some(n) = args.crowd {
            let walk = crowd_of(mesh, n as usize)?;
            let what = format!("a crowd of {n} x {}", path.display());
            if args.instanced {
                crowd = Some(walk);
                format!("{what}, instanced")
            } else {
                parts.push(DynamicPart::new(Box::new(walk)));
                what
            }
        } else {
            let name = args.deform.as_deref().unwrap_or("twist");
            let deformer = Deformer::new(&mesh, Deform::by_name(name)?)?;
            parts.push(DynamicPart::new(Box::new(deformer)));
            format!("{} under {name}", path.display())
        }
    };
    let moving_bounds = match &crowd {
        Some(walk) => walk.rest().bounds(),
        None => parts.iter().fold(kdray::Aabb::EMPTY, |b, p| {
            b.union(p.animation.rest().bounds())
        }),
    };
    // The static part: a file, or nothing.
    let mut statics = match &args.static_scene {
        Some(path) => {
            let loaded = obj::load_scene(path)?;
            for warning in &loaded.warnings {
                eprintln!("kdray: warning: {warning}");
            }
            loaded.scene.into_parts()
        }
        None => SceneParts::default(),
    };
    // Look at the moving part (where the action is) and light it.
    if statics.lights.is_empty() {
        statics.lights = Camera::standard_lights(moving_bounds, 1);
    }
    let camera = Camera::standard_view(moving_bounds, w, h);
    let scene = match crowd {
        Some(walk) => DynamicScene::with_instanced_crowd(
            statics,
            parts,
            InstancedCrowd {
                walk,
                material: Material::default(),
            },
        )?,
        None => DynamicScene::new(statics, parts)?,
    };
    Ok((scene, camera, what))
}

/// `n` copies of `model` walking 8 seconds over the animation, each in a
/// cell three footprints wide.
fn crowd_of(model: Mesh, n: usize) -> Result<kdray::scene::crowd::CrowdWalk, Error> {
    let b = model.bounds();
    let footprint = 0.5 * b.extent().x.max(b.extent().z).max(f32::MIN_POSITIVE);
    let cols = (n as f64).sqrt().ceil() as f32;
    Crowd::new(model, n, 1.5 * footprint * cols, 7)?.walk(8.0)
}

/// Write frame `f` as `frame-NNNNN.png` in `dir`.
fn save(frame: &Frame, dir: &Path, f: usize) -> Result<(), Error> {
    frame.save_png(dir.join(format!("frame-{f:05}.png")))
}

/// Per-frame output: a progress bar on a terminal, plain lines otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    fn new(frames: u64) -> Progress {
        let bar = std::io::stdout().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(frames);
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {msg}")
            {
                bar.set_style(style);
            }
            bar
        });
        Progress { bar }
    }

    fn frame(&self, line: &str) {
        match &self.bar {
            Some(bar) => {
                bar.println(line);
                bar.inc(1);
            }
            None => println!("{line}"),
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// The summary: mean and worst frame, FPS, the build's share of a frame.
fn summary(times: &[FrameTimes], written: usize, dir: &Path) {
    let n = times.len() as f64;
    let sum = |f: fn(&FrameTimes) -> Duration| times.iter().map(f).sum::<Duration>();
    let (update, build, render) = (sum(|t| t.update), sum(|t| t.build), sum(|t| t.render));
    let total = update + build + render;
    let worst = times
        .iter()
        .enumerate()
        .max_by_key(|(_, t)| t.total())
        .map(|(i, t)| (i, t.total()))
        .unwrap_or_default();
    println!("summary over {} frames:", times.len());
    println!(
        "  mean frame {:.1} ms (update {:.1}, build {:.1}, render {:.1}); worst frame {:.1} ms (frame {})",
        ms(total) / n,
        ms(update) / n,
        ms(build) / n,
        ms(render) / n,
        ms(worst.1),
        worst.0 + 1
    );
    println!(
        "  {:.2} FPS; the build is {:.0}% of a frame",
        n / total.as_secs_f64(),
        100.0 * build.as_secs_f64() / total.as_secs_f64()
    );
    if written > 0 {
        println!("  {written} frames written to {}", dir.display());
    }
}
