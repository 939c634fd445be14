//! The kdray command line: `kdray render MODEL.obj -o out.png`, `kdray
//! animate`, `kdray bench [MESH ...]`, and with no subcommand a short
//! animation of the built-in scene into `out/`.
//!
//! Each subcommand lives in its own module under `src/bin/kdray/` with an
//! `Args` struct (its flags) and a `run` function; `main` only dispatches,
//! prints errors and sets the exit code. Errors go to stderr with exit
//! code 1 (usage errors: clap's code 2); a panic prints one line, no trace.

#[path = "kdray/animate.rs"]
mod animate;
#[path = "kdray/bench/mod.rs"]
mod bench;
#[path = "kdray/render.rs"]
mod render;
#[cfg(feature = "viewer")]
#[path = "kdray/view/mod.rs"]
mod view;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use kdray::runtime::CountingAllocator;

/// Counts heap bytes, for the peak build memory of `kdray bench` (a few
/// relaxed atomic adds per allocation; the builder and the renderer reuse
/// their buffers, so they hardly allocate).
#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator::new();

/// Parallel SAH kd-trees and a packet ray tracer. With no subcommand: the
/// built-in scene animated in a window (`kdray view`) when there is a
/// display, else a short animation of it written to out/ as PNG frames.
#[derive(Parser, Debug)]
#[command(name = "kdray", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
enum Command {
    /// Render an OBJ model to a PNG image from the standard view.
    Render(render::Args),
    /// Animate a scene, rebuilding its tree every frame; write PNG frames.
    Animate(animate::Args),
    /// Measure builders and rendering per the benchmark protocol: build
    /// time, tree quality, render speed, memory and correctness, and a sweep
    /// of build time against tree quality.
    Bench(bench::Args),
    /// Watch a scene animate in a window, its tree rebuilt every frame;
    /// move the camera, switch builder, threads, shadows and packets.
    #[cfg(feature = "viewer")]
    View(view::Args),
}

/// What `kdray` with no subcommand does: the viewer when there is a
/// display, PNG frames otherwise.
fn default_run() -> Result<(), Box<dyn std::error::Error>> {
    #[cfg(feature = "viewer")]
    if view::display_available() {
        match view::run(&view::Args::quick_demo()) {
            // A display that gives no window: the PNG frames after all.
            Err(e) if view::is_no_window(&e) => {
                eprintln!("kdray: {e}; writing PNG frames to out/ instead");
            }
            other => return other.map_err(Into::into),
        }
    }
    animate::run(&animate::Args::quick_demo()).map_err(Into::into)
}

fn main() -> ExitCode {
    // A bug is still reported as one line, not a backtrace.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("kdray: internal error: {info}");
    }));
    let cli = Cli::parse();
    let result: Result<(), Box<dyn std::error::Error>> = match &cli.command {
        Some(Command::Render(args)) => render::run(args).map_err(Into::into),
        Some(Command::Animate(args)) => animate::run(args).map_err(Into::into),
        Some(Command::Bench(args)) => bench::run(args),
        #[cfg(feature = "viewer")]
        Some(Command::View(args)) => view::run(args).map_err(Into::into),
        None => default_run(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kdray: error: {e}");
            ExitCode::FAILURE
        }
    }
}
