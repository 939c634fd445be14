//! `kdray view` in a real window, on a virtual X server (Xvfb): it opens,
//! runs its frames, and the screenshot of the last one is the image `kdray
//! render` makes of the same scene, time and camera, pixel for pixel.
//!
//! Without Xvfb the test says so and passes, unless `KDRAY_REQUIRE_XVFB`
//! is set (`.ci/run` installs Xvfb and sets it).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// An Xvfb server on the display it chose, killed when dropped.
struct Xvfb {
    child: Child,
    number: u32,
}

impl Xvfb {
    fn display(&self) -> String {
        format!(":{}", self.number)
    }
}

impl Drop for Xvfb {
    /// Std can only kill (SIGKILL), which leaves the server no chance to
    /// remove its lock file and socket; left behind, each run would take a
    /// display for good. So they are removed here, once the server is gone.
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(format!("/tmp/.X{}-lock", self.number));
        let _ = std::fs::remove_file(format!("/tmp/.X11-unix/X{}", self.number));
    }
}

/// Where `name` is on the PATH.
fn find(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| Path::new(d).join(name))
        .find(|p| p.is_file())
}

/// Start Xvfb on a display it picks itself (`-displayfd`): the server takes
/// the first free display, clears stale locks of dead servers, and writes
/// the number to its standard output once it accepts connections.
fn start_xvfb() -> Option<Xvfb> {
    let Some(bin) = find("Xvfb") else {
        assert!(
            std::env::var_os("KDRAY_REQUIRE_XVFB").is_none(),
            "KDRAY_REQUIRE_XVFB is set but Xvfb is not on the PATH"
        );
        eprintln!("Xvfb not found: the viewer test is skipped (apt install xvfb)");
        return None;
    };
    // Its messages go to a file: a pipe nobody reads could fill and stall it.
    let log = std::env::temp_dir().join(format!("kdray-xvfb-{}.log", std::process::id()));
    let mut child = Command::new(&bin)
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "800x600x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).expect("Xvfb's log is created"))
        .spawn()
        .expect("Xvfb starts");
    // The line comes when the server is ready; end of file if it gave up.
    let mut line = String::new();
    let stdout = child.stdout.take().expect("Xvfb's stdout is piped");
    let _ = BufReader::new(stdout).read_line(&mut line);
    let number = line.trim().parse().ok();
    let messages = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    match number {
        Some(number) => Some(Xvfb { child, number }),
        None => {
            let _ = child.kill();
            let _ = child.wait();
            panic!("Xvfb gave no display number (it printed {line:?}): {messages}");
        }
    }
}

#[test]
fn the_viewer_shows_what_render_makes() {
    let Some(x) = start_xvfb() else { return };
    let dir = std::env::temp_dir().join(format!("kdray-viewer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (shot, still) = (dir.join("shot.png"), dir.join("render.png"));
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .args([
            "view",
            "--frames",
            "20",
            "--width",
            "160",
            "--height",
            "120",
            "--screenshot",
        ])
        .arg(&shot)
        .env("DISPLAY", x.display())
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("kdray runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("20 frames in") && text.contains("FPS"),
        "{text}"
    );
    // Frame 19 (the 20th) of the viewer's 240-frame loop.
    let time = kdray::scene::animation::frame_time(19, 240);
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .args([
            "render",
            "--width",
            "160",
            "--height",
            "120",
            "--threads",
            "1",
        ])
        .args(["--time", &time.to_string(), "-o"])
        .arg(&still)
        .output()
        .expect("kdray runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a = image::open(&shot).unwrap().to_rgb8();
    let b = image::open(&still).unwrap().to_rgb8();
    assert_eq!(a.dimensions(), (160, 120));
    let first = *a.get_pixel(0, 0);
    assert!(a.pixels().any(|p| *p != first), "the screenshot is blank");
    let differ = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert_eq!(differ, 0, "{differ} pixels differ from kdray render");
    std::fs::remove_dir_all(&dir).unwrap();
}
