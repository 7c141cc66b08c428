//! The parameter editors' widgets: a slider with its unit, its tooltip and
//! fine steps under Shift; an integer slider; a check box; a text field.

use eframe::egui;
use std::ops::RangeInclusive;

/// A real-valued parameter: slider over `range` (typing beyond it is
/// allowed), unit suffix, tooltip. Shift while dragging the rail moves a
/// tenth as far (the number beside it does the same with Shift, as egui's
/// drag values do).
pub fn num(
    ui: &mut egui::Ui,
    v: &mut f64,
    label: &str,
    unit: &str,
    range: RangeInclusive<f64>,
    tip: &str,
) -> bool {
    let logarithmic = *range.start() > 0.0 && *range.end() / *range.start() >= 100.0;
    let suffix = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    let before = *v;
    let (lo, hi) = (*range.start(), *range.end());
    let r = ui.add(
        egui::Slider::new(v, range)
            .text(label)
            .suffix(suffix)
            .logarithmic(logarithmic)
            .clamping(egui::SliderClamping::Never),
    );
    let rail = ui.spacing().slider_width;
    let fine = r.dragged()
        && ui.input(|i| {
            i.modifiers.shift_only()
                && i.pointer
                    .press_origin()
                    .is_some_and(|p| p.x <= r.rect.left() + rail)
        });
    if fine {
        *v = fine_step(before, r.drag_delta().x, rail, lo, hi, logarithmic);
    }
    r.on_hover_text(format!(
        "{tip}\n\nShift+drag: a tenth of the step; click the number to type a value."
    ))
    .changed()
        || fine
}

/// `v` moved by a Shift-drag of `dx` points on a rail `width` wide over
/// `lo..=hi`: a tenth of what a plain drag moves it.
fn fine_step(v: f64, dx: f32, width: f32, lo: f64, hi: f64, logarithmic: bool) -> f64 {
    let t = dx as f64 / width.max(1.0) as f64 / 10.0;
    if logarithmic && v > 0.0 {
        v * (hi / lo).powf(t)
    } else {
        v + t * (hi - lo)
    }
}

/// An integer parameter.
pub fn int(
    ui: &mut egui::Ui,
    v: &mut usize,
    label: &str,
    range: RangeInclusive<usize>,
    tip: &str,
) -> bool {
    ui.add(
        egui::Slider::new(v, range)
            .text(label)
            .clamping(egui::SliderClamping::Never),
    )
    .on_hover_text(tip)
    .changed()
}

pub fn flag(ui: &mut egui::Ui, v: &mut bool, label: &str, tip: &str) -> bool {
    ui.checkbox(v, label).on_hover_text(tip).changed()
}

pub fn text(ui: &mut egui::Ui, v: &mut String, label: &str, tip: &str) -> bool {
    ui.horizontal(|ui| {
        let c = ui
            .add(egui::TextEdit::singleline(v).desired_width(110.0))
            .on_hover_text(tip)
            .changed();
        ui.label(label);
        c
    })
    .inner
}

#[cfg(test)]
mod tests {
    use super::fine_step;

    #[test]
    fn a_shift_drag_moves_a_tenth_of_a_plain_one() {
        // A 100 px rail over 0..=2.5: a plain 16 px drag moves 0.4, Shift 0.04.
        let v = fine_step(0.8, 16.0, 100.0, 0.0, 2.5, false);
        assert!((v - 0.84).abs() < 1e-9, "{v}");
        // Logarithmic 0.01..=100: 100 px is four decades, so 25 px Shift is a tenth of one.
        let v = fine_step(1.0, 25.0, 100.0, 0.01, 100.0, true);
        assert!((v - 10f64.powf(0.1)).abs() < 1e-9, "{v}");
    }
}
