//! The command line on bad input: a clear message on stderr and a non-zero
//! exit code, never a panic; a missing texture is only a warning.
#![cfg(feature = "cli")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary with no display, whatever the test runner has: `kdray`
/// with no arguments then writes PNG frames, and `kdray view` refuses.
fn kdray(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kdray"))
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("the kdray binary runs")
}

fn render(model: &Path, out: &Path) -> Output {
    kdray(&[
        "render".as_ref(),
        model.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--width".as_ref(),
        "48".as_ref(),
        "--height".as_ref(),
        "32".as_ref(),
        "--threads".as_ref(),
        "2".as_ref(),
    ])
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kdray-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The stdout of a run that must succeed.
fn succeeded(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(out.status.code(), Some(0), "{}\n{text}", stderr(out));
    text
}

fn assert_contains_all(text: &str, keys: &[&str]) {
    for key in keys {
        assert!(text.contains(key), "no {key:?} in\n{text}");
    }
}

/// A failed run: exit code 1, one `kdray: error:` message naming `needle`,
/// no panic, no backtrace.
fn assert_fails_cleanly(out: &Output, needle: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(err.starts_with("kdray: error: "), "stderr: {err}");
    assert!(
        err.contains(needle),
        "stderr should mention {needle:?}: {err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "stderr: {err}"
    );
}

#[test]
fn missing_file_is_an_error() {
    let dir = scratch("missing");
    let model = dir.join("no-such-model.obj");
    let out = render(&model, &dir.join("out.png"));
    assert_fails_cleanly(&out, "no-such-model.obj");
    assert!(stderr(&out).contains("No such file"), "{}", stderr(&out));
}

#[test]
fn directory_is_an_error() {
    let dir = scratch("directory");
    let out = render(&dir, &dir.join("out.png"));
    assert_fails_cleanly(&out, &dir.display().to_string());
    assert!(
        stderr(&out).to_lowercase().contains("directory"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn truncated_obj_is_an_error_with_the_line() {
    let dir = scratch("truncated");
    let text = std::fs::read_to_string("../shared/data/spot/spot.obj").unwrap();
    // Cut inside the first face line, after its second vertex.
    let face = text.find("\nf ").unwrap() + 1;
    let second = face + text[face..].match_indices(' ').nth(2).unwrap().0;
    let line = text[..face].lines().count() + 1;
    let model = dir.join("cut.obj");
    std::fs::write(&model, &text[..second]).unwrap();
    let out = render(&model, &dir.join("out.png"));
    assert_fails_cleanly(&out, &format!("cut.obj:{line}:"));
    // Cut inside a vertex line.
    let model = dir.join("cut-vertex.obj");
    let v = text.find("\nv ").unwrap() + 6;
    std::fs::write(&model, format!("{}\nf 1 2 3\n", &text[..v])).unwrap();
    let out = render(&model, &dir.join("out.png"));
    assert_fails_cleanly(&out, "cut-vertex.obj:");
}

#[test]
fn missing_texture_is_a_warning() {
    let dir = scratch("texture");
    for file in ["spot.obj", "spot.mtl"] {
        std::fs::copy(Path::new("../shared/data/spot").join(file), dir.join(file)).unwrap();
    }
    let png = dir.join("out.png");
    let out = render(&dir.join("spot.obj"), &png);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "stderr: {err}");
    assert!(
        err.starts_with("kdray: warning: ") && err.contains("spot_texture.png"),
        "{err}"
    );
    assert!(png.exists());
}

#[test]
fn stats_report_times_and_counters() {
    let dir = scratch("stats");
    let out = kdray(&[
        "render".as_ref(),
        "../shared/data/spot/spot.obj".as_ref(),
        "-o".as_ref(),
        dir.join("spot.png").as_os_str(),
        "--width".as_ref(),
        "64".as_ref(),
        "--height".as_ref(),
        "64".as_ref(),
        "--lights".as_ref(),
        "0".as_ref(),
        "--stats".as_ref(),
    ]);
    assert_contains_all(
        &succeeded(&out),
        &[
            "build",
            "render",
            "Mrays/s",
            "primary    4096",
            "shadow     0",
            "reflection 0",
            "textures",
        ],
    );
}

#[test]
fn bad_flags_are_usage_errors() {
    let out = kdray(&[
        "render".as_ref(),
        "x.obj".as_ref(),
        "--width".as_ref(),
        "0".as_ref(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!stderr(&out).contains("panicked"));
}

#[test]
fn animate_with_a_bad_keyframe_names_the_file() {
    let dir = scratch("bad-keys");
    std::fs::write(dir.join("k0.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    // One more vertex and face than the first key.
    let bad = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n";
    std::fs::write(dir.join("k1.obj"), bad).unwrap();
    let out = kdray(&[
        "animate".as_ref(),
        "--keyframes".as_ref(),
        dir.as_os_str(),
        "--frames".as_ref(),
        "2".as_ref(),
        "-o".as_ref(),
        dir.join("frames").as_os_str(),
    ]);
    assert_fails_cleanly(&out, "k1.obj");
    assert!(stderr(&out).contains("topology"), "{}", stderr(&out));
    // An empty folder is an error too.
    let empty = scratch("no-keys");
    let out = kdray(&[
        "animate".as_ref(),
        "--keyframes".as_ref(),
        empty.as_os_str(),
    ]);
    assert_fails_cleanly(&out, "no .obj keyframes");
}

#[test]
fn animate_writes_every_kth_frame_and_a_summary() {
    let dir = scratch("animate");
    let model = dir.join("tri.obj");
    std::fs::write(
        &model,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    )
    .unwrap();
    let frames = dir.join("frames");
    let out = kdray(&[
        "animate".as_ref(),
        model.as_os_str(),
        "--deform".as_ref(),
        "explode".as_ref(),
        "--frames".as_ref(),
        "5".as_ref(),
        "--every".as_ref(),
        "2".as_ref(),
        "--width".as_ref(),
        "32".as_ref(),
        "--height".as_ref(),
        "24".as_ref(),
        "-o".as_ref(),
        frames.as_os_str(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}{text}", stderr(&out));
    let mut written: Vec<_> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    written.sort();
    assert_eq!(
        written,
        ["frame-00000.png", "frame-00002.png", "frame-00004.png"]
    );
    // Not a terminal: one plain line per frame, then the summary.
    assert!(text.matches("build").count() >= 5, "{text}");
    for key in [
        "frame    5/5",
        "mean frame",
        "worst frame",
        "FPS",
        "of a frame",
    ] {
        assert!(text.contains(key), "no {key:?} in {text}");
    }
    let out = kdray(&[
        "animate".as_ref(),
        model.as_os_str(),
        "--deform".as_ref(),
        "melt".as_ref(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}

#[test]
fn no_arguments_animate_the_built_in_scene_into_out() {
    let dir = scratch("no-args");
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .current_dir(&dir)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("the kdray binary runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}{text}", stderr(&out));
    assert!(
        text.contains("the built-in scene") && text.contains("FPS"),
        "{text}"
    );
    let frames = std::fs::read_dir(dir.join("out")).unwrap().count();
    assert_eq!(frames, 10, "{text}");
}

/// `kdray view` with no display says so in one line and fails.
#[test]
fn view_without_a_display_fails_cleanly() {
    let out = kdray(&args(&["view", "--frames", "1"]));
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    assert!(
        err.contains("no display") && err.lines().count() == 1,
        "{err}"
    );
}

/// `kdray animate -o NAME.gif`: one looping GIF of the frames asked for,
/// at the size asked for and the rate given, that decodes.
#[test]
fn animate_writes_a_gif() {
    use image::AnimationDecoder as _;
    let dir = scratch("gif");
    let gif = dir.join("anim.gif");
    let mut list = args(&[
        "animate", "--frames", "6", "--every", "2", "--width", "64", "--height", "48", "--fps",
        "8", "-o",
    ]);
    list.push(gif.as_os_str());
    let text = succeeded(&kdray(&list));
    assert!(text.contains("3 frames written"), "{text}");
    let file = std::io::BufReader::new(std::fs::File::open(&gif).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 3);
    for f in &frames {
        assert_eq!(f.buffer().dimensions(), (64, 48));
        let (num, den) = f.delay().numer_denom_ms();
        let delay = num / den.max(1);
        assert!(
            (120..=130).contains(&delay),
            "1/8 s in GIF's hundredths: {delay} ms"
        );
    }
    // Not blank: the scene has more than one colour.
    let first = frames[0].buffer();
    assert!(first.pixels().any(|p| p != first.get_pixel(0, 0)));
    // --fps without a GIF, and a GIF that cannot be written, fail first.
    assert_fails_cleanly(&kdray(&args(&["animate", "--fps", "5"])), "--fps");
    let bad = dir.join("no-such-dir").join("x.gif");
    let mut list = args(&["animate", "--frames", "2", "-o"]);
    list.push(bad.as_os_str());
    assert_fails_cleanly(&kdray(&list), "x.gif");
}

#[test]
fn animate_a_crowd_flattened_and_instanced() {
    let dir = scratch("crowd");
    let model = dir.join("tet.obj");
    std::fs::write(
        &model,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
    )
    .unwrap();
    for extra in [&[][..], &["--instanced"][..]] {
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "animate".as_ref(),
            model.as_os_str(),
            "--crowd".as_ref(),
            "25".as_ref(),
            "--frames".as_ref(),
            "3".as_ref(),
            "--every".as_ref(),
            "0".as_ref(),
            "--width".as_ref(),
            "32".as_ref(),
            "--height".as_ref(),
            "32".as_ref(),
        ];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        let out = kdray(&args);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{}{text}", stderr(&out));
        assert!(
            text.contains("a crowd of 25") && text.contains("100 moving triangles"),
            "{text}"
        );
    }
    // A crowd with a deformer, or --instanced alone, is refused.
    let out = kdray(&[
        "animate".as_ref(),
        model.as_os_str(),
        "--crowd".as_ref(),
        "4".as_ref(),
        "--deform".as_ref(),
        "wave".as_ref(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let out = kdray(&[
        "animate".as_ref(),
        model.as_os_str(),
        "--instanced".as_ref(),
    ]);
    assert_fails_cleanly(&out, "--instanced needs --crowd");
}

/// An OBJ file of `mesh` in `dir`.
fn write_obj(dir: &Path, name: &str, mesh: &kdray::Mesh) -> PathBuf {
    use std::fmt::Write as _;
    let mut text = String::new();
    for p in mesh.positions() {
        writeln!(text, "v {} {} {}", p.x, p.y, p.z).unwrap();
    }
    for t in mesh.triangles() {
        writeln!(text, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn args<'a>(list: &'a [&'a str]) -> Vec<&'a std::ffi::OsStr> {
    list.iter().map(|s| s.as_ref()).collect()
}

/// `kdray bench --quick` on 320 triangles: both tables, every figure, a CSV
/// that parses with the exact tree's SAH ratio at 1 and no mismatch, and an
/// SVG plot.
#[test]
fn bench_quick_on_a_tiny_mesh() {
    let dir = scratch("bench");
    let model = write_obj(&dir, "tiny.obj", &kdray::generate::icosphere(2));
    let (csv, svg) = (dir.join("out.csv"), dir.join("out.svg"));
    let mut list = vec![
        "bench".as_ref(),
        "--quick".as_ref(),
        "--no-builtin".as_ref(),
    ];
    list.push(model.as_os_str());
    list.extend(args(&["--threads", "1,2", "--size", "32", "--csv"]));
    list.push(csv.as_os_str());
    list.push("--plot".as_ref());
    list.push(svg.as_os_str());
    let text = succeeded(&kdray(&list));
    assert_contains_all(
        &text,
        &[
            "## tiny: 320 triangles",
            "| builder | threads | build ms | speedup | SAH cost | SAH / exact",
            "| fast | 1 |",
            "| fast | 2 |",
            "| exact | 2 |",
            "### tiny: sweep at 2 threads",
            "| bins | 8 |",
            "| skipping | off |",
            "| sweep threshold | 512 |",
            "| cluster k | 4 |",
            "| task pool | 1 |",
            "| builder | build_exact | ",
            "Pareto front: ",
            "0 / 1,024 |",
            "### tiny: thread scaling, measured and predicted (320 triangles)",
            "| threads | regions | tasks | profile ms (1 worker) | predicted ms | measured ms |",
            "| 64 | 1 | 1 |",
        ],
    );
    // The exact tree is the Pareto point of best quality.
    let exact = text
        .lines()
        .find(|l| l.starts_with("| builder | build_exact"))
        .unwrap();
    assert!(
        exact.contains("| 1.000 |") && exact.ends_with("| * |"),
        "{exact}"
    );

    let table = std::fs::read_to_string(&csv).unwrap();
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3 + 18, "3 figure rows and 18 sweep points");
    for row in &rows {
        assert_eq!(row.len(), header.len(), "{row:?}");
        assert_eq!(row[col("mismatch")], "0", "{row:?}");
        assert_eq!(row[col("mismatch_rays")], "1024", "{row:?}");
        let ms: f64 = row[col("build_ms")].parse().unwrap();
        assert!(ms > 0.0, "{row:?}");
    }
    let exact = rows
        .iter()
        .find(|r| r[col("table")] == "figures" && r[col("builder")] == "exact")
        .unwrap();
    assert_eq!(exact[col("sah_ratio")], "1.000000");
    assert!(rows.iter().any(|r| r[col("pareto")] == "true"));
    for name in [
        "primary_mrays",
        "shadow_mrays",
        "image_ms",
        "peak_bytes_per_triangle",
    ] {
        let v: f64 = exact[col(name)].parse().unwrap();
        assert!(v > 0.0, "{name} = {v}");
    }

    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(
        plot.starts_with("<svg") && plot.contains("Pareto front") && plot.contains("Build scaling"),
        "{plot:.200}"
    );
}

/// `kdray bench --scaling --phases` on a mesh big enough for the parallel
/// builder: the phase table at 1 and 2 threads, the profiles' phases, and
/// the prediction at every worker count, the measured ones beside it.
#[test]
fn bench_scaling_predicts_to_64_workers() {
    let dir = scratch("bench-scaling");
    let model = write_obj(&dir, "ball.obj", &kdray::generate::icosphere(5));
    let svg = dir.join("scaling.svg");
    let mut list = args(&["bench", "--quick", "--scaling", "--phases", "--no-builtin"]);
    list.push(model.as_os_str());
    list.extend(args(&["--threads", "1,2", "--bandwidth", "50", "--plot"]));
    list.push(svg.as_os_str());
    let text = succeeded(&kdray(&list));
    assert_contains_all(
        &text,
        &[
            "### ball: phases of the median build",
            "| threads | total ms | serial ms | data-parallel ms | tasks ms | tasks |",
            "- 2 threads: triangles ",
            "subtrees ",
            "- profile planned for 64 workers, on one: ",
            "### ball: thread scaling, measured and predicted (20,480 triangles)",
            "50 GB/s stated socket",
        ],
    );
    assert!(
        !text.contains("## ball: 20,480 triangles"),
        "--scaling skips the figures"
    );
    let rows: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("### ball: thread scaling"))
        .filter(|l| l.starts_with("| ") && !l.starts_with("| threads"))
        .collect();
    let counts: Vec<&str> = rows
        .iter()
        .map(|l| l.split('|').nth(1).unwrap().trim())
        .collect();
    assert_eq!(counts, ["1", "2", "4", "8", "16", "32", "64"], "{text}");
    for row in &rows {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let measured = cells[6] != "-";
        assert_eq!(measured, cells[1] == "1" || cells[1] == "2", "{row}");
        let regions: usize = cells[2].parse().unwrap();
        assert_eq!(regions, cells[1].parse::<usize>().unwrap(), "{row}");
        let predicted: f64 = cells[5].parse().unwrap();
        assert!(predicted > 0.0, "{row}");
    }
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(plot.contains("Build scaling"), "{plot:.200}");
}

#[test]
fn bench_flags_are_checked() {
    // Thread lists: a usage error naming the flag.
    for threads in ["0,abc", "0", "1,,2", "2000"] {
        let out = kdray(&args(&["bench", "--quick", "--threads", threads]));
        assert_eq!(out.status.code(), Some(2), "--threads {threads}");
        assert!(stderr(&out).contains("--threads"), "{}", stderr(&out));
        assert!(!stderr(&out).contains("panicked"));
    }
    let dir = scratch("bench-flags");
    // Only SVG plots, said before anything is measured.
    let png = dir.join("plot.png");
    let mut list = args(&["bench", "--quick", "--plot"]);
    list.push(png.as_os_str());
    assert_fails_cleanly(&kdray(&list), ".svg");
    // Nothing to measure.
    assert_fails_cleanly(
        &kdray(&args(&["bench", "--quick", "--no-builtin"])),
        "nothing to measure",
    );
    // A mesh that is not there.
    let missing = dir.join("absent.obj");
    let mut list = args(&["bench", "--quick", "--no-builtin"]);
    list.push(missing.as_os_str());
    assert_fails_cleanly(&kdray(&list), "absent.obj");
    // A bandwidth that is not one.
    for bw in ["0", "-3", "nan", "inf"] {
        let flag = format!("--bandwidth={bw}");
        let out = kdray(&args(&["bench", "--quick", &flag]));
        assert_eq!(out.status.code(), Some(2), "--bandwidth {bw}");
        assert!(stderr(&out).contains("--bandwidth"), "{}", stderr(&out));
    }
    // A CSV file that cannot be written.
    let csv = dir.join("no-such-dir").join("out.csv");
    let mut list = args(&["bench", "--quick", "--csv"]);
    list.push(csv.as_os_str());
    assert_fails_cleanly(&kdray(&list), "out.csv");
}
