//! The pinhole camera and the protocol's standard view.

use glam::Vec3;

use crate::geometry::{Aabb, Ray};
use crate::scene::{PointLight, View};

/// A pinhole look-at camera producing primary rays through pixel centres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// Unit forward direction.
    pub forward: Vec3,
    /// Unit right direction (image x).
    pub right: Vec3,
    /// Unit up direction (image -y).
    pub up: Vec3,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl Camera {
    /// A camera at `eye` looking at `target` with `up` roughly up.
    pub fn look_at(
        eye: Vec3,
        target: Vec3,
        up: Vec3,
        fov_y_degrees: f32,
        width: u32,
        height: u32,
    ) -> Camera {
        let forward = (target - eye).normalize_or(Vec3::NEG_Z);
        let mut right = forward.cross(up).normalize_or_zero();
        if right == Vec3::ZERO {
            right = forward.any_orthonormal_vector();
        }
        let up = right.cross(forward);
        Camera {
            eye,
            forward,
            right,
            up,
            fov_y: fov_y_degrees.to_radians(),
            width: width.max(1),
            height: height.max(1),
        }
    }

    /// The camera of `view` for a `width` x `height` image.
    pub fn from_view(view: &View, width: u32, height: u32) -> Camera {
        Camera::look_at(
            view.eye,
            view.target,
            view.up,
            view.fov_y_degrees,
            width,
            height,
        )
    }

    /// The benchmark protocol's standard view (see [`crate::metrics`]): `c`
    /// the box centre, `r` half its diagonal, eye at `c + normalize(0.3, 0.4,
    /// 1) * 2.2 r` looking at `c`, up +Y, 45 degrees vertical field of view.
    pub fn standard_view(bounds: Aabb, width: u32, height: u32) -> Camera {
        let (c, r) = standard_center_radius(bounds);
        let eye = c + Vec3::new(0.3, 0.4, 1.0).normalize() * 2.2 * r;
        Camera::look_at(eye, c, Vec3::Y, 45.0, width, height)
    }

    /// The standard light for a standard view of `bounds`: white, intensity
    /// 1, at `eye + (r, 2r, 0)`.
    pub fn standard_light(bounds: Aabb) -> PointLight {
        let (c, r) = standard_center_radius(bounds);
        let eye = c + Vec3::new(0.3, 0.4, 1.0).normalize() * 2.2 * r;
        PointLight {
            position: eye + Vec3::new(r, 2.0 * r, 0.0),
            color: Vec3::ONE,
        }
    }

    /// `n` point lights for a standard view of `bounds`: the first is the
    /// [standard light](Self::standard_light); the others are it turned
    /// about the vertical axis through the box centre by multiples of
    /// `360 / n` degrees. Each has intensity `1 / n`, so the total stays 1.
    pub fn standard_lights(bounds: Aabb, n: usize) -> Vec<PointLight> {
        let (c, _) = standard_center_radius(bounds);
        let first = Camera::standard_light(bounds);
        (0..n)
            .map(|k| {
                let turn = glam::Quat::from_rotation_y(std::f32::consts::TAU * k as f32 / n as f32);
                PointLight {
                    position: c + turn * (first.position - c),
                    color: first.color / n as f32,
                }
            })
            .collect()
    }

    /// The primary ray through the centre of pixel `(x, y)` (y down).
    #[inline]
    pub fn primary_ray(&self, x: u32, y: u32) -> Ray {
        self.ray_at(x as f32 + 0.5, y as f32 + 0.5)
    }

    /// The primary ray through the image point `(px, py)` in pixels.
    #[inline]
    pub fn ray_at(&self, px: f32, py: f32) -> Ray {
        self.pixel_rays().ray_at(px, py)
    }

    /// The camera with its per-image constants worked out, for making many
    /// primary rays: the same rays as [`Camera::ray_at`], bit for bit.
    #[inline]
    pub fn pixel_rays(&self) -> PixelRays {
        PixelRays {
            eye: self.eye,
            forward: self.forward,
            right: self.right,
            up: self.up,
            half_height: (self.fov_y * 0.5).tan(),
            aspect: self.width as f32 / self.height as f32,
            width: self.width as f32,
            height: self.height as f32,
        }
    }

    /// All primary rays, row by row.
    pub fn rays(&self) -> impl Iterator<Item = Ray> + '_ {
        (0..self.height).flat_map(move |y| (0..self.width).map(move |x| self.primary_ray(x, y)))
    }
}

/// A camera's primary rays, with the field-of-view tangent and the aspect
/// ratio computed once ([`Camera::pixel_rays`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelRays {
    eye: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    half_height: f32,
    aspect: f32,
    width: f32,
    height: f32,
}

impl PixelRays {
    /// The primary ray through the centre of pixel `(x, y)` (y down).
    #[inline]
    pub fn primary_ray(&self, x: u32, y: u32) -> Ray {
        self.ray_at(x as f32 + 0.5, y as f32 + 0.5)
    }

    /// The primary ray through the image point `(px, py)` in pixels.
    #[inline]
    pub fn ray_at(&self, px: f32, py: f32) -> Ray {
        let (h, aspect) = (self.half_height, self.aspect);
        let sx = (2.0 * px / self.width - 1.0) * h * aspect;
        let sy = (1.0 - 2.0 * py / self.height) * h;
        Ray::new(
            self.eye,
            (self.forward + self.right * sx + self.up * sy).normalize(),
        )
    }
}

fn standard_center_radius(bounds: Aabb) -> (Vec3, f32) {
    if bounds.is_empty() {
        return (Vec3::ZERO, 1.0);
    }
    let r = 0.5 * bounds.extent().length();
    (bounds.center(), if r > 0.0 { r } else { 1.0 })
}
