//! The colours the panels and dialogs say good, marginal and bad with.

use eframe::egui::Color32;

pub const OK: Color32 = Color32::from_rgb(120, 210, 120);
pub const WARN: Color32 = Color32::from_rgb(240, 170, 60);
pub const BAD: Color32 = Color32::from_rgb(230, 90, 90);
/// A check that passed with little margin.
pub const MARGINAL: Color32 = Color32::from_rgb(235, 180, 60);
/// The error dialog's text.
pub const ERROR_TEXT: Color32 = Color32::from_rgb(240, 120, 110);
