//! `kdray view` in a real window, on a virtual X server (Xvfb): it opens,
//! runs its frames, and the screenshot of the last one is the image `kdray
//! render` makes of the same scene, time and camera, pixel for pixel.
//!
//! Without Xvfb the test says so and passes, unless `KDRAY_REQUIRE_XVFB`
//! is set (`.ci/run` installs Xvfb and sets it).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// An Xvfb server, killed when dropped.
struct Xvfb {
    child: Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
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

/// Start Xvfb on the first free display from :91, waiting for its socket.
fn start_xvfb() -> Option<Xvfb> {
    let Some(bin) = find("Xvfb") else {
        assert!(
            std::env::var_os("KDRAY_REQUIRE_XVFB").is_none(),
            "KDRAY_REQUIRE_XVFB is set but Xvfb is not on the PATH"
        );
        eprintln!("Xvfb not found: the viewer test is skipped (apt install xvfb)");
        return None;
    };
    for n in 91..120 {
        let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
        if socket.exists() || Path::new(&format!("/tmp/.X{n}-lock")).exists() {
            continue;
        }
        let child = Command::new(&bin)
            .arg(format!(":{n}"))
            .args(["-screen", "0", "800x600x24", "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb starts");
        let server = Xvfb {
            child,
            display: format!(":{n}"),
        };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(10) {
            if socket.exists() {
                return Some(server);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    panic!("no Xvfb display came up on :91 to :119");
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
        .env("DISPLAY", &x.display)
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
