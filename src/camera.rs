//! The pinhole camera: right-handed, y up, looking along −z in its own frame, `fov_y` in
//! degrees. Pixel (0, 0) is the top-left corner of the image.

use crate::geometry::Ray;
use glam::Vec3A;

/// The camera as a scene file describes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraDesc {
    pub position: Vec3A,
    pub look_at: Vec3A,
    pub up: Vec3A,
    pub fov_y: f32,
}

/// A camera prepared for one image size.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    origin: Vec3A,
    /// World-space offset of the image's top-left corner from the eye at unit distance, and
    /// the per-pixel steps to the right and down.
    corner: Vec3A,
    dx: Vec3A,
    dy: Vec3A,
}

impl Camera {
    pub fn new(desc: &CameraDesc, width: u32, height: u32) -> Camera {
        let forward = (desc.look_at - desc.position).normalize();
        let right = forward.cross(desc.up).normalize();
        let up = right.cross(forward);
        let half_h = (desc.fov_y.to_radians() * 0.5).tan();
        let half_w = half_h * width as f32 / height as f32;
        let corner = forward - right * half_w + up * half_h;
        Camera {
            origin: desc.position,
            corner,
            dx: right * (2.0 * half_w / width as f32),
            dy: -up * (2.0 * half_h / height as f32),
        }
    }

    /// The ray through image-plane position (x, y) in pixels, e.g. (px + jitter, py + jitter).
    #[inline]
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        let d = (self.corner + self.dx * x + self.dy * y).normalize();
        Ray { o: self.origin, d }
    }
}

/// True when the camera's basis is well defined: distinct eye and target, `up` not parallel
/// to the view direction, and 0 < fov_y < 180.
pub fn is_valid(desc: &CameraDesc) -> Result<(), String> {
    let f = desc.look_at - desc.position;
    if f.length_squared() == 0.0 {
        return Err("position and look_at coincide".into());
    }
    if f.normalize().cross(desc.up).length_squared() < 1e-12 {
        return Err("up is parallel to the view direction".into());
    }
    if !(desc.fov_y > 0.0 && desc.fov_y < 180.0) {
        return Err(format!("fov_y = {} is outside (0, 180) degrees", desc.fov_y));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_at_target_and_fov_spans_the_image() {
        let desc = CameraDesc {
            position: Vec3A::new(278.0, 273.0, -800.0),
            look_at: Vec3A::new(278.0, 273.0, 0.0),
            up: Vec3A::Y,
            fov_y: 40.0,
        };
        let cam = Camera::new(&desc, 200, 100);
        assert!((cam.ray(100.0, 50.0).d - Vec3A::Z).length() < 1e-6);
        let top = cam.ray(100.0, 0.0).d;
        assert!((top.y.atan2(top.z).to_degrees() - 20.0).abs() < 1e-3);
        // Looking along +z with y up, image right is world −x.
        assert!(cam.ray(200.0, 50.0).d.x < 0.0);
    }
}
