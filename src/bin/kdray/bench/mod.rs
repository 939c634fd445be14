//! `kdray bench`: the figures of `../shared/bench-protocol.md` for each mesh
//! (build time and speedup at each thread count, SAH ratio to the exact
//! builder, render speed, time to image, peak build memory, hit mismatch
//! against brute force), and a sweep of the builder's knobs that shows
//! build time against tree quality, with its Pareto front marked.
//!
//! - [`figures`]: the protocol's figures of one mesh;
//! - [`sweep`]: the time-against-error sweep;
//! - [`report`]: the Markdown tables and the CSV file;
//! - [`scaling`]: the phase report and the thread scaling predicted to 64
//!   workers;
//! - [`report`]: the Markdown tables and the CSV file;
//! - [`plot`]: the SVG plot.

mod figures;
mod plot;
mod report;
mod scaling;
mod sweep;

use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use clap::builder::RangedU64ValueParser;
use kdray::generate;
use kdray::runtime::WorkerPool;
use kdray::scene::obj::load_mesh;
use kdray::{Error, Mesh};

use figures::{Case, Row};
use sweep::SweepPoint;

/// Meshes with more triangles than this are left out of the sweep unless
/// `--sweep-all` is given (a full sweep of bunny-1M takes many minutes).
const SWEEP_MAX_TRIANGLES: usize = 200_000;

/// Flags of `kdray bench`.
#[derive(clap::Args, Debug)]
#[command(after_long_help = "\
Meshes: the built-in scene (unless --no-builtin), then each MESH file; a file \
named stanford-bunny.obj also brings the protocol's bunny-1M (the bunny \
subdivided twice, 1,111,216 triangles).

Full mode follows ../shared/bench-protocol.md: 1024 x 1024, medians of 5 \
builds and of 5 frames after one warm-up each, hits checked against brute \
force on every primary ray while rays x triangles stays under 10^10 (else an \
even subsample). On 2 cores the built-in scene, the bunny and bunny-1M take \
about 4 minutes together, a minute or more each (bunny-1M's brute-force check \
alone about 30 s). --quick renders 256 x 256 with medians of 3 (1 for the exact \
builder) and a 10^9 brute-force budget: under a minute for the built-in \
scene, but not the protocol's figures.

The sweep (build time against SAH ratio, 19 settings) runs at the largest \
thread count on meshes of at most 200,000 triangles; --sweep-all adds the \
bigger ones (bunny-1M: many minutes).

Thread scaling (every mesh): the fast builder's build at each thread count with its phases timed, and the build predicted for 1 to 64 workers by a simulated schedule of the tasks of a build planned for that many workers and timed on one; predicted against measured where this machine has the threads. --phases adds each build's phase table; --scaling measures only this.")]
pub struct Args {
    /// OBJ files to measure besides the built-in scene.
    #[arg(value_name = "MESH")]
    pub meshes: Vec<PathBuf>,
    /// Thread counts to build and render at, comma-separated (default: 1 and
    /// all cores). Speedups are against the smallest.
    #[arg(long, value_delimiter = ',', value_parser = RangedU64ValueParser::<usize>::new().range(1..=1024))]
    pub threads: Vec<usize>,
    /// Short run: 256 x 256 frames, medians of 3, fewer rays checked.
    #[arg(long)]
    pub quick: bool,
    /// Image side in pixels (default 1024; 256 with --quick).
    #[arg(long, value_parser = RangedU64ValueParser::<u32>::new().range(16..=4096))]
    pub size: Option<u32>,
    /// Leave the built-in scene out (measure only the MESH files).
    #[arg(long)]
    pub no_builtin: bool,
    /// Skip the sweep.
    #[arg(long, conflicts_with = "sweep_all")]
    pub no_sweep: bool,
    /// Sweep every mesh, also those over 200,000 triangles.
    #[arg(long)]
    pub sweep_all: bool,
    /// Also write every row of both tables to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Draw the sweep (build ms against SAH ratio) and time to image against
    /// threads into this SVG file.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Print the phase report of each measured build (serial and parallel
    /// parts, tasks, largest task, idle time per worker).
    #[arg(long)]
    pub phases: bool,
    /// Measure only thread scaling: no protocol figures, no sweep.
    #[arg(long)]
    pub scaling: bool,
    /// The socket memory bandwidth the scaling ceiling assumes, in GB/s
    /// (default 100, a server socket's order).
    #[arg(long, value_name = "GBS", default_value_t = 100.0, value_parser = parse_bandwidth)]
    pub bandwidth: f64,
    /// With stanford-bunny.obj, also measure bunny-4M (subdivided three
    /// times, 4,444,864 triangles).
    #[arg(long)]
    pub bunny_4m: bool,
}

/// A bandwidth in GB/s: finite and positive.
fn parse_bandwidth(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 && v <= 1e6 {
        Ok(v)
    } else {
        Err(format!("{s} is not a bandwidth in GB/s (0 < GB/s <= 10^6)"))
    }
}

/// How much work each figure gets: the protocol's in full mode, less in
/// quick mode.
#[derive(Clone, Copy, Debug)]
pub struct Effort {
    /// Image side in pixels.
    pub size: u32,
    /// Timed builds per median (after one warm-up).
    pub builds: usize,
    /// Timed builds of the exact builder per median (after one warm-up).
    pub exact_builds: usize,
    /// Timed frames per median (after one warm-up), and timed runs of time
    /// to image.
    pub frames: usize,
    /// Triangle tests the brute-force reference may make per mesh: the ray
    /// subsample is this over the triangle count (all rays if they fit).
    pub brute_force_tests: u64,
    /// Rounds of the thread-scaling measurement (every builder once a
    /// round).
    pub scaling_rounds: scaling::Rounds,
    /// True in quick mode.
    pub quick: bool,
}

impl Effort {
    fn new(quick: bool, size: Option<u32>) -> Effort {
        if quick {
            Effort {
                size: size.unwrap_or(256),
                builds: 3,
                exact_builds: 1,
                frames: 3,
                brute_force_tests: 1_000_000_000,
                scaling_rounds: scaling::Rounds {
                    validated: 3,
                    predicted: 1,
                },
                quick,
            }
        } else {
            Effort {
                size: size.unwrap_or(1024),
                builds: 5,
                exact_builds: 5,
                frames: 5,
                brute_force_tests: 10_000_000_000,
                scaling_rounds: scaling::Rounds {
                    validated: 15,
                    predicted: 3,
                },
                quick,
            }
        }
    }
}

/// An output file, created before the run so that a bad path fails at once
/// rather than after minutes of measuring, and written at the end.
pub struct OutFile {
    path: PathBuf,
    file: File,
}

impl OutFile {
    /// Create (truncate) the file.
    pub fn create(path: &Path) -> Result<OutFile, Error> {
        let file = File::create(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(OutFile {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Where it is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Write `text` as the whole file.
    pub fn write(mut self, text: &str) -> Result<(), Error> {
        self.file
            .write_all(text.as_bytes())
            .and_then(|()| self.file.flush())
            .map_err(|source| Error::Io {
                path: self.path,
                source,
            })
    }
}

/// The meshes to measure, by name, in order.
fn meshes(args: &Args) -> Result<Vec<(String, Mesh)>, Error> {
    let mut out = Vec::new();
    if !args.no_builtin {
        // The built-in scene's triangles at time 0, as one mesh.
        out.push(("builtin".to_owned(), kdray::scene::demo::default_mesh()?));
    }
    for path in &args.meshes {
        let mesh = load_mesh(path)?;
        let stem = path.file_stem().map_or_else(
            || path.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        let bunny = stem == "stanford-bunny";
        if bunny {
            let big = generate::subdivide_midpoint(&mesh, 2);
            let huge = args.bunny_4m.then(|| generate::subdivide_midpoint(&big, 1));
            out.push((stem, mesh));
            out.push(("bunny-1M".to_owned(), big));
            if let Some(huge) = huge {
                out.push(("bunny-4M".to_owned(), huge));
            }
        } else {
            out.push((stem, mesh));
        }
    }
    if out.is_empty() {
        return Err(Error::Config {
            field: "meshes",
            message: "nothing to measure: --no-builtin needs at least one MESH file".to_owned(),
        });
    }
    Ok(out)
}

/// The thread counts, ascending, each once.
fn thread_counts(args: &Args) -> Vec<usize> {
    let mut t = if args.threads.is_empty() {
        let cores = kdray::runtime::hardware_threads();
        vec![1, cores.min(kdray::runtime::MAX_THREADS)]
    } else {
        args.threads.clone()
    };
    t.sort_unstable();
    t.dedup();
    t
}

/// Run `kdray bench`.
pub fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    // Open the output files first: a bad path fails now, not after minutes.
    let csv = args.csv.as_deref().map(OutFile::create).transpose()?;
    let plot = args.plot.as_deref().map(plot::create).transpose()?;
    let effort = Effort::new(args.quick, args.size);
    let threads = thread_counts(args);
    let start = Instant::now();
    let meshes = meshes(args)?;
    let pools = threads
        .iter()
        .map(|&t| WorkerPool::new(t).map(Arc::new))
        .collect::<Result<Vec<_>, _>>()?;
    let widest = pools.last().expect("at least one thread count");
    report::print_header(&effort, &threads);
    let machine = scaling::Machine::measure(widest, args.bandwidth);

    let mut rows: Vec<Row> = Vec::new();
    let mut points: Vec<SweepPoint> = Vec::new();
    let mut scalings = Vec::new();
    for (name, mesh) in meshes {
        let mesh_start = Instant::now();
        let s = scaling::measure(&name, &mesh, &pools, effort.scaling_rounds, machine)?;
        if args.phases {
            scaling::print_phases(&s);
        }
        scaling::print_prediction(&s);
        scalings.push(s);
        if args.scaling {
            println!(
                "\n{name}: measured in {:.0} s",
                mesh_start.elapsed().as_secs_f64()
            );
            continue;
        }
        let mut case = Case::new(name, mesh, &effort, widest)?;
        let mesh_rows = figures::measure(&mut case, &pools, &effort)?;
        report::print_figures(&case, &mesh_rows);
        let sweep_it =
            !args.no_sweep && (args.sweep_all || case.mesh().len() <= SWEEP_MAX_TRIANGLES);
        if sweep_it {
            let exact = mesh_rows.last().expect("the exact row");
            let mesh_points = sweep::run(&mut case, widest, &effort, exact)?;
            report::print_sweep(&case, &mesh_points);
            points.extend(mesh_points);
        }
        println!(
            "\n{}: measured in {:.0} s",
            case.name,
            mesh_start.elapsed().as_secs_f64()
        );
        rows.extend(mesh_rows);
    }

    println!();
    if let Some(csv) = csv {
        let path = csv.path().to_path_buf();
        csv.write(&report::csv_text(&rows, &points))?;
        println!("CSV: {}", path.display());
    }
    if let Some(plot) = plot {
        let path = plot.path().to_path_buf();
        let svg = plot::svg(&rows, &points, &scalings).map_err(|e| Error::Io {
            path: path.clone(),
            source: std::io::Error::other(e),
        })?;
        plot.write(&svg)?;
        println!("plot: {}", path.display());
    }
    println!("whole run: {:.1} s", start.elapsed().as_secs_f64());
    let wrong: Vec<String> = rows
        .iter()
        .filter(|r| r.mismatch.count() > 0)
        .map(|r| format!("{} ({}, {} threads)", r.mesh, r.builder, r.threads))
        .chain(
            points
                .iter()
                .filter(|p| p.mismatch.count() > 0)
                .map(|p| format!("{} ({} {})", p.mesh, p.knob, p.value)),
        )
        .collect();
    if !wrong.is_empty() {
        return Err(format!("hits differ from brute force in {}", wrong.join(", ")).into());
    }
    Ok(())
}
