//! The viewer's camera controller: orbit, pan and zoom about a target, fly
//! with the keys, and reset to the standard view, without a window (the
//! viewer feeds it mouse and key input).

use kdray::render::Camera;
use kdray::Vec3;

/// Radians of orbit per pixel of mouse drag.
pub const ORBIT_PER_PIXEL: f32 = 0.01;

/// The steepest pitch, short of straight up or down (where the view's up
/// direction would flip).
const MAX_PITCH: f32 = 1.5;

/// An orbiting camera: the eye at `distance` from `target`, in the
/// direction given by `yaw` (about +Y) and `pitch` (above the horizon).
#[derive(Clone, Debug)]
pub struct Controller {
    /// The camera it started from, given back exactly by [`Controller::reset`].
    home: Camera,
    /// Its distance to the target.
    home_distance: f32,
    target: Vec3,
    distance: f32,
    yaw: f32,
    pitch: f32,
    /// Untouched since the last reset: the camera is `home`, bit for bit.
    at_home: bool,
}

impl Controller {
    /// A controller at `home`, orbiting the point `distance` ahead of it.
    pub fn new(home: Camera, distance: f32) -> Controller {
        let distance = if distance.is_finite() && distance > 0.0 {
            distance
        } else {
            1.0
        };
        let target = home.eye + home.forward * distance;
        let back = -home.forward;
        Controller {
            home,
            home_distance: distance,
            target,
            distance,
            yaw: back.x.atan2(back.z),
            pitch: back.y.clamp(-1.0, 1.0).asin().clamp(-MAX_PITCH, MAX_PITCH),
            at_home: true,
        }
    }

    /// The camera now (the home camera's image size).
    pub fn camera(&self) -> Camera {
        if self.at_home {
            return self.home;
        }
        let back = Vec3::new(
            self.pitch.cos() * self.yaw.sin(),
            self.pitch.sin(),
            self.pitch.cos() * self.yaw.cos(),
        );
        let fov = self.home.fov_y.to_degrees();
        Camera::look_at(
            self.target + back * self.distance,
            self.target,
            Vec3::Y,
            fov,
            self.home.width,
            self.home.height,
        )
    }

    /// The point orbited.
    #[cfg(test)]
    pub fn target(&self) -> Vec3 {
        self.target
    }

    /// The eye's distance from the target.
    pub fn distance(&self) -> f32 {
        self.distance
    }

    /// Turn about the target by a mouse drag of `dx`, `dy` pixels (right
    /// and down positive): right turns the view right, down tilts it up.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.at_home = false;
        self.yaw -= dx * ORBIT_PER_PIXEL;
        self.pitch = (self.pitch + dy * ORBIT_PER_PIXEL).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Move target and eye together by a drag of `dx`, `dy` pixels: the
    /// scene follows the mouse.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        let cam = self.camera();
        self.at_home = false;
        // One pixel at the target's distance.
        let pixel = 2.0 * self.distance * (0.5 * cam.fov_y).tan() / cam.height.max(1) as f32;
        self.target += (-dx * cam.right + dy * cam.up) * pixel;
    }

    /// Zoom by `steps` wheel steps (positive: closer), 10% each.
    pub fn zoom(&mut self, steps: f32) {
        self.at_home = false;
        self.distance = (self.distance * 0.9f32.powf(steps)).max(1e-6);
    }

    /// Fly: move eye and target along the view (`forward`), its right and
    /// up by `amount` scene units each (W/S, D/A, E/Q).
    pub fn fly(&mut self, forward: f32, right: f32, up: f32, amount: f32) {
        let cam = self.camera();
        self.at_home = false;
        self.target += (cam.forward * forward + cam.right * right + cam.up * up) * amount;
    }

    /// Back to the home camera, exactly.
    pub fn reset(&mut self) {
        *self = Controller::new(self.home, self.home_distance);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn home() -> Camera {
        Camera::look_at(
            Vec3::new(0.0, 1.0, 5.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::Y,
            45.0,
            64,
            48,
        )
    }

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-4
    }

    #[test]
    fn untouched_and_reset_give_the_home_camera_exactly() {
        let mut c = Controller::new(home(), 5.0);
        assert_eq!(c.camera(), home());
        assert!(close(c.target(), Vec3::new(0.0, 1.0, 0.0)));
        c.orbit(40.0, -25.0);
        c.zoom(3.0);
        c.pan(10.0, 5.0);
        c.fly(1.0, 0.0, 0.0, 0.5);
        assert_ne!(c.camera(), home());
        c.reset();
        assert_eq!(c.camera(), home());
        assert_eq!(c.distance(), 5.0);
    }

    #[test]
    fn orbit_turns_about_the_target_and_a_full_turn_comes_back() {
        let mut c = Controller::new(home(), 5.0);
        let start = home();
        // A quarter turn right: the eye goes from +Z to -X of the target.
        c.orbit(std::f32::consts::FRAC_PI_2 / ORBIT_PER_PIXEL, 0.0);
        let cam = c.camera();
        assert!(close(cam.eye, Vec3::new(-5.0, 1.0, 0.0)), "{:?}", cam.eye);
        assert!(close(cam.forward, Vec3::X), "{:?}", cam.forward);
        assert!(((cam.eye - c.target()).length() - 5.0).abs() < 1e-4);
        // Three more quarters: back where it started.
        c.orbit(3.0 * std::f32::consts::FRAC_PI_2 / ORBIT_PER_PIXEL, 0.0);
        let cam = c.camera();
        assert!(close(cam.eye, start.eye) && close(cam.forward, start.forward));
        // Tilting never passes the pole.
        c.orbit(0.0, 1e6);
        assert!(c.camera().forward.y < 0.0 && c.camera().forward.y > -1.0);
        assert!(c.camera().eye.is_finite());
    }

    #[test]
    fn zoom_keeps_the_direction_and_pan_moves_the_target_sideways() {
        let mut c = Controller::new(home(), 5.0);
        c.zoom(1.0);
        let cam = c.camera();
        assert!((c.distance() - 4.5).abs() < 1e-5);
        assert!(close(cam.eye, Vec3::new(0.0, 1.0, 4.5)));
        assert!(close(cam.forward, home().forward));
        c.zoom(-1.0);
        assert!((c.distance() - 5.0).abs() < 1e-4);
        // Dragging right moves the target left (the scene follows the mouse).
        c.pan(48.0, 0.0);
        assert!(c.target().x < 0.0 && c.target().y == 1.0 && c.target().z.abs() < 1e-5);
        // Flying forward moves eye and target alike.
        let before = c.camera();
        c.fly(1.0, 0.0, 0.0, 2.0);
        let after = c.camera();
        assert!(close(after.eye - before.eye, before.forward * 2.0));
    }
}
