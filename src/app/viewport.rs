//! The 3D viewport widget: camera input (CloudCompare/MeshLab conventions),
//! the wgpu paint callback, pick markers, the hover read-out and an axes
//! gizmo.

use super::legend::{self, view_legend};
use crate::planner::geometry::math::Point3;
use crate::render::camera::{Camera, ViewPreset};
use crate::render::gpu::{level_of_detail, Draw, FrameUniform, SceneRenderer, ViewCallback};
use crate::render::layers::{scene_bounds, Layer};
use crate::render::pick::pick_point;
use eframe::egui;
use glam::{Vec2, Vec3};

/// What the viewport asks the app to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    AddPick(Point3),
    /// A point Ctrl+clicked on the CAD (part frame), where the viewport was
    /// asked for one ([`Viewport::want_cad_pick`]).
    AddCadPick(Point3),
    MovePick(usize, Point3),
}

pub struct Viewport {
    pub camera: Camera,
    /// Splat size, px.
    pub point_px: f32,
    /// Hover read-out: coordinates and the active layer's value.
    pub hover: Option<String>,
    drag_pick: Option<usize>,
    /// Pointer position and layer state the read-out was made for.
    last_hover: Option<(egui::Pos2, Vec<(u64, usize)>)>,
    fitted: bool,
    /// The last frame's size in points (for tests and picking).
    pub size: Vec2,
    pub rect: egui::Rect,
    /// Meshes the cursor can hit (parry ray casts), by layer key, with
    /// their placement.
    pub meshes: Vec<(
        String,
        std::sync::Arc<parry3d_f64::shape::TriMesh>,
        nalgebra::Isometry3<f64>,
    )>,
    /// Points drawn while the camera moves (an even subsample of the point
    /// layers; 0: always all of them). The whole cloud is drawn once the
    /// camera has been still for [`SETTLE_S`].
    pub lod_points: u32,
    /// The last frame's camera (view-projection and eye) and until when
    /// (egui time, s) the camera counts as moving.
    last_view: Option<FrameUniform>,
    moving_until: f64,
    /// Whether the last frame drew the level of detail (the camera moving).
    pub drew_lod: bool,
    /// A Ctrl+click picks the CAD (a mesh layer `cad.*`) rather than the
    /// scan: the next point of an alignment by point pairs.
    pub want_cad_pick: bool,
    /// Points of the point layers the last frame drew.
    pub drawn_points: u64,
}

/// How long the camera must be still before the whole cloud is drawn, s.
pub const SETTLE_S: f64 = 0.25;

impl Default for Viewport {
    fn default() -> Self {
        Viewport {
            camera: Camera::default(),
            point_px: 3.0,
            hover: None,
            drag_pick: None,
            last_hover: None,
            fitted: false,
            size: Vec2::new(1.0, 1.0),
            rect: egui::Rect::NOTHING,
            meshes: Vec::new(),
            lod_points: crate::render::gpu::LOD_POINTS,
            last_view: None,
            moving_until: f64::NEG_INFINITY,
            drew_lod: false,
            drawn_points: 0,
            want_cad_pick: false,
        }
    }
}

/// The scan point under a cursor position (points, relative to the view):
/// the pickable layer, the point's index in it, its world position.
pub fn pick_scan<'a>(
    layers: &'a [Layer],
    cam: &Camera,
    size: Vec2,
    at: Vec2,
    radius_px: f32,
) -> Option<(&'a Layer, usize, Vec3)> {
    let l = layers.iter().find(|l| l.pickable && l.visible)?;
    let positions = match &*l.geometry {
        crate::render::Geometry::Points { positions } => positions,
        _ => return None,
    };
    pick_point(positions, &l.model, cam, size, at, radius_px).map(|p| (l, p.index, p.world))
}

/// The meshes the cursor can hit, by layer key, with their placement.
type PickMeshes = [(
    String,
    std::sync::Arc<parry3d_f64::shape::TriMesh>,
    nalgebra::Isometry3<f64>,
)];

/// The nearest hit of the cursor's ray on a visible mesh layer whose key
/// `keep` takes: (layer name, world point, the mesh's placement).
fn nearest_mesh_hit<'a>(
    meshes: &'a PickMeshes,
    layers: &[Layer],
    cam: &Camera,
    (size, at): (Vec2, Vec2),
    keep: impl Fn(&str) -> bool,
) -> Option<(String, Point3, &'a nalgebra::Isometry3<f64>)> {
    let e = cam.eye();
    let eye = Point3::new(e.x as f64, e.y as f64, e.z as f64);
    meshes
        .iter()
        .filter(|(key, _, _)| keep(key))
        .filter_map(|(key, m, iso)| {
            let l = layers.iter().find(|l| &l.key == key && l.visible)?;
            let h = crate::render::pick::pick_mesh(m, iso, cam, size, at)?;
            Some((l.name.clone(), Point3::new(h[0], h[1], h[2]), iso))
        })
        .min_by(|a, b| (a.1 - eye).norm().total_cmp(&(b.1 - eye).norm()))
}

/// The nearest hit of the cursor's ray on a visible mesh layer: (layer
/// name, world point).
pub fn pick_meshes(
    meshes: &PickMeshes,
    layers: &[Layer],
    cam: &Camera,
    size: Vec2,
    at: Vec2,
) -> Option<(String, Vec3)> {
    let (name, w, _) = nearest_mesh_hit(meshes, layers, cam, (size, at), |_| true)?;
    Some((name, Vec3::new(w.x as f32, w.y as f32, w.z as f32)))
}

/// The nearest hit of the cursor's ray on a visible CAD layer (`cad.*`),
/// in the part frame (the layer's placement undone).
pub fn pick_cad(
    meshes: &PickMeshes,
    layers: &[Layer],
    cam: &Camera,
    size: Vec2,
    at: Vec2,
) -> Option<Point3> {
    let (_, w, iso) = nearest_mesh_hit(meshes, layers, cam, (size, at), |k| k.starts_with("cad."))?;
    Some(iso.inverse() * w)
}

fn to_point(v: Vec3) -> Point3 {
    Point3::new(v.x as f64, v.y as f64, v.z as f64)
}

impl Viewport {
    /// Frames the part: every visible layer but the arm's.
    pub fn fit(&mut self, layers: &[Layer]) {
        let part: Vec<Layer> = layers
            .iter()
            .filter(|l| l.visible && !l.key.starts_with("robot."))
            .cloned()
            .collect();
        self.fit_all(if part.is_empty() { layers } else { &part });
    }

    /// Frames every visible layer (the arm and the part: "Fit cell").
    pub fn fit_all(&mut self, layers: &[Layer]) {
        if let Some((c, r)) = scene_bounds(layers) {
            self.camera.fit(c, r);
            self.fitted = true;
        }
    }

    /// Fits the camera again to the next frame's layers (another job).
    pub fn reset_fit(&mut self) {
        self.fitted = false;
        self.hover = None;
        self.last_hover = None;
        self.drag_pick = None;
    }

    /// Centres the view on `p` (robot frame, mm) at `distance_mm`.
    pub fn look_at(&mut self, p: &Point3, distance_mm: f32) {
        self.camera.pivot = Vec3::new(p.x as f32, p.y as f32, p.z as f32);
        self.camera.distance = distance_mm.max(1.0);
    }

    /// The view's buttons and sliders; true when "Fit cell" was clicked
    /// (the caller shows the arm, then frames it with the part).
    pub fn controls(&mut self, ui: &mut egui::Ui, layers: &[Layer]) -> bool {
        let mut cell = false;
        ui.horizontal_wrapped(|ui| {
            if ui
                .button("Fit")
                .on_hover_text("frame the part (every visible layer but the arm) (F)")
                .clicked()
            {
                self.fit(layers);
            }
            cell = ui
                .button("Fit cell")
                .on_hover_text("show the arm and frame it with the part (Shift+F)")
                .clicked();
            for (label, v) in [
                ("Top", ViewPreset::Top),
                ("Front", ViewPreset::Front),
                ("Side", ViewPreset::Side),
                ("Iso", ViewPreset::Iso),
            ] {
                if ui.button(label).clicked() {
                    self.camera.preset(v);
                }
            }
            ui.checkbox(&mut self.camera.orthographic, "orthographic");
        });
        ui.add(egui::Slider::new(&mut self.point_px, 1.0..=12.0).text("point size (px)"));
        ui.add(
            egui::Slider::new(&mut self.lod_points, 0..=2_000_000)
                .logarithmic(true)
                .text("points while moving"),
        )
        .on_hover_text(
            "while the camera moves, an even subsample of this many points is drawn (the whole cloud once it stops); 0 draws every point always",
        );
        ui.label(
            egui::RichText::new("left-drag orbit · right/middle-drag pan · wheel zoom at cursor · double-click sets the pivot")
                .small(),
        );
        cell
    }

    /// Draws the view and handles its input.
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        frame: &eframe::Frame,
        layers: &[Layer],
    ) -> Option<Event> {
        let (rect, resp) =
            ui.allocate_exact_size(ui.available_size(), egui::Sense::click_and_drag());
        self.rect = rect;
        self.size = Vec2::new(rect.width().max(1.0), rect.height().max(1.0));
        if !self.fitted && !layers.is_empty() {
            self.fit(layers);
        }
        let markers = self.pick_markers(layers);
        let event = self.handle_input(ui, &resp, layers, &markers);
        self.update_hover(layers, resp.hover_pos());
        self.paint_scene(ui, frame, layers);
        self.paint_overlays(ui, &resp, &markers, layers);
        event
    }

    /// View position of a screen position.
    fn local(&self, p: egui::Pos2) -> Vec2 {
        Vec2::new(p.x - self.rect.left(), p.y - self.rect.top())
    }

    /// The burr-plane picks on screen (index, view position), when shown.
    fn pick_markers(&self, layers: &[Layer]) -> Vec<(usize, Vec2)> {
        layers
            .iter()
            .find(|l| l.key == "picks" && l.visible)
            .map(|l| {
                l.geometry
                    .positions()
                    .iter()
                    .enumerate()
                    .filter_map(|(k, p)| {
                        self.camera
                            .project(Vec3::from(*p), self.size)
                            .map(|(s, _)| (k, s))
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Orbit, pan, zoom, pivot; dragging a pick moves it, Ctrl-click adds one.
    fn handle_input(
        &mut self,
        ui: &egui::Ui,
        resp: &egui::Response,
        layers: &[Layer],
        markers: &[(usize, Vec2)],
    ) -> Option<Event> {
        let size = self.size;
        let mut event = None;
        if resp.drag_started_by(egui::PointerButton::Primary) {
            // Where the button went down (a drag starts some pixels later).
            let origin = ui.input(|i| i.pointer.press_origin());
            if let Some(pos) = origin.or_else(|| resp.interact_pointer_pos()) {
                let at = self.local(pos);
                self.drag_pick = markers
                    .iter()
                    .filter(|(_, s)| (*s - at).length() < 10.0)
                    .min_by(|a, b| (a.1 - at).length().total_cmp(&(b.1 - at).length()))
                    .map(|m| m.0);
            }
        }
        if resp.dragged_by(egui::PointerButton::Primary) && self.drag_pick.is_none() {
            let d = resp.drag_delta();
            self.camera.orbit(Vec2::new(d.x, d.y));
        }
        if resp.dragged_by(egui::PointerButton::Secondary)
            || resp.dragged_by(egui::PointerButton::Middle)
        {
            let d = resp.drag_delta();
            self.camera.pan(Vec2::new(d.x, d.y), size.y);
        }
        if resp.drag_stopped() {
            let at = resp
                .interact_pointer_pos()
                .or_else(|| ui.input(|i| i.pointer.latest_pos()));
            if let (Some(k), Some(pos)) = (self.drag_pick.take(), at) {
                if let Some((_, _, w)) = pick_scan(layers, &self.camera, size, self.local(pos), 8.0)
                {
                    event = Some(Event::MovePick(k, to_point(w)));
                }
            }
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                if let Some(pos) = resp.hover_pos() {
                    let at = self.local(pos);
                    self.camera.zoom_at(scroll / 50.0, at, size);
                }
            }
        }
        if resp.double_clicked() {
            if let Some(pos) = resp.interact_pointer_pos() {
                let at = self.local(pos);
                if let Some((_, _, w)) = pick_scan(layers, &self.camera, size, at, 8.0) {
                    self.camera.pivot = w;
                } else if let Some((_, w)) =
                    pick_meshes(&self.meshes, layers, &self.camera, size, at)
                {
                    self.camera.pivot = w;
                }
            }
        } else if resp.clicked() && ui.input(|i| i.modifiers.command || i.modifiers.ctrl) {
            if let Some(pos) = resp.interact_pointer_pos() {
                let at = self.local(pos);
                if self.want_cad_pick {
                    event = pick_cad(&self.meshes, layers, &self.camera, size, at)
                        .map(Event::AddCadPick);
                } else if let Some((_, _, w)) = pick_scan(layers, &self.camera, size, at, 8.0) {
                    event = Some(Event::AddPick(to_point(w)));
                }
            }
        }
        event
    }

    /// The hover read-out: what is under the pointer (only recomputed when
    /// the pointer moved or a layer changed).
    fn update_hover(&mut self, layers: &[Layer], hover: Option<egui::Pos2>) {
        let state: Vec<(u64, usize)> = layers.iter().map(|l| (l.version, l.active_mode)).collect();
        let key = hover.map(|h| (h, state));
        if key == self.last_hover {
            return;
        }
        self.last_hover = key;
        let size = self.size;
        self.hover = hover.and_then(|pos| {
            let at = self.local(pos);
            let Some((l, i, w)) = pick_scan(layers, &self.camera, size, at, 6.0) else {
                let (name, w) = pick_meshes(&self.meshes, layers, &self.camera, size, at)?;
                return Some(format!("{name}: ({:.2}, {:.2}, {:.2}) mm", w.x, w.y, w.z));
            };
            let mut s = format!("{}: ({:.2}, {:.2}, {:.2}) mm", l.name, w.x, w.y, w.z);
            if let Some(m) = l.mode() {
                if let Some(t) = m.readout_text(i) {
                    s += &format!("\n{}: {t}", m.name);
                }
            }
            Some(s)
        });
    }

    /// The 3D scene: GPU data first (only what changed is uploaded), then the
    /// paint callback.
    fn paint_scene(&mut self, ui: &egui::Ui, frame: &eframe::Frame, layers: &[Layer]) {
        let (rect, size) = (self.rect, self.size);
        let ppp = ui.ctx().pixels_per_point();
        let px = [(size.x * ppp).round() as u32, (size.y * ppp).round() as u32];
        let Some(rs) = frame.wgpu_render_state() else {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "no wgpu renderer: the 3D view needs eframe's wgpu backend",
                egui::FontId::proportional(16.0),
                egui::Color32::LIGHT_RED,
            );
            return;
        };
        if let Some(r) = rs
            .renderer
            .write()
            .callback_resources
            .get_mut::<SceneRenderer>()
        {
            r.sync(&rs.device, layers);
        }
        let visible: Vec<&Layer> = layers.iter().filter(|l| l.visible).collect();
        let mut draws: Vec<Draw> = visible
            .iter()
            .map(|l| Draw::for_view(l, &self.camera, size))
            .collect();
        let frame_u = FrameUniform::new(&self.camera, px, self.point_px * ppp);
        let now = ui.input(|i| i.time);
        if self.camera_moved(&frame_u) {
            self.moving_until = now + SETTLE_S;
        }
        self.drew_lod = now < self.moving_until;
        if self.drew_lod {
            let totals: Vec<u32> = visible.iter().map(|l| l.geometry.len() as u32).collect();
            level_of_detail(&mut draws, &totals, self.lod_points);
            // The whole cloud once the camera has settled.
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_secs_f64(
                    (self.moving_until - now).max(0.0) + 0.01,
                ));
        }
        self.drawn_points = draws
            .iter()
            .zip(&visible)
            .filter(|(d, _)| d.points)
            .map(|(d, l)| u64::from(d.count.unwrap_or(l.geometry.len() as u32)))
            .sum();
        let cb = ViewCallback {
            size: px,
            frame: frame_u,
            draws,
        };
        ui.painter()
            .add(eframe::egui_wgpu::Callback::new_paint_callback(rect, cb));
    }

    /// Whether the camera differs from the last frame's (and remembers
    /// this one's); the first frame and a resize do not count as moving.
    fn camera_moved(&mut self, f: &FrameUniform) -> bool {
        let moved = self.last_view.is_some_and(|l| {
            l.viewport[..2] == f.viewport[..2] && (l.view_proj != f.view_proj || l.eye != f.eye)
        });
        self.last_view = Some(*f);
        moved
    }

    /// Pick markers, the axis gizmo and the hover read-out over the scene.
    fn paint_overlays(
        &self,
        ui: &egui::Ui,
        resp: &egui::Response,
        markers: &[(usize, Vec2)],
        layers: &[Layer],
    ) {
        let rect = self.rect;
        let painter = ui.painter_at(rect);
        // The place chosen in a plot, on top of everything (a point inside
        // the flash would be hidden by the scan).
        if let Some(l) = layers.iter().find(|l| l.key == "highlight" && l.visible) {
            for p in l.geometry.positions() {
                if let Some((s, _)) = self.camera.project(Vec3::from(p), self.size) {
                    let c = rect.min + egui::vec2(s.x, s.y);
                    let col = egui::Color32::from_rgb(255, 60, 220);
                    painter.circle_stroke(c, 10.0, egui::Stroke::new(2.5, col));
                    for d in [egui::vec2(1.0, 0.0), egui::vec2(0.0, 1.0)] {
                        painter
                            .line_segment([c + d * 5.0, c + d * 16.0], egui::Stroke::new(2.0, col));
                        painter
                            .line_segment([c - d * 5.0, c - d * 16.0], egui::Stroke::new(2.0, col));
                    }
                }
            }
        }
        if let Some((l, legend)) = view_legend(layers) {
            legend::colour_bar(&painter, rect, &l, legend);
        }
        // Nothing loaded (a new job being filled in): no scale to show.
        if layers.iter().any(|l| l.visible) {
            self.scale_bar(&painter, rect);
        }
        for (k, s) in markers {
            let p = rect.min + egui::vec2(s.x, s.y);
            let col = if self.drag_pick == Some(*k) {
                egui::Color32::WHITE
            } else {
                egui::Color32::from_rgb(250, 215, 40)
            };
            painter.circle_stroke(p, 7.0, egui::Stroke::new(2.0, col));
            painter.text(
                p + egui::vec2(9.0, -9.0),
                egui::Align2::LEFT_BOTTOM,
                format!("{}", k + 1),
                egui::FontId::proportional(15.0),
                col,
            );
        }
        self.gizmo(&painter, rect);
        if resp.hovered() {
            if let Some(h) = &self.hover {
                painter.text(
                    rect.left_bottom() + egui::vec2(8.0, -8.0),
                    egui::Align2::LEFT_BOTTOM,
                    h,
                    egui::FontId::monospace(13.0),
                    egui::Color32::from_gray(230),
                );
            }
        }
    }

    /// A bar of a round length (1, 2 or 5 x 10^k mm) about 120 px long at the
    /// pivot's depth, bottom right.
    fn scale_bar(&self, painter: &egui::Painter, rect: egui::Rect) {
        let per_px = self.camera.units_per_px(self.size.y);
        if !(per_px.is_finite() && per_px > 0.0) {
            return;
        }
        let mm = nice_length(120.0 * per_px);
        let px = mm / per_px;
        let right = rect.right_bottom() + egui::vec2(-16.0, -14.0);
        let left = right - egui::vec2(px, 0.0);
        let col = egui::Color32::from_gray(225);
        let st = egui::Stroke::new(2.0, col);
        painter.line_segment([left, right], st);
        for x in [left, right] {
            painter.line_segment([x - egui::vec2(0.0, 5.0), x + egui::vec2(0.0, 1.0)], st);
        }
        let label = if mm >= 1.0 {
            format!("{mm:.0} mm")
        } else {
            format!("{mm} mm")
        };
        let depth = if self.camera.orthographic {
            ""
        } else {
            " at the pivot"
        };
        // Right-aligned over the bar's right end: centred, a label wider
        // than the bar ran past the view's edge ("50 mm at the piv").
        painter.text(
            right - egui::vec2(0.0, 7.0),
            egui::Align2::RIGHT_BOTTOM,
            format!("{label}{depth}"),
            egui::FontId::proportional(13.0),
            col,
        );
    }

    /// X (red), Y (green), Z (blue) in the top-right corner, turned with the view.
    fn gizmo(&self, painter: &egui::Painter, rect: egui::Rect) {
        let c = rect.right_top() + egui::vec2(-48.0, 48.0);
        let view = self.camera.view();
        for (axis, col, name) in [
            (Vec3::X, egui::Color32::from_rgb(230, 70, 70), "X"),
            (Vec3::Y, egui::Color32::from_rgb(80, 200, 90), "Y"),
            (Vec3::Z, egui::Color32::from_rgb(80, 130, 240), "Z"),
        ] {
            let d = view.transform_vector3(axis);
            let end = c + egui::vec2(d.x, -d.y) * 32.0;
            painter.line_segment([c, end], egui::Stroke::new(2.5, col));
            painter.text(
                end,
                egui::Align2::CENTER_CENTER,
                name,
                egui::FontId::proportional(13.0),
                col,
            );
        }
    }
}

/// 1, 2 or 5 x 10^k: the largest not above `x` (x > 0).
pub fn nice_length(x: f32) -> f32 {
    let e = 10f32.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * e)
        .find(|v| *v <= x * 1.0001)
        .unwrap_or(e)
}

#[cfg(test)]
mod tests {
    #[test]
    fn scale_bar_lengths_and_colour_bar_ticks_are_round() {
        assert_eq!(nice_length(137.0), 100.0);
        assert_eq!(nice_length(23.0), 20.0);
        assert_eq!(nice_length(0.7), 0.5);
        assert_eq!(nice_length(5.0), 5.0);
        assert_eq!(ticks(1.5, 19.5, 5), vec![5.0, 10.0, 15.0]);
        assert_eq!(ticks(0.0, 10.4, 5), vec![0.0, 5.0, 10.0]);
        assert_eq!(ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(0.0, 1.0, 5);
        assert_eq!(t.len(), 6);
        assert!((t[3] - 0.6).abs() < 1e-6);
    }

    use super::*;
    use crate::app::legend::ticks;
    use crate::render::layers::{ColourMode, Geometry};

    #[test]
    fn mesh_layers_are_hit_only_when_visible_and_placed() {
        use parry3d_f64::math::Point;
        let v = vec![
            Point::new(-10.0, -10.0, 0.0),
            Point::new(10.0, -10.0, 0.0),
            Point::new(10.0, 10.0, 0.0),
            Point::new(-10.0, 10.0, 0.0),
        ];
        let m = std::sync::Arc::new(
            parry3d_f64::shape::TriMesh::new(v, vec![[0, 1, 2], [0, 2, 3]]).unwrap(),
        );
        let iso = nalgebra::Isometry3::translation(100.0, 0.0, 5.0);
        let mut layer = Layer::new(
            "cad.placed",
            "CAD",
            Geometry::Mesh {
                positions: vec![[0.0; 3]; 3],
                normals: vec![[0.0, 0.0, 1.0]; 3],
            },
            vec![ColourMode::uniform("grey", [128; 3])],
        );
        let mut cam = Camera::default();
        cam.fit(Vec3::new(100.0, 0.0, 5.0), 20.0);
        cam.preset(ViewPreset::Top);
        let size = Vec2::new(400.0, 300.0);
        let target = Vec3::new(103.0, -2.0, 5.0);
        let (at, _) = cam.project(target, size).unwrap();
        let meshes = vec![("cad.placed".to_string(), m, iso)];
        let (name, w) = pick_meshes(&meshes, std::slice::from_ref(&layer), &cam, size, at).unwrap();
        assert_eq!(name, "CAD");
        assert!((w - target).length() < 1e-2, "{w}");
        layer.visible = false;
        assert!(pick_meshes(&meshes, &[layer], &cam, size, at).is_none());
    }
}
