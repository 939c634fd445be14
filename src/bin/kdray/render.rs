//! `kdray render`: load an OBJ scene, build its tree, render the standard
//! view with the standard lights, write a PNG.

use std::path::PathBuf;
use std::time::Instant;

use kdray::build::{BuildConfig, Builder};
use kdray::render::{Camera, RenderSettings, Renderer, Tracing, DEFAULT_REFLECT_DEPTH};
use kdray::runtime::WorkerPool;
use kdray::scene::obj::load_scene;
use kdray::Error;

/// Flags of `kdray render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The OBJ file (its MTL files and textures are found next to it);
    /// without one, the built-in scene at `--time`.
    pub model: Option<PathBuf>,
    /// With no model: the built-in scene's animation time, 0 to 1 (frame
    /// `k` of `kdray view` shows time `k / 239` within each loop of 240).
    #[arg(long, default_value_t = 0.0, value_parser = parse_time)]
    pub time: f32,
    /// Where to write the PNG image.
    #[arg(short, long, default_value = "out.png")]
    pub output: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: u32,
    /// Worker threads for the build and the render (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Point lights: the protocol's standard light, and more around it.
    #[arg(long, default_value_t = 1)]
    pub lights: usize,
    /// Trace no shadow rays (lights reach everything facing them).
    #[arg(long)]
    pub no_shadows: bool,
    /// Mirror bounces for reflective materials.
    #[arg(long, default_value_t = DEFAULT_REFLECT_DEPTH)]
    pub reflect_depth: u32,
    /// Shade without textures.
    #[arg(long)]
    pub no_textures: bool,
    /// Trace single rays instead of 4x4 packets (same image, slower).
    #[arg(long)]
    pub single_rays: bool,
    /// Print build and render times, Mrays/s and the ray counters.
    #[arg(long)]
    pub stats: bool,
}

/// An animation time in `[0, 1]`.
fn parse_time(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(t) if (0.0..=1.0).contains(&t) => Ok(t),
        _ => Err(format!("{s} is not a time between 0 and 1")),
    }
}

/// Render the built-in scene at `args.time` as `kdray view` shows it: its
/// dynamic tree built by the fast builder, the built-in view.
fn render_builtin(args: &Args) -> Result<(), Error> {
    let none = crate::animate::SceneArgs::default();
    let (mut scene, camera, _) = crate::animate::make_scene(&none, args.width, args.height)?;
    let pool = std::sync::Arc::new(WorkerPool::new(args.threads)?);
    scene.set_time_on(&pool, args.time)?;
    let builder = Builder::with_pool(BuildConfig::default(), pool.clone());
    scene.rebuild(&builder)?;
    let mut renderer = Renderer::with_pool(pool, settings(args));
    let frame = renderer.render(&scene.layers(), scene.scene(), &camera)?;
    frame.save_png(&args.output)
}

/// The render settings the flags ask for.
fn settings(args: &Args) -> RenderSettings {
    RenderSettings {
        tracing: if args.single_rays {
            Tracing::SingleRays
        } else {
            Tracing::Packets
        },
        shadows: !args.no_shadows,
        reflect_depth: args.reflect_depth,
        textures: !args.no_textures,
        ..RenderSettings::default()
    }
}

/// Run `kdray render`.
pub fn run(args: &Args) -> Result<(), Error> {
    let Some(model) = &args.model else {
        return render_builtin(args);
    };
    if args.time != 0.0 {
        return Err(Error::Config {
            field: "time",
            message: "--time is for the built-in scene (give no model)".into(),
        });
    }
    let loaded = load_scene(model)?;
    for warning in &loaded.warnings {
        eprintln!("kdray: warning: {warning}");
    }
    let mut scene = loaded.scene;
    let bounds = scene.mesh().bounds();
    scene.lights = Camera::standard_lights(bounds, args.lights);

    let pool = std::sync::Arc::new(WorkerPool::new(args.threads)?);
    let start = Instant::now();
    let tree = Builder::with_pool(BuildConfig::default(), pool.clone()).build(scene.mesh())?;
    let build_time = start.elapsed();

    let settings = settings(args);
    let camera = Camera::standard_view(bounds, args.width, args.height);
    let mut renderer = Renderer::with_pool(pool, settings);
    let frame = renderer.render(&tree, &scene, &camera)?;
    frame.save_png(&args.output)?;

    if args.stats {
        let c = &frame.counts;
        println!(
            "model      {} ({} triangles)",
            model.display(),
            scene.mesh().len()
        );
        println!("threads    {}", renderer.pool().threads());
        println!("build      {:.1} ms", build_time.as_secs_f64() * 1e3);
        println!(
            "render     {:.1} ms, {} x {}, {}",
            frame.render_time.as_secs_f64() * 1e3,
            frame.width(),
            frame.height(),
            if args.single_rays {
                "single rays"
            } else {
                "4x4 packets"
            }
        );
        println!("speed      {:.2} Mrays/s", frame.mrays_per_second());
        println!("primary    {}", c.primary);
        println!("shadow     {}", c.shadow);
        println!("reflection {}", c.reflection);
        println!("textures   {} lookups", c.texture_lookups);
        if !args.single_rays {
            println!("single     {} rays of packets traced alone", c.single_lanes);
        }
    }
    Ok(())
}
