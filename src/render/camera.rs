//! Orbit camera over a Z-up world (the robot frame), in f32 (glam).
//! Mouse conventions as in CloudCompare and MeshLab: left-drag orbits about
//! the pivot, right/middle-drag pans, the wheel zooms toward the cursor,
//! double-click sets the pivot.

use glam::{Mat4, Vec2, Vec3, Vec4};

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Camera {
    /// The point the camera orbits about and looks at.
    pub pivot: Vec3,
    /// Eye to pivot, world units (mm).
    pub distance: f32,
    /// Azimuth about +Z, radians (0: the eye on +X).
    pub yaw: f32,
    /// Elevation above the XY plane, radians.
    pub pitch: f32,
    /// Vertical field of view, radians (orthographic: the same framing).
    pub fov_y: f32,
    pub orthographic: bool,
    /// Radius of the scene about its centre: near/far planes enclose it.
    pub scene_radius: f32,
    pub scene_centre: Vec3,
}

/// A preset view direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewPreset {
    /// Looking down -Z.
    Top,
    /// Looking along +Y.
    Front,
    /// Looking along -X.
    Side,
    Iso,
}

const MAX_PITCH: f32 = std::f32::consts::FRAC_PI_2 - 1e-3;

impl Default for Camera {
    fn default() -> Self {
        Camera {
            pivot: Vec3::ZERO,
            distance: 500.0,
            yaw: -1.0,
            pitch: 0.6,
            fov_y: 35f32.to_radians(),
            orthographic: false,
            scene_radius: 200.0,
            scene_centre: Vec3::ZERO,
        }
    }
}

impl Camera {
    /// Unit vector from the pivot to the eye.
    pub fn back(&self) -> Vec3 {
        let (sp, cp) = self.pitch.sin_cos();
        let (sy, cy) = self.yaw.sin_cos();
        Vec3::new(cp * cy, cp * sy, sp)
    }
    pub fn eye(&self) -> Vec3 {
        self.pivot + self.back() * self.distance
    }
    /// Screen right and up in the world.
    pub fn right_up(&self) -> (Vec3, Vec3) {
        let f = -self.back();
        let r = f.cross(Vec3::Z).try_normalize().unwrap_or(Vec3::X);
        (r, r.cross(f))
    }
    pub fn view(&self) -> Mat4 {
        let (_, up) = self.right_up();
        Mat4::look_at_rh(self.eye(), self.pivot, up)
    }
    fn near_far(&self) -> (f32, f32) {
        let d = (self.eye() - self.scene_centre).length();
        let r = self.scene_radius.max(1e-3) * 1.5;
        let far = d + r;
        let near = if self.orthographic {
            d - r
        } else {
            (d - r).max(far * 1e-4)
        };
        (near, far)
    }
    /// World units per pixel at the pivot's depth.
    pub fn units_per_px(&self, viewport_h: f32) -> f32 {
        2.0 * self.distance * (0.5 * self.fov_y).tan() / viewport_h.max(1.0)
    }
    pub fn proj(&self, aspect: f32) -> Mat4 {
        let (near, far) = self.near_far();
        let aspect = aspect.max(1e-3);
        if self.orthographic {
            let h = self.distance * (0.5 * self.fov_y).tan();
            Mat4::orthographic_rh(-h * aspect, h * aspect, -h, h, near, far)
        } else {
            Mat4::perspective_rh(self.fov_y, aspect, near, far)
        }
    }
    pub fn view_proj(&self, size: Vec2) -> Mat4 {
        self.proj(size.x / size.y.max(1.0)) * self.view()
    }
    /// For shading: the eye (w = 1) or, orthographic, the view direction (w = 0).
    pub fn eye_uniform(&self) -> Vec4 {
        if self.orthographic {
            (-self.back()).extend(0.0)
        } else {
            self.eye().extend(1.0)
        }
    }

    /// Pixel position (origin top left) and depth (0 near .. 1 far) of a world
    /// point, or `None` behind the camera.
    pub fn project(&self, p: Vec3, size: Vec2) -> Option<(Vec2, f32)> {
        project_with(&self.view_proj(size), p, size)
    }

    /// The ray through a pixel: origin on the near plane and unit direction.
    pub fn ray(&self, px: Vec2, size: Vec2) -> (Vec3, Vec3) {
        let inv = self.view_proj(size).inverse();
        let ndc = Vec2::new(2.0 * px.x / size.x - 1.0, 1.0 - 2.0 * px.y / size.y);
        let a = inv * Vec4::new(ndc.x, ndc.y, 0.0, 1.0);
        let b = inv * Vec4::new(ndc.x, ndc.y, 1.0, 1.0);
        let (a, b) = (a.truncate() / a.w, b.truncate() / b.w);
        (a, (b - a).normalize_or(-self.back()))
    }

    pub fn orbit(&mut self, delta_px: Vec2) {
        self.yaw -= delta_px.x * 0.008;
        self.pitch = (self.pitch + delta_px.y * 0.008).clamp(-MAX_PITCH, MAX_PITCH);
    }

    pub fn pan(&mut self, delta_px: Vec2, viewport_h: f32) {
        let (r, u) = self.right_up();
        let s = self.units_per_px(viewport_h);
        self.pivot += (-r * delta_px.x + u * delta_px.y) * s;
    }

    /// Zooms by `steps` (positive: closer) toward the world point under the
    /// cursor at the pivot's depth, so that point stays under the cursor.
    pub fn zoom_at(&mut self, steps: f32, cursor_px: Vec2, size: Vec2) {
        let f = (-steps * 0.15).exp().clamp(0.05, 20.0);
        let (o, d) = self.ray(cursor_px, size);
        // The cursor's point on the plane through the pivot facing the camera.
        let n = self.back();
        let denom = d.dot(n);
        let target = if denom.abs() > 1e-6 {
            o + d * ((self.pivot - o).dot(n) / denom)
        } else {
            self.pivot
        };
        self.pivot += (target - self.pivot) * (1.0 - f);
        self.distance = (self.distance * f).max(1e-3);
    }

    /// Frames a bounding box (centre, radius).
    pub fn fit(&mut self, centre: Vec3, radius: f32) {
        let r = radius.max(1e-3);
        self.scene_centre = centre;
        self.scene_radius = r;
        self.pivot = centre;
        self.distance = r / (0.5 * self.fov_y).sin() * 1.05;
    }

    pub fn preset(&mut self, v: ViewPreset) {
        let (yaw, pitch) = match v {
            ViewPreset::Top => (-std::f32::consts::FRAC_PI_2, MAX_PITCH),
            ViewPreset::Front => (-std::f32::consts::FRAC_PI_2, 0.0),
            ViewPreset::Side => (0.0, 0.0),
            ViewPreset::Iso => (-0.8, 0.6),
        };
        self.yaw = yaw;
        self.pitch = pitch;
    }
}

/// [`Camera::project`] with a precomputed view-projection (for many points).
pub fn project_with(view_proj: &Mat4, p: Vec3, size: Vec2) -> Option<(Vec2, f32)> {
    let c = *view_proj * p.extend(1.0);
    if c.w <= 1e-9 {
        return None;
    }
    let ndc = c.truncate() / c.w;
    Some((
        Vec2::new((ndc.x + 1.0) * 0.5 * size.x, (1.0 - ndc.y) * 0.5 * size.y),
        ndc.z,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cams() -> Vec<Camera> {
        let mut out = Vec::new();
        for ortho in [false, true] {
            for (yaw, pitch) in [(0.3, 0.4), (-2.0, -0.7), (1.0, 1.55), (3.0, 0.0)] {
                let mut c = Camera {
                    yaw,
                    pitch,
                    orthographic: ortho,
                    ..Default::default()
                };
                c.fit(Vec3::new(700.0, -100.0, 100.0), 120.0);
                out.push(c);
            }
        }
        out
    }

    #[test]
    fn project_and_ray_round_trip() {
        let size = Vec2::new(1280.0, 720.0);
        for c in cams() {
            for p in [
                Vec3::new(700.0, -100.0, 100.0),
                Vec3::new(760.0, -40.0, 80.0),
                Vec3::new(650.0, -170.0, 140.0),
            ] {
                let (px, depth) = c.project(p, size).unwrap();
                assert!((0.0..=1.0).contains(&depth), "{depth}");
                let (o, d) = c.ray(px, size);
                // The point lies on the ray through its pixel.
                let along = (p - o).dot(d);
                let off = (p - o - d * along).length();
                assert!(off < 1e-3 * c.distance, "{c:?} {p} off {off}");
                assert!(along > 0.0);
            }
            // The pivot projects to the centre.
            let (px, _) = c.project(c.pivot, size).unwrap();
            assert!((px - size * 0.5).length() < 0.05, "{px}");
        }
    }

    #[test]
    fn zoom_keeps_the_point_under_the_cursor_and_pan_follows_the_mouse() {
        let size = Vec2::new(800.0, 600.0);
        for mut c in cams() {
            let cursor = Vec2::new(600.0, 150.0);
            let (o, d) = c.ray(cursor, size);
            let n = c.back();
            let on_plane = o + d * ((c.pivot - o).dot(n) / d.dot(n));
            c.zoom_at(3.0, cursor, size);
            let (px, _) = c.project(on_plane, size).unwrap();
            assert!((px - cursor).length() < 0.5, "{px} vs {cursor}");
            // Panning by a pixel delta moves a point at pivot depth by it.
            let p = c.pivot;
            let (before, _) = c.project(p, size).unwrap();
            c.pan(Vec2::new(40.0, -25.0), size.y);
            let (after, _) = c.project(p, size).unwrap();
            assert!(
                (after - before - Vec2::new(40.0, -25.0)).length() < 0.5,
                "{before} {after}"
            );
        }
    }

    #[test]
    fn presets_look_along_the_axes() {
        let mut c = Camera::default();
        c.preset(ViewPreset::Top);
        assert!(c.back().z > 0.999);
        c.preset(ViewPreset::Front);
        assert!((c.back() - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-5);
        c.preset(ViewPreset::Side);
        assert!((c.back() - Vec3::X).length() < 1e-5);
        c.orbit(Vec2::new(0.0, 1e6));
        assert!(c.pitch < std::f32::consts::FRAC_PI_2 && c.view().is_finite());
    }
}
