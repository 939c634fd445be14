//! `kdray view`: a window that animates a scene, its dynamic tree rebuilt
//! from scratch and the frame rendered on the worker pool every frame, with
//! a camera to move and keys to switch builder, threads, shadows and
//! packets. The window is minifb's (X11, loaded at run time).
//!
//! - [`controller`]: the camera controller (orbit, pan, zoom, fly, reset),
//!   tested without a window.

pub mod controller;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use kdray::build::{BuildConfig, Builder};
use kdray::metrics::ms;
use kdray::render::{Frame, RenderSettings, Renderer, Tracing};
use kdray::runtime::WorkerPool;
use kdray::scene::animation::frame_time;
use kdray::Error;
use minifb::{Key, KeyRepeat, MouseButton, MouseMode, Window, WindowOptions};

use super::animate;
use controller::Controller;

/// Frames in one loop of the animation (the viewer's time advances one
/// frame per frame drawn, so every frame is reproducible: frame `k` shows
/// time `frame_time(k % LOOP_FRAMES, LOOP_FRAMES)`).
pub const LOOP_FRAMES: usize = 240;

/// Flags of `kdray view`.
#[derive(clap::Args, Debug, Clone)]
#[command(after_long_help = "\
Mouse: drag with the left button to orbit, with the right or middle button \
to pan; the wheel zooms. Keys: W/A/S/D/Q/E fly, R resets to the standard \
view, space pauses, B cycles the builder (fast, exact), T cycles the thread \
count, L toggles shadows, M toggles packets and single rays, P saves the \
frame as PNG, Esc quits. The title bar shows FPS, update, build and render \
ms, triangles, builder, threads and Mrays/s.

With no display (DISPLAY and WAYLAND_DISPLAY unset) or a window that does \
not open, says so and exits with code 1.")]
pub struct Args {
    /// The scene (as `kdray animate`'s).
    #[command(flatten)]
    pub scene: animate::SceneArgs,
    /// Worker threads to start with (0 = all cores; T cycles 1..all).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Window width in pixels.
    #[arg(long, default_value_t = 640, value_parser = clap::value_parser!(u32).range(16..=8192))]
    pub width: u32,
    /// Window height in pixels.
    #[arg(long, default_value_t = 480, value_parser = clap::value_parser!(u32).range(16..=8192))]
    pub height: u32,
    /// Quit after this many frames (default: run until Esc or the window
    /// closes).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=10_000_000))]
    pub frames: Option<u32>,
    /// Save the last frame shown to this PNG file on quitting.
    #[arg(long, value_name = "FILE")]
    pub screenshot: Option<PathBuf>,
    /// No shadow rays at the start (L toggles).
    #[arg(long)]
    pub no_shadows: bool,
}

impl Args {
    /// The built-in scene at a modest size: what `kdray` with no arguments
    /// opens when there is a display.
    pub fn quick_demo() -> Args {
        Args {
            scene: animate::SceneArgs::default(),
            threads: 0,
            width: 640,
            height: 480,
            frames: None,
            screenshot: None,
            no_shadows: false,
        }
    }
}

/// Whether a display is there to open a window on.
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()))
}

/// The builders the viewer cycles through with B.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Which {
    Fast,
    Exact,
}

/// One thread count's workers, builder and renderer.
struct Engine {
    pool: Arc<WorkerPool>,
    builder: Builder,
    renderer: Renderer,
}

impl Engine {
    fn new(threads: usize, settings: RenderSettings) -> Result<Engine, Error> {
        let pool = Arc::new(WorkerPool::new(threads)?);
        Ok(Engine {
            builder: Builder::with_pool(BuildConfig::default(), pool.clone()),
            renderer: Renderer::with_pool(pool.clone(), settings),
            pool,
        })
    }
}

/// A frame's times.
#[derive(Clone, Copy, Debug, Default)]
struct Times {
    update: Duration,
    build: Duration,
    render: Duration,
}

/// Run `kdray view`.
pub fn run(args: &Args) -> Result<(), Error> {
    if !display_available() {
        return Err(no_window(
            "no display: DISPLAY and WAYLAND_DISPLAY are unset (kdray animate writes PNG frames or a GIF instead)",
        ));
    }
    let (mut scene, camera, what) = animate::make_scene(&args.scene, args.width, args.height)?;
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut window = Window::new("kdray", w, h, WindowOptions::default())
        .map_err(|e| no_window(&format!("the window did not open: {e}")))?;
    let all = kdray::runtime::resolve_threads(0);
    let mut threads = kdray::runtime::resolve_threads(args.threads);
    // The render settings L and M toggle, for every thread count alike.
    let mut settings = RenderSettings {
        shadows: !args.no_shadows,
        ..RenderSettings::default()
    };
    let mut engines: Vec<Option<Engine>> = (0..=all.max(threads)).map(|_| None).collect();
    let mut which = Which::Fast;
    let distance = (camera.eye - scene.scene().mesh().bounds().center()).length();
    let mut control = Controller::new(camera, distance);
    let mut buffer = vec![0u32; w * h];
    let (mut frame_index, mut drawn, mut paused) = (0usize, 0u64, false);
    let mut last_mouse: Option<(f32, f32)> = None;
    let mut last = Instant::now();
    let mut shown: Option<Frame> = None;
    let run_start = Instant::now();
    let mut frame_times: Vec<Duration> = Vec::new();
    let triangles = scene.scene().prim_count();
    println!("kdray view: {what}, {triangles} triangles, {w} x {h}, {threads} threads");
    while window.is_open() && !window.is_key_down(Key::Escape) {
        let now = Instant::now();
        let dt = (now - last).as_secs_f32().min(0.25);
        last = now;
        // Input.
        let mouse = window.get_mouse_pos(MouseMode::Pass);
        if let (Some((x, y)), Some((px, py))) = (mouse, last_mouse) {
            let (dx, dy) = (x - px, y - py);
            if window.get_mouse_down(MouseButton::Left) {
                control.orbit(dx, dy);
            } else if window.get_mouse_down(MouseButton::Right)
                || window.get_mouse_down(MouseButton::Middle)
            {
                control.pan(dx, dy);
            }
        }
        last_mouse = mouse;
        if let Some((_, wheel)) = window.get_scroll_wheel() {
            control.zoom(wheel.signum());
        }
        let speed = 0.5 * control.distance() * dt;
        let axis = |plus: Key, minus: Key| {
            f32::from(u8::from(window.is_key_down(plus)))
                - f32::from(u8::from(window.is_key_down(minus)))
        };
        let (f, r, u) = (
            axis(Key::W, Key::S),
            axis(Key::D, Key::A),
            axis(Key::E, Key::Q),
        );
        if f != 0.0 || r != 0.0 || u != 0.0 {
            control.fly(f, r, u, speed);
        }
        let pressed = |k: Key| window.is_key_pressed(k, KeyRepeat::No);
        if pressed(Key::R) {
            control.reset();
        }
        if pressed(Key::Space) {
            paused = !paused;
        }
        if pressed(Key::B) {
            which = match which {
                Which::Fast => Which::Exact,
                Which::Exact => Which::Fast,
            };
        }
        if pressed(Key::T) {
            threads = threads % all + 1;
        }
        if pressed(Key::L) {
            settings.shadows = !settings.shadows;
        }
        if pressed(Key::M) {
            settings.tracing = match settings.tracing {
                Tracing::Packets => Tracing::SingleRays,
                Tracing::SingleRays => Tracing::Packets,
            };
        }
        let save = pressed(Key::P);

        // The frame.
        if engines[threads].is_none() {
            engines[threads] = Some(Engine::new(threads, settings.clone())?);
        }
        let engine = engines[threads].as_mut().expect("made above");
        let s = engine.renderer.settings_mut();
        (s.shadows, s.tracing) = (settings.shadows, settings.tracing);
        let (shadows, tracing) = (settings.shadows, settings.tracing);
        let t0 = Instant::now();
        scene.set_time_on(
            &engine.pool,
            frame_time(frame_index % LOOP_FRAMES, LOOP_FRAMES),
        )?;
        let t1 = Instant::now();
        match which {
            Which::Fast => scene.rebuild(&engine.builder)?,
            Which::Exact => scene.rebuild_exact(&BuildConfig::default().with_threads(threads))?,
        }
        let t2 = Instant::now();
        let frame = engine
            .renderer
            .render(&scene.layers(), scene.scene(), &control.camera())?;
        let times = Times {
            update: t1 - t0,
            build: t2 - t1,
            render: frame.render_time,
        };
        for (px, rgb) in buffer.iter_mut().zip(frame.pixels()) {
            *px = u32::from(rgb[0]) << 16 | u32::from(rgb[1]) << 8 | u32::from(rgb[2]);
        }
        window
            .update_with_buffer(&buffer, w, h)
            .map_err(|e| no_window(&format!("the window stopped taking frames: {e}")))?;
        frame_times.push(now.elapsed());
        let recent = &frame_times[frame_times.len().saturating_sub(10)..];
        let fps = recent.len() as f64 / recent.iter().sum::<Duration>().as_secs_f64().max(1e-9);
        window.set_title(&format!(
            "kdray  {fps:.1} FPS  update {:.1}  build {:.1}  render {:.1} ms  {triangles} triangles  {} builder  {threads} threads  {:.2} Mrays/s{}{}",
            ms(times.update),
            ms(times.build),
            ms(times.render),
            match which {
                Which::Fast => "fast",
                Which::Exact => "exact",
            },
            frame.mrays_per_second(),
            if shadows { "" } else { "  no shadows" },
            match tracing {
                Tracing::Packets => "",
                Tracing::SingleRays => "  single rays",
            },
        ));
        if save {
            let path = PathBuf::from(format!("kdray-view-{drawn:05}.png"));
            frame.save_png(&path)?;
            println!("saved {}", path.display());
        }
        shown = Some(frame);
        drawn += 1;
        if !paused {
            frame_index += 1;
        }
        if args.frames.is_some_and(|n| drawn >= u64::from(n)) {
            break;
        }
    }
    if let (Some(path), Some(frame)) = (&args.screenshot, &shown) {
        frame.save_png(path)?;
        println!("screenshot: {}", path.display());
    }
    let secs = run_start.elapsed().as_secs_f64();
    let mut sorted = frame_times.clone();
    sorted.sort();
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or_default();
    println!(
        "{drawn} frames in {secs:.1} s: {:.2} FPS on average, median frame {:.1} ms ({:.2} FPS), {threads} threads at the end",
        drawn as f64 / secs.max(1e-9),
        ms(median),
        1.0 / median.as_secs_f64().max(1e-9)
    );
    Ok(())
}

/// The error of a viewer that has no window.
fn no_window(why: &str) -> Error {
    Error::Config {
        field: "view",
        message: why.to_owned(),
    }
}

/// Whether `e` says the viewer got no window (no display, or one that
/// refused).
pub fn is_no_window(e: &Error) -> bool {
    matches!(e, Error::Config { field: "view", .. })
}
