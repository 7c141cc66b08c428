//! The 3D view's legend: a scalar colour map's bar with its ticks and unit,
//! or the category swatches, drawn small and translucent in the view's
//! top-left corner (the axes are top-right, the scale bar bottom-right; the
//! part sits in the middle).

use crate::render::layers::{Layer, Legend};
use eframe::egui;

/// Round tick values over `[lo, hi]`: about `n` of them, steps of 1, 2 or 5
/// x 10^k.
pub fn ticks(lo: f32, hi: f32, n: usize) -> Vec<f32> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f32;
    let e = 10f32.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * e)
        .find(|s| *s >= raw * 0.999)
        .unwrap_or(10.0 * e);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-3).floor() as i64;
    (first..=last).map(|k| k as f32 * step).collect()
}

/// The legend the view shows: the scan's active mode where the scan is
/// visible and coloured by something, else the first visible layer's with
/// a legend. Returns the title (layer, mode) and the legend.
pub fn view_legend(layers: &[Layer]) -> Option<(String, &Legend)> {
    let with =
        |l: &&Layer| l.visible && l.mode().is_some_and(|m| !matches!(m.legend, Legend::None));
    let l = layers
        .iter()
        .filter(with)
        .find(|l| l.pickable)
        .or_else(|| layers.iter().find(with))?;
    let m = l.mode()?;
    Some((format!("{}: {}", l.name, m.name), &m.legend))
}

/// The colour bar (ticks, unit) or the category swatches, in the view's
/// top-left corner.
pub fn colour_bar(painter: &egui::Painter, rect: egui::Rect, title: &str, legend: &Legend) {
    match legend {
        Legend::None => {}
        Legend::Bar { map, range, unit } => {
            let title = if unit.is_empty() {
                title.to_string()
            } else {
                format!("{title}, {unit}")
            };
            scalar_bar(painter, rect, &title, *map, *range);
        }
        Legend::Categories(c) => categories(painter, rect, title, c),
    }
}

const LEGEND_FONT: f32 = 12.0;
const LEGEND_TEXT: u8 = 230;
const LEGEND_BG: [u8; 4] = [20, 22, 26, 150];
/// The legend's inset from the view's top-left corner, points.
const INSET: egui::Vec2 = egui::vec2(10.0, 10.0);

fn legend_bg() -> egui::Color32 {
    let [r, g, b, a] = LEGEND_BG;
    egui::Color32::from_rgba_unmultiplied(r, g, b, a)
}

/// A scalar colour map's bar with its title and ticks, top left: as
/// small as its labels allow (12 px wide, at most 160 px tall).
fn scalar_bar(
    painter: &egui::Painter,
    rect: egui::Rect,
    title: &str,
    map: crate::render::colormap::Colormap,
    range: [f32; 2],
) {
    let font = egui::FontId::proportional(LEGEND_FONT);
    let text = egui::Color32::from_gray(LEGEND_TEXT);
    let galley = painter.layout_no_wrap(title.to_string(), font.clone(), text);
    let h = (rect.height() * 0.3).clamp(60.0, 160.0);
    let origin = rect.left_top() + INSET;
    let (left, top) = (origin.x + 6.0, origin.y + 4.0);
    let bar = egui::Rect::from_min_size(
        egui::pos2(left, top + galley.size().y + 6.0),
        egui::vec2(12.0, h),
    );
    let right = (left + galley.size().x).max(bar.right() + 48.0);
    painter.rect_filled(
        egui::Rect::from_min_max(origin, egui::pos2(right + 6.0, bar.bottom() + 8.0)),
        4.0,
        legend_bg(),
    );
    painter.galley(egui::pos2(left, top), galley, text);
    let n = 64;
    for k in 0..n {
        let t = (k as f32 + 0.5) / n as f32;
        let c = map.eval_u8(t);
        // High values on top.
        let y1 = bar.bottom() - bar.height() * k as f32 / n as f32;
        let y0 = bar.bottom() - bar.height() * (k + 1) as f32 / n as f32;
        painter.rect_filled(
            egui::Rect::from_x_y_ranges(bar.x_range(), y0..=y1),
            0.0,
            egui::Color32::from_rgb(c[0], c[1], c[2]),
        );
    }
    let span = range[1] - range[0];
    for v in ticks(range[0], range[1], 5) {
        let t = if span.abs() > 1e-30 {
            (v - range[0]) / span
        } else {
            0.5
        };
        let y = bar.bottom() - bar.height() * t;
        painter.line_segment(
            [egui::pos2(bar.right(), y), egui::pos2(bar.right() + 5.0, y)],
            egui::Stroke::new(1.5, text),
        );
        let label = if span.abs() >= 10.0 {
            format!("{v:.0}")
        } else if span.abs() >= 1.0 {
            format!("{v:.1}")
        } else {
            format!("{v:.2}")
        };
        painter.text(
            egui::pos2(bar.right() + 8.0, y),
            egui::Align2::LEFT_CENTER,
            label,
            font.clone(),
            text,
        );
    }
}

/// A categories legend: a swatch and a name per category, under its title,
/// top left, as wide as its longest line.
fn categories(painter: &egui::Painter, rect: egui::Rect, title: &str, c: &[([u8; 3], String)]) {
    let font = egui::FontId::proportional(LEGEND_FONT);
    let text = egui::Color32::from_gray(LEGEND_TEXT);
    let row = 16.0;
    let width = |t: &str| {
        painter
            .layout_no_wrap(t.to_string(), font.clone(), text)
            .size()
            .x
    };
    let w = c
        .iter()
        .map(|(_, n)| width(n) + 18.0)
        .fold(width(title), f32::max)
        + 12.0;
    let origin = rect.left_top() + INSET;
    let rows = c.len() as f32 + 1.0;
    painter.rect_filled(
        egui::Rect::from_min_size(origin, egui::vec2(w, row * rows + 8.0)),
        4.0,
        legend_bg(),
    );
    let top = origin + egui::vec2(6.0, 4.0);
    painter.text(top, egui::Align2::LEFT_TOP, title, font.clone(), text);
    for (k, (col, name)) in c.iter().enumerate() {
        let y = top.y + row * (k as f32 + 1.0);
        let sw = egui::Rect::from_min_size(egui::pos2(top.x, y + 2.0), egui::vec2(12.0, 12.0));
        painter.rect_filled(sw, 2.0, egui::Color32::from_rgb(col[0], col[1], col[2]));
        painter.text(
            egui::pos2(sw.right() + 6.0, y),
            egui::Align2::LEFT_TOP,
            name,
            font.clone(),
            text,
        );
    }
}
