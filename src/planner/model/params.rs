//! Every stage's parameters, with documented defaults and units in the names.
//! Each is `#[serde(default)]`, so a job file names only what it changes.
//! Stages that a later issue implements already have their parameters here,
//! so job files written today stay valid.

use serde::{Deserialize, Serialize};

/// Preprocessing (Zhou 2025 §2.1.1): multi-view stitching, voxel
/// downsampling, outlier removal, normals; and the CAD's reference cloud.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PrepParams {
    /// Voxel edge for downsampling to voxel centroids, mm.
    pub voxel_mm: f64,
    /// Neighbours for statistical outlier removal (0 turns it off).
    pub outlier_k: usize,
    /// A point is an outlier when its mean neighbour distance exceeds the
    /// global mean by this many standard deviations.
    pub outlier_std: f64,
    /// Neighbours for PCA normals and covariances.
    pub normal_k: usize,
    /// Refine the views' poses against each other (sequential ICP) when the
    /// scan has several views.
    pub stitch: bool,
    /// Correspondence limit of the stitching ICP, mm.
    pub stitch_max_correspondence_mm: f64,
    /// Spacing of the reference cloud sampled on the CAD, mm.
    pub cad_spacing_mm: f64,
    /// Fit the scales to the scan: the prep stage measures the scan's point
    /// spacing and the voxel becomes at least that spacing; the rigid
    /// stage's lengths (feature voxel and radius, RANSAC inlier distance,
    /// correspondence gates, kernel) grow by the same factor. A dense scan
    /// (spacing under `voxel_mm`) keeps every value as given; `false` takes
    /// them as given always.
    pub auto_scale: bool,
}
impl Default for PrepParams {
    fn default() -> Self {
        PrepParams {
            voxel_mm: 1.0,
            outlier_k: 20,
            outlier_std: 2.0,
            normal_k: 20,
            stitch: true,
            stitch_max_correspondence_mm: 2.0,
            cad_spacing_mm: 0.5,
            auto_scale: true,
        }
    }
}

/// The per-point cost of a local rigid registration (the rigid stage's
/// `method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Cost {
    /// `|T p - q|²` (Besl & McKay 1992).
    #[serde(alias = "point")]
    Icp,
    /// `(n_q · (T p - q))²` (Chen & Medioni 1992).
    Plane,
    /// `d^T (C_q + R C_p R^T)^-1 d`, `d = T p - q` (Segal et al. 2009).
    Gicp,
}

impl Cost {
    /// The name job files and the CLI use.
    pub fn name(self) -> &'static str {
        match self {
            Cost::Icp => "icp",
            Cost::Plane => "plane",
            Cost::Gicp => "gicp",
        }
    }
}

impl std::fmt::Display for Cost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Cost {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "icp" | "point" => Ok(Cost::Icp),
            "plane" => Ok(Cost::Plane),
            "gicp" => Ok(Cost::Gicp),
            _ => Err(format!(
                "unknown registration method `{s}` (icp, plane or gicp)"
            )),
        }
    }
}

/// Rigid registration of the scan to the CAD: FPFH + RANSAC, then ICP /
/// GICP with a robust kernel (flash is an outlier for the rigid fit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigidParams {
    /// Run global registration (FPFH + RANSAC) before the local one; without
    /// it the local method starts from the centroids' alignment.
    pub global: bool,
    /// Local method: "icp", "plane" or "gicp".
    pub method: Cost,
    pub max_iterations: usize,
    /// Correspondence limit of the local registration, mm. It must exceed
    /// the deformation the tolerances allow (a tighter limit fits one end of
    /// a part that is 3 % long and drops the other).
    pub max_correspondence_mm: f64,
    /// A second local pass at this tighter limit, mm (0: none).
    pub fine_correspondence_mm: f64,
    /// Tukey kernel scale, mm (0: no kernel): residuals beyond it get no
    /// weight. Wide enough that the deformation a 3 % tolerance allows (2-3
    /// mm at the ends of a 150 mm part) keeps most of its weight: at 4 mm the
    /// GICP pose of generated covers was 0.02-0.6 mm worse than at 8 mm (seeds
    /// 41-44). Flash fin tops are removed by the normal check, tall fin tips
    /// by the correspondence limit.
    pub tukey_mm: f64,
    /// Share of correspondences kept (trimmed ICP), in (0, 1].
    pub trim_fraction: f64,
    /// Reject scan/CAD pairs whose normals differ by more than this, degrees
    /// (0: off).
    pub max_normal_angle_deg: f64,
    /// Voxel of the clouds global registration works on, mm.
    pub global_voxel_mm: f64,
    /// FPFH feature radius, mm.
    pub fpfh_radius_mm: f64,
    /// RANSAC inlier distance, mm.
    pub ransac_distance_mm: f64,
    pub ransac_max_iterations: usize,
    /// Scales at which global registration runs (multiplying the voxel,
    /// FPFH radius and RANSAC distance); local registration starts from the
    /// best candidates of every scale and keeps the best fit.
    pub global_scales: Vec<f64>,
    /// RANSAC runs per scale, each with its own seed (job seed + k): more
    /// candidates for the local stage on near-symmetric parts.
    pub ransac_restarts: usize,
    /// The operator's choice where the pose is ambiguous (the
    /// `localisation.pose_margin` remedies): `located` (the registration's
    /// own pose) or a rival's name as the report gives it ("turned 180°
    /// about z"); empty: the planner decides.
    pub choose_pose: String,
    /// The operator's alignment by point pairs, for a part nothing else
    /// localises: three or more points clicked on the CAD (part frame) and
    /// the same points on the scan (robot frame), in order. Given, the pose
    /// starts from their rigid fit and is refined by the local registration
    /// alone (no global search), and the pose is the operator's.
    pub point_pairs: Vec<PointPair>,
}

/// One pair of corresponding points: on the CAD (part frame, mm) and on the
/// scan (robot frame, mm).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointPair {
    pub cad: [f64; 3],
    pub scan: [f64; 3],
}

impl Default for RigidParams {
    fn default() -> Self {
        RigidParams {
            global: true,
            method: Cost::Gicp,
            max_iterations: 50,
            max_correspondence_mm: 6.0,
            fine_correspondence_mm: 0.0,
            tukey_mm: 8.0,
            trim_fraction: 1.0,
            max_normal_angle_deg: 45.0,
            global_voxel_mm: 3.0,
            fpfh_radius_mm: 15.0,
            ransac_distance_mm: 4.5,
            ransac_max_iterations: 100_000,
            global_scales: vec![1.0],
            ransac_restarts: 1,
            choose_pose: String::new(),
            point_pairs: Vec::new(),
        }
    }
}

impl RigidParams {
    /// Every length multiplied by `f` (the prep stage's scale factor: the
    /// scan is `f` times sparser than the parameters assume). A sparse scan
    /// (`f > 1`) also gets the fine pass when none is set (a gate of 1.5
    /// voxels after the coarse one): its coarse gate, grown by `f`, admits
    /// too many wrong correspondences to end on.
    pub fn scaled(&self, f: f64) -> RigidParams {
        let fine = if f > 1.0 && self.fine_correspondence_mm <= 0.0 {
            1.5 * f
        } else {
            self.fine_correspondence_mm * f
        };
        RigidParams {
            max_correspondence_mm: self.max_correspondence_mm * f,
            fine_correspondence_mm: fine,
            tukey_mm: self.tukey_mm * f,
            global_voxel_mm: self.global_voxel_mm * f,
            fpfh_radius_mm: self.fpfh_radius_mm * f,
            ransac_distance_mm: self.ransac_distance_mm * f,
            ..self.clone()
        }
    }
}

/// Burr segmentation (Zhou 2025 §2.1.2): `B = w1*f_dist + w2*f_normal > B_thr`
/// inside a band around the burr growth plane, where `f_dist = |p - q|` and
/// `f_normal = 1 - n_p·n_q` against the closest point `q` of the (deformed)
/// CAD. Normals are oriented (scan normals toward the sensor, CAD outward)
/// when every scan point's sensor position is known; otherwise
/// `f_normal = 1 - |n_p·n_q|`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentParams {
    /// Half-width of the band around the burr plane, mm.
    pub band_half_width_mm: f64,
    /// Weight of the distance feature, 1/mm.
    pub w1: f64,
    /// Weight of the normal feature.
    pub w2: f64,
    /// Threshold on `B`.
    pub b_thr: f64,
    /// Band points with no CAD point this close are left out (not burr), mm.
    pub max_correspondence_mm: f64,
    /// Rounds of segment -> deform: the first against the nominal CAD, each
    /// later one against the template TC-NICP deformed to the scan's
    /// non-burr points of the round before.
    pub rounds: usize,
    /// Neighbours for the scan normals in the band (full resolution).
    pub normal_k: usize,
}
impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            band_half_width_mm: 3.0,
            w1: 1.0,
            w2: 2.0,
            b_thr: 0.8,
            max_correspondence_mm: 15.0,
            rounds: 3,
            normal_k: 10,
        }
    }
}

/// Non-rigid registration of the CAD template to the scan's non-burr points
/// (Zhou 2025 eq. 3-6; Amberg et al. 2007's stiff-to-soft schedule): see
/// [`crate::planner::algorithms::nicp`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeformParams {
    /// Spacing of the template nodes sampled on the CAD, mm.
    pub template_spacing_mm: f64,
    /// Neighbours of each node in the smoothness graph.
    pub graph_k: usize,
    /// Data term weight `alpha`.
    pub alpha: f64,
    /// Stiffness `beta` (per graph edge) at the start and the end of the
    /// schedule, falling geometrically over `stiffness_steps`.
    pub beta_start: f64,
    pub beta_end: f64,
    pub stiffness_steps: usize,
    /// A stiffness step ends when the RMS node move of a round is below this, mm.
    pub epsilon_mm: f64,
    /// At most this many correspondence/solve rounds per stiffness step.
    pub max_iterations: usize,
    /// Share `mu` of point-to-point in the data norm `(1-mu) n nᵀ + mu I`
    /// (the rest is point-to-plane along the scan normal).
    pub point_to_point: f64,
    /// Correspondences farther than this are rejected, mm (it must exceed
    /// the largest deformation the tolerances allow).
    pub max_correspondence_mm: f64,
    /// Correspondences whose normals differ by more than this are rejected, degrees.
    pub max_normal_angle_deg: f64,
    /// Correspondences whose closest point lies more than this to the side
    /// of the node (along the surface) are rejected, mm: the node is beyond
    /// the edge of the scanned area (occluded or out of view), and a pull
    /// toward the data's rim would drag it along the surface.
    pub max_tangential_mm: f64,
    /// Nodes the displacement field `V(x)` interpolates (inverse distance
    /// weighting) and fits its gradient over.
    pub field_k: usize,
    /// TC-NICP and the hybrid: first place each view of a multi-view scan
    /// on the tolerance model (the nominal stretched within the
    /// dimensions' bands, one strain per dimension shared by every view),
    /// and deform to the views so placed: a view's stitching error is a
    /// rigid motion no admissible shape explains. See
    /// [`crate::planner::algorithms::views`].
    pub place_views: bool,
}
impl Default for DeformParams {
    fn default() -> Self {
        DeformParams {
            template_spacing_mm: 3.0,
            graph_k: 8,
            alpha: 1.0,
            beta_start: 20.0,
            beta_end: 0.5,
            stiffness_steps: 4,
            epsilon_mm: 0.005,
            max_iterations: 15,
            point_to_point: 0.1,
            max_correspondence_mm: 5.0,
            max_normal_angle_deg: 45.0,
            max_tangential_mm: 1.5,
            field_k: 8,
            place_views: true,
        }
    }
}

/// Tool path (Zhou 2025 §2.1.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PathParams {
    /// Spacing of the contact points along the contour, mm.
    pub spacing_mm: f64,
    /// Rotary file radius `r`, mm.
    pub tool_radius_mm: f64,
    /// Effective contact height `h` of the file, mm.
    pub contact_height_mm: f64,
    /// Shift of the contact band's centre from the parting plane, mm.
    pub axial_offset_mm: f64,
    /// Largest deviation the spline smoothing may introduce, mm.
    pub smoothing_max_dev_mm: f64,
    /// The contact contour is refined on the scanned wall (the wall seen
    /// above and below the flash, [`crate::planner::algorithms::wall`]):
    /// each point moves at most this along its normal, mm; 0: off. A
    /// residual of the adapted CAD, not a registration error: larger gaps
    /// are left for the checks to see.
    pub wall_refine_max_mm: f64,
    /// Smaller files the program may change to (`[[params.path.tools]]`):
    /// a span of the contour the first file cannot enter (a notch, a
    /// concave corner tighter than it) is cut by a separate pass of the
    /// listed tool that leaves the least there, after a tool change.
    /// Empty: one tool, the spans bridged and reported.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tools: Vec<SmallTool>,
}

/// A smaller rotary file for the spans the first cannot enter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SmallTool {
    /// Its `tooldata`'s name (a RAPID identifier, <= 32 characters).
    pub name: String,
    /// The file's radius and effective contact height, mm.
    pub radius_mm: f64,
    pub contact_height_mm: f64,
    /// Its TCP along the flange's z, mm (tilted as the first tool is).
    pub length_mm: f64,
    /// Its depth -> max-feed table, mm -> mm/s (empty: the first tool's);
    /// the safety factor and the clamp are the first tool's.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub table_mm_mm_s: Vec<[f64; 2]>,
}
impl Default for SmallTool {
    fn default() -> Self {
        SmallTool {
            name: "tFile2".into(),
            radius_mm: 1.5,
            contact_height_mm: 4.0,
            length_mm: 150.0,
            table_mm_mm_s: Vec::new(),
        }
    }
}

impl SmallTool {
    /// What is wrong with it, if anything, for a first tool of radius
    /// `first_radius_mm`.
    pub fn problem(&self, first_radius_mm: f64) -> Option<String> {
        let ok_id = !self.name.is_empty()
            && self.name.len() <= 32
            && self.name.starts_with(|c: char| c.is_ascii_alphabetic())
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok_id {
            return Some(format!(
                "name {:?} is not a RAPID identifier (a letter, then letters, digits or _, at most 32)",
                self.name
            ));
        }
        let fin = [self.radius_mm, self.contact_height_mm, self.length_mm];
        if !fin.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Some(
                "radius_mm, contact_height_mm and length_mm must be finite and > 0".into(),
            );
        }
        if self.radius_mm >= first_radius_mm {
            return Some(format!(
                "radius {} mm is not smaller than the first tool's {} mm",
                self.radius_mm, first_radius_mm
            ));
        }
        let t = &self.table_mm_mm_s;
        let rising = t.windows(2).all(|w| w[1][0] > w[0][0]);
        let finite = t.iter().flatten().all(|v| v.is_finite() && *v > 0.0);
        if !rising || !finite {
            return Some(
                "table_mm_mm_s needs positive depths in increasing order and positive feeds".into(),
            );
        }
        None
    }
}
impl Default for PathParams {
    fn default() -> Self {
        PathParams {
            spacing_mm: 1.0,
            tool_radius_mm: 3.0,
            contact_height_mm: 6.0,
            axial_offset_mm: 0.0,
            smoothing_max_dev_mm: 0.05,
            wall_refine_max_mm: 0.5,
            tools: Vec::new(),
        }
    }
}

/// Burr height by grid dilation layers (Zhou 2025 §2.1.4): see
/// [`crate::planner::stages::heights`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeightParams {
    /// Grid cell size `delta`, mm (the paper's 0.8); layer `k` is height `k*delta`.
    pub cell_mm: f64,
    /// Half-width of the morphological closing's square element, mm (fills
    /// the gaps between scan points; rounded to whole cells).
    pub closing_mm: f64,
    /// Gaussian smoothing sigma of the occupancy grid, cells.
    pub smooth_sigma_cells: f64,
    /// Largest burr height considered (the grid reaches this far out), mm.
    pub max_height_mm: f64,
}
impl Default for HeightParams {
    fn default() -> Self {
        HeightParams {
            cell_mm: 0.8,
            closing_mm: 1.0,
            smooth_sigma_cells: 1.0,
            max_height_mm: 20.0,
        }
    }
}

/// Feed rate from the measured depth -> max-feed table (Zhou 2025 Table 1):
/// see [`crate::planner::stages::feed`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeedParams {
    /// (burr depth mm, max feed mm/s), increasing depth; linear in between,
    /// held beyond the ends.
    pub table_mm_mm_s: Vec<[f64; 2]>,
    /// Safety factor `alpha` in (0, 1] applied to the table's feed.
    pub safety_factor: f64,
    /// The feed is clamped to [min, max], mm/s.
    pub min_feed_mm_s: f64,
    pub max_feed_mm_s: f64,
    /// Largest change of feed along the path: `|d(v²)/ds| <= 2 a`, mm/s².
    pub accel_mm_s2: f64,
    /// Feed of the conventional program compared with, mm/s; unset: the
    /// table's feed for the largest burr on the part, times `alpha`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub constant_feed_mm_s: Option<f64>,
}
impl Default for FeedParams {
    fn default() -> Self {
        FeedParams {
            table_mm_mm_s: vec![[2.0, 19.5], [4.0, 6.5], [6.0, 5.5], [8.0, 2.5], [10.0, 1.5]],
            safety_factor: 0.8,
            min_feed_mm_s: 0.5,
            max_feed_mm_s: 20.0,
            accel_mm_s2: 20.0,
            constant_feed_mm_s: None,
        }
    }
}

/// RAPID export and its gate: see [`crate::planner::stages::export`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExportParams {
    /// Module, tool and work object names (RAPID identifiers, <= 32 chars).
    pub module_name: String,
    pub tool_name: String,
    pub work_object: String,
    /// Tool centre point along the flange's z axis, mm, and the tool's
    /// mass (kg) with its centre of gravity halfway along.
    pub tool_length_mm: f64,
    pub tool_mass_kg: f64,
    /// The tool's axis tilted from the flange's z about the flange's y by
    /// this, degrees (an angled spindle; 0: the file along the flange's z).
    /// The TCP lies `tool_length_mm` along the tilted axis.
    pub tool_tilt_deg: f64,
    /// The tool may turn about its own axis by up to this either way,
    /// degrees, continuously along the program, where that keeps one arm
    /// configuration with wider margins (0: never). The roll goes into the
    /// program's orientations.
    pub tool_roll_deg: f64,
    /// Approach and retract points this far above the first and last
    /// points along the tool axis, mm, reached at this speed, mm/s.
    pub approach_mm: f64,
    pub approach_speed_mm_s: f64,
    /// Zone of the path moves (`fine` or `z0`, `z1`, ...).
    pub zone: String,
    /// Spindle digital output (empty: none), set before the path with a
    /// wait for the spindle to ramp up, s.
    pub spindle_signal: String,
    pub spindle_ramp_s: f64,
    /// Compliance pressure analog output (empty: none) and its value.
    pub pressure_signal: String,
    pub pressure_value: f64,
    /// The change to a smaller tool's pass (`params.path.tools`) and back:
    /// a digital output set to ask for it (empty: the program writes on
    /// the FlexPendant and stops until the operator presses Start), and
    /// the digital input it then waits for (empty: none).
    pub tool_change_signal: String,
    pub tool_change_done_signal: String,
    /// Gate: largest TCP step between neighbouring targets, mm.
    pub max_step_mm: f64,
    /// Gate: check every contact point against the admissible set of its
    /// nominal point, with this slack, mm.
    pub check_admissible: bool,
    pub admissible_slack_mm: f64,
    /// At most this many moves per routine and lines per module (larger
    /// paths are split across routines and modules).
    pub moves_per_routine: usize,
    pub max_module_lines: usize,
    /// The lead-in starts this far outside the fin's tip at the path's
    /// start (and the lead-out ends there), in the burr plane, mm.
    pub lead_clear_mm: f64,
    /// The safe point the program moves to (joint move) before the
    /// approach and after the retract: this far above the approach
    /// point along the tool axis, mm.
    pub safe_height_mm: f64,
    /// Speed of the joint moves (home, safe point), mm/s.
    pub travel_speed_mm_s: f64,
    /// `SingArea \Wrist` (the controller may turn the tool slightly to
    /// pass near a wrist singularity) rather than `SingArea \Off`.
    pub sing_area_wrist: bool,
    /// `AccSet acc, ramp`: acceleration and its ramp, % of the arm's.
    pub acc_pct: f64,
    pub acc_ramp_pct: f64,
}
impl Default for ExportParams {
    fn default() -> Self {
        ExportParams {
            module_name: "Deburr".into(),
            tool_name: "tFile".into(),
            work_object: "wobjPart".into(),
            tool_length_mm: 150.0,
            tool_mass_kg: 1.0,
            tool_tilt_deg: 0.0,
            tool_roll_deg: 180.0,
            approach_mm: 20.0,
            approach_speed_mm_s: 50.0,
            zone: "z0".into(),
            spindle_signal: String::new(),
            spindle_ramp_s: 2.0,
            pressure_signal: String::new(),
            pressure_value: 0.0,
            tool_change_signal: String::new(),
            tool_change_done_signal: String::new(),
            max_step_mm: 5.0,
            check_admissible: true,
            admissible_slack_mm: 0.05,
            moves_per_routine: 400,
            max_module_lines: 5000,
            lead_clear_mm: 5.0,
            safe_height_mm: 100.0,
            travel_speed_mm_s: 250.0,
            sing_area_wrist: true,
            acc_pct: 50.0,
            acc_ramp_pct: 50.0,
        }
    }
}

/// Parameters of the variant method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VariantParams {
    /// Dimensions to vary, by name; empty: those whose tolerance band moves
    /// the contact contour by more than `influence_threshold_mm`.
    pub dimensions: Vec<String>,
    /// See `dimensions`, mm.
    pub influence_threshold_mm: f64,
    /// The most variants a run may make (the grid of all level combinations).
    pub max_variants: usize,
    /// Spacing of the reference cloud sampled on each variant, mm (the
    /// prepared scan's voxel).
    pub reference_spacing_mm: f64,
    /// GICP of each variant to the scan, on at most this many of the scan
    /// points (evenly strided; the score uses all of them).
    pub match_points: usize,
    pub max_iterations: usize,
    pub max_correspondence_mm: f64,
    /// Distances are truncated here in the score, mm.
    pub score_truncation_mm: f64,
    /// Share of scan points within this distance is reported, mm.
    pub within_mm: f64,
}

impl Default for VariantParams {
    fn default() -> Self {
        VariantParams {
            dimensions: Vec::new(),
            influence_threshold_mm: 0.2,
            max_variants: 125,
            reference_spacing_mm: 1.0,
            match_points: 8000,
            max_iterations: 30,
            max_correspondence_mm: 3.0,
            score_truncation_mm: 1.0,
            within_mm: 0.3,
        }
    }
}

/// Thresholds of the plan checks the export gate applies before anything
/// is written (`[params.checks]`). Each check's value, threshold and
/// verdict go to report.json, the CLI summary and the app; a failed check
/// refuses the plan (`deburr plan --force` writes it anyway, the failures
/// as comments at the program's top).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CheckParams {
    /// Localisation: the final registration's fitness (share of prepared
    /// scan points with a CAD correspondence) at least this.
    pub min_fitness: f64,
    /// ... its inlier RMSE at most this and the scan's measured scatter in
    /// quadrature, mm (the scatter is in every right fit's residual).
    pub max_inlier_rmse_mm: f64,
    /// ... and it converged (false: a registration that stopped at its
    /// iteration limit is a warning, the other checks judge the pose).
    pub require_converged: bool,
    /// Localisation: share of the CAD's scan-facing surface (template
    /// nodes whose normal faces a sensor and that the part does not hide
    /// from it, or that face robot +Z without sensors) with a scan point
    /// within what the tolerances allow there plus `coverage_slack_mm` plus
    /// the scan's resolution (half its grid diagonal and twice its
    /// scatter), at least this.
    pub min_coverage: f64,
    pub coverage_slack_mm: f64,
    /// Localisation against the poses it could be confused with (the CAD
    /// turned over, or turned 90°, 120°, 180°, 240° or 270° about any of its
    /// principal axes, each registered locally; turns that leave the CAD on
    /// itself, symmetries that plan the same, are not counted). A scan point
    /// is explained by a pose when a CAD point lies within 3 voxels (at
    /// least 1.5 mm) with its normal within 30°. Of the points the pose and
    /// its strongest rival dispute (one explains, the other not), the pose
    /// explains at least `min_pose_share`, and at least `min_pose_margin`
    /// of all the points (on a subsample of up to 20,000) more than the
    /// rival.
    pub min_pose_share: f64,
    pub min_pose_margin: f64,
    /// Localisation: along a motion the scan does not fix (the seen CAD
    /// surface's point-to-plane information under 1 % of the strongest
    /// direction's), the contact contour moves across its walls at most
    /// this over the part's size (bounding-box diagonal), mm. A path that
    /// does not depend on the motion (a cylinder's wall under a turn about
    /// its axis) passes.
    pub max_unfixed_path_mm: f64,
    /// Burr plane: RMS of the picks about their plane at most this, mm.
    pub max_pick_rms_mm: f64,
    /// Burr plane: share of the band's points labelled burr at least this
    /// (a plane off the parting line cuts no flash).
    pub min_burr_share: f64,
    /// Burr plane: of the flash near the plane (the burr points within
    /// 2 mm of it, but for those in or beside a hole's loop), at least this
    /// share lies outside the contact contour or within 2 mm inside it: the
    /// flash grows out from the outline the path follows.
    pub min_flash_outside: f64,
    /// Burr plane: the contact contour is closed and its length within this
    /// share of the nominal CAD's section by the same plane.
    pub max_section_length_change: f64,
    /// Path: every contact point within what the tolerances allow at its
    /// nominal point plus this of the nominal section (and the section
    /// within as much of the contour: no chord across the part), mm.
    pub section_slack_mm: f64,
    /// Path: every contact point within this, across the tool axis, of a
    /// non-burr scan point within 8 mm of it along the axis (the part's
    /// wall above or below the flash), mm. A sparse scan (1.5-2 mm) may not
    /// show the wall there: it is refused, or this raised knowingly.
    pub max_contact_to_scan_mm: f64,
    /// Path: the scanned wall beside the flash, against the file's side at
    /// each followed target (the wall's median offset above and below,
    /// median-filtered along the contour, as the path's refinement measures
    /// it). It lies nowhere more than `max_wall_gap_mm` farther out (the
    /// file would cut into the part), and more than that gap from at most
    /// `max_off_wall_share` of the targets that see it. The gap is compared
    /// less the measurement's uncertainty, twice the scan's measured
    /// scatter (ISO 14253-1's rule for showing conformance). The defaults
    /// are the evaluation's own standard: a plan is wrong where its tool
    /// enters the real part by more than 0.5 mm, or comes within 0.5 mm of
    /// less than 90 % of the true contour it can reach.
    pub max_wall_gap_mm: f64,
    pub max_off_wall_share: f64,
    /// Tool: the file's body (radius, `tool_length_mm`) at any target or on
    /// the approach and retract enters the adapted CAD at most this, mm.
    pub max_tool_into_cad_mm: f64,
    /// Tool: ... enters the scanned part at most this, mm, measured at each
    /// target's fifth-deepest non-burr point (stray points and a fringe of
    /// unlabelled flash are not the part), and compared less the scan's
    /// uncertainty (twice its measured scatter), as the wall checks are.
    /// The default is the evaluation's own standard: a plan whose tool
    /// enters the real part by more than 0.5 mm is wrong.
    pub max_tool_into_scan_mm: f64,
    /// Deformation (TC-NICP): share of template nodes at their tolerance
    /// bound at most this.
    pub max_share_at_bound: f64,
    /// Absolute limits: the fastest feed, mm/s; the tool length, the
    /// approach distance and the path's farthest point from the robot
    /// base, mm.
    pub max_feed_mm_s: f64,
    pub max_tool_length_mm: f64,
    pub max_approach_mm: f64,
    pub max_workobject_distance_mm: f64,
}

impl Default for CheckParams {
    fn default() -> Self {
        CheckParams {
            min_fitness: 0.6,
            max_inlier_rmse_mm: 1.5,
            require_converged: false,
            min_coverage: 0.6,
            coverage_slack_mm: 2.0,
            min_pose_share: 0.75,
            min_pose_margin: 0.005,
            max_unfixed_path_mm: 0.5,
            max_pick_rms_mm: 1.0,
            min_burr_share: 0.05,
            min_flash_outside: 0.5,
            max_section_length_change: 0.1,
            section_slack_mm: 1.0,
            max_contact_to_scan_mm: 2.0,
            max_wall_gap_mm: 0.5,
            max_off_wall_share: 0.1,
            max_tool_into_cad_mm: 0.05,
            max_tool_into_scan_mm: 0.5,
            max_share_at_bound: 0.1,
            max_feed_mm_s: 100.0,
            max_tool_length_mm: 500.0,
            max_approach_mm: 200.0,
            max_workobject_distance_mm: 3000.0,
        }
    }
}

impl CheckParams {
    /// Every threshold finite and in range.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let shares = [
            ("min_fitness", self.min_fitness),
            ("min_coverage", self.min_coverage),
            ("min_pose_share", self.min_pose_share),
            ("min_pose_margin", self.min_pose_margin),
            ("min_burr_share", self.min_burr_share),
            ("min_flash_outside", self.min_flash_outside),
            ("max_section_length_change", self.max_section_length_change),
            ("max_share_at_bound", self.max_share_at_bound),
            ("max_off_wall_share", self.max_off_wall_share),
        ];
        for (n, v) in shares {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(format!("checks: {n} must be in [0, 1] (is {v})"));
            }
        }
        let mm = [
            ("max_inlier_rmse_mm", self.max_inlier_rmse_mm),
            ("coverage_slack_mm", self.coverage_slack_mm),
            ("max_unfixed_path_mm", self.max_unfixed_path_mm),
            ("max_pick_rms_mm", self.max_pick_rms_mm),
            ("section_slack_mm", self.section_slack_mm),
            ("max_contact_to_scan_mm", self.max_contact_to_scan_mm),
            ("max_wall_gap_mm", self.max_wall_gap_mm),
            ("max_tool_into_cad_mm", self.max_tool_into_cad_mm),
            ("max_tool_into_scan_mm", self.max_tool_into_scan_mm),
            ("max_feed_mm_s", self.max_feed_mm_s),
            ("max_tool_length_mm", self.max_tool_length_mm),
            ("max_approach_mm", self.max_approach_mm),
            (
                "max_workobject_distance_mm",
                self.max_workobject_distance_mm,
            ),
        ];
        for (n, v) in mm {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("checks: {n} must be a finite value >= 0 (is {v})"));
            }
        }
        Ok(())
    }
}

/// All stages' parameters, as the job file's `[params.*]` tables hold them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    pub prep: PrepParams,
    pub rigid: RigidParams,
    pub segment: SegmentParams,
    pub deform: DeformParams,
    pub variants: VariantParams,
    pub path: PathParams,
    pub heights: HeightParams,
    pub feed: FeedParams,
    pub export: ExportParams,
    pub checks: CheckParams,
}
