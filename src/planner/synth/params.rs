//! What a generated case is made from: the generator's parameters and a
//! CAD part to generate from.

use super::shapes::PartKind;
use crate::planner::io::Units;
use serde::{Deserialize, Serialize};

/// What to generate. Defaults are the paper's case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthParams {
    pub part: PartKind,
    pub seed: u64,
    /// Target triangle edge of the CAD mesh, mm.
    pub edge_mm: f64,
    /// Largest dimensional error of the real part, % of each dimension
    /// (the spec's tolerances are ±3 %).
    pub deform_pct: f64,
    /// Amplitude of the smooth warp, mm (the spec's profile tolerance is 0.5).
    pub warp_mm: f64,
    /// Scanner noise sigma, mm.
    pub noise_mm: f64,
    /// Per-view stitching error: translation (mm) and rotation (degrees).
    pub stitch_mm: f64,
    pub stitch_deg: f64,
    /// Number of viewpoints (the last looks from nearly straight above).
    pub views: usize,
    /// Point spacing of the scan on the part, mm.
    pub scan_spacing_mm: f64,
    /// Share of the contour with tall flash (6 to 10.4 mm).
    pub tall_share: f64,
    pub flash_thickness_mm: f64,
    /// Generate flash at all (off: a clean part, for registration tests).
    pub flash: bool,
    /// Error of each clicked burr-plane point, mm (sigma).
    pub click_error_mm: f64,
    pub clicks: usize,
    /// Generate from this CAD file instead of the family (`part` then only
    /// names the case's defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cad: Option<CadPart>,
    /// The scan as one stitched file, as most scanner software exports it:
    /// no view index, no viewpoints.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub merged: bool,
}

/// A CAD file to generate from: its units, where a mould would split it
/// (a point and the normal of the parting plane, in the file's frame, mm)
/// and, optionally, the drawing's tolerances (a tolerances TOML; without
/// it ±3 % on the bounding box's three dimensions and 0.5 mm profile).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CadPart {
    pub path: std::path::PathBuf,
    #[serde(default)]
    pub units: Units,
    pub plane_point_mm: [f64; 3],
    pub plane_normal: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerances: Option<std::path::PathBuf>,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            part: PartKind::Cover,
            seed: 1,
            edge_mm: 1.5,
            deform_pct: 3.0,
            warp_mm: 0.2,
            noise_mm: 0.05,
            stitch_mm: 0.1,
            stitch_deg: 0.05,
            views: 5,
            scan_spacing_mm: 0.5,
            tall_share: 1.0 / 3.0,
            flash_thickness_mm: 2.0,
            flash: true,
            click_error_mm: 0.2,
            clicks: 5,
            cad: None,
            merged: false,
        }
    }
}
