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

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use kdray::runtime::CountingAllocator;

/// Counts heap bytes, for the peak build memory of `kdray bench` (a few
/// relaxed atomic adds per allocation; the builder and the renderer reuse
/// their buffers, so they hardly allocate).
#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator::new();

/// Parallel SAH kd-trees and a packet ray tracer. With no subcommand:
/// a short animation of the built-in scene, written to out/.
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
        None => animate::run(&animate::Args::quick_demo()).map_err(Into::into),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kdray: error: {e}");
            ExitCode::FAILURE
        }
    }
}
