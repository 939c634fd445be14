//! The kdray command line: `kdray render MODEL.obj -o out.png`, `kdray
//! animate`, and with no subcommand a short animation of the built-in
//! scene into `out/`.
//!
//! Each subcommand lives in its own module under `src/bin/kdray/` with an
//! `Args` struct (its flags) and a `run` function; `main` only dispatches,
//! prints errors and sets the exit code. Errors go to stderr with exit
//! code 1 (usage errors: clap's code 2); a panic prints one line, no trace.

#[path = "kdray/animate.rs"]
mod animate;
#[path = "kdray/render.rs"]
mod render;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
}

fn main() -> ExitCode {
    // A bug is still reported as one line, not a backtrace.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("kdray: internal error: {info}");
    }));
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Render(args)) => render::run(args),
        Some(Command::Animate(args)) => animate::run(args),
        None => animate::run(&animate::Args::quick_demo()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kdray: error: {e}");
            ExitCode::FAILURE
        }
    }
}
