//! Forward and analytic inverse kinematics of an ortho-parallel arm with a
//! spherical wrist (Brandstötter, Angerer, Hofbaur 2014, "the OPW
//! solution"): the four arm solutions (shoulder front / back, elbow up /
//! down) from the wrist centre, each with its two wrist solutions (A5
//! positive / negative), eight in all. Joint angles in radians as the
//! controller counts them (the arm's `offsets_deg` turn them into the OPW
//! frame); poses of the flange in the robot's base frame, mm.
//!
//! Forward kinematics in the OPW frame (`q`): the wrist centre is
//! `C = Rz(q1) · (a1 + c2 sin q2 + k sin(q2 + q3 + ψ), b, c2 cos q2 +
//! k cos(q2 + q3 + ψ)) + (0, 0, c1)` with `k = √(a2² + c3²)`, `ψ =
//! atan2(a2, c3)`; the flange's orientation `R = Rz(q1) Ry(q2 + q3) Rz(q4)
//! Ry(q5) Rz(q6)`, its origin `C + c4 R e_z`.

use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::model::robot::ArmData;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};

/// Six joint angles, radians (controller convention).
pub type Joints = [f64; 6];

fn opw(arm: &ArmData, j: &Joints) -> Joints {
    let mut q = [0.0; 6];
    for i in 0..6 {
        q[i] = j[i] + arm.offsets_deg[i].to_radians();
    }
    q
}

fn controller(arm: &ArmData, q: &Joints) -> Joints {
    let mut j = [0.0; 6];
    for i in 0..6 {
        j[i] = wrap(q[i] - arm.offsets_deg[i].to_radians());
    }
    j
}

/// An angle in (-π, π].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a.rem_euclid(t);
    if w > std::f64::consts::PI {
        w - t
    } else {
        w
    }
}

fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// The wrist centre and the orientation of the arm's first three joints
/// (OPW frame angles).
fn arm_frame(arm: &ArmData, q: &Joints) -> (Point3, Matrix3<f64>) {
    let k = arm.a2.hypot(arm.c3);
    let psi = arm.a2.atan2(arm.c3);
    let x1 = arm.a1 + arm.c2 * q[1].sin() + k * (q[1] + q[2] + psi).sin();
    let z1 = arm.c2 * q[1].cos() + k * (q[1] + q[2] + psi).cos();
    let (s1, c1) = q[0].sin_cos();
    let c = Point3::new(x1 * c1 - arm.b * s1, x1 * s1 + arm.b * c1, z1 + arm.c1);
    (c, rz(q[0]) * ry(q[1] + q[2]))
}

/// The flange's pose in the base frame for joints `j` (controller
/// convention, radians).
pub fn forward(arm: &ArmData, j: &Joints) -> Iso3 {
    let q = opw(arm, j);
    let (c, r0c) = arm_frame(arm, &q);
    let r = r0c * rz(q[3]) * ry(q[4]) * rz(q[5]);
    let p = c + r * Vec3::z() * arm.c4;
    Iso3::from_parts(
        Translation3::from(p.coords),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

/// The arm's joint points for joints `j`, base frame (the viewer draws
/// the links between them): the base, axis 1 at the shoulder's height,
/// axis 2 (the shoulder), axis 3 (the elbow), the forearm's offset, the
/// wrist centre and the flange.
pub fn link_points(arm: &ArmData, j: &Joints) -> [Point3; 7] {
    let q = opw(arm, j);
    let r1 = rz(q[0]);
    let up = Point3::new(0.0, 0.0, arm.c1);
    let shoulder = up + r1 * Vec3::new(arm.a1, arm.b, 0.0);
    let elbow = shoulder + r1 * Vec3::new(arm.c2 * q[1].sin(), 0.0, arm.c2 * q[1].cos());
    let (c, r0c) = arm_frame(arm, &q);
    let offset = elbow + r0c * Vec3::new(arm.a2, 0.0, 0.0);
    let r = r0c * rz(q[3]) * ry(q[4]) * rz(q[5]);
    let flange = c + r * Vec3::z() * arm.c4;
    [Point3::origin(), up, shoulder, elbow, offset, c, flange]
}

/// The wrist centre of joints `j` (for the singularity distances).
pub fn wrist_centre(arm: &ArmData, j: &Joints) -> Point3 {
    arm_frame(arm, &opw(arm, j)).0
}

/// Every solution of the flange pose `t` (up to 8; none where it is out of
/// reach), controller convention, each angle in (-π, π]. Exact ties (a
/// wrist or shoulder singularity) give repeated or arbitrary-split angles.
pub fn inverse(arm: &ArmData, t: &Iso3) -> Vec<Joints> {
    inverse_branches(arm, t).into_iter().flatten().collect()
}

/// The eight solutions of `t` by branch, each in its fixed slot (`None`
/// where that branch cannot reach the pose): slot `2·a + w` with `a` 0
/// shoulder front / elbow up, 1 front / down, 2 back / up, 3 back / down,
/// and `w` 0 or 1 the two wrist solutions (A5 of one sign, then the
/// other). A branch followed along a path stays the same configuration
/// until it meets a singularity.
pub fn inverse_branches(arm: &ArmData, t: &Iso3) -> [Option<Joints>; 8] {
    let mut out = [None; 8];
    let r = t.rotation.to_rotation_matrix().into_inner();
    let u = Point3::from(t.translation.vector);
    let c = u - r * Vec3::z() * arm.c4;
    let (a1, a2, b, c1, c2, c3) = (arm.a1, arm.a2, arm.b, arm.c1, arm.c2, arm.c3);
    let rho2 = c.x * c.x + c.y * c.y - b * b;
    if rho2 < 0.0 || !rho2.is_finite() {
        return out;
    }
    let nx1 = rho2.sqrt() - a1;
    let dz = c.z - c1;
    let s1_2 = nx1 * nx1 + dz * dz;
    let s2_2 = (nx1 + 2.0 * a1).powi(2) + dz * dz;
    let k2 = a2 * a2 + c3 * c3;
    let k = k2.sqrt();
    let (s1, s2) = (s1_2.sqrt(), s2_2.sqrt());
    let psi = a2.atan2(c3);
    let base = c.y.atan2(c.x);
    let off = b.atan2(nx1 + a1);
    let th1 = [base - off, base + off - std::f64::consts::PI];
    // Shoulder front (s1) and back (s2), each elbow up / down.
    for (side, (front, s, s_2)) in [(true, s1, s1_2), (false, s2, s2_2)]
        .into_iter()
        .enumerate()
    {
        if s < 1e-12 {
            continue;
        }
        let cos2 = (s_2 + c2 * c2 - k2) / (2.0 * s * c2);
        let cos3 = (s_2 - c2 * c2 - k2) / (2.0 * c2 * k);
        if cos2.abs() > 1.0 + 1e-12 || cos3.abs() > 1.0 + 1e-12 {
            continue;
        }
        let (g2, g3) = (cos2.clamp(-1.0, 1.0).acos(), cos3.clamp(-1.0, 1.0).acos());
        let (t1, phi) = if front {
            (th1[0], nx1.atan2(dz))
        } else {
            (th1[1], -(nx1 + 2.0 * a1).atan2(dz))
        };
        let elbows = [[t1, phi - g2, g3 - psi], [t1, phi + g2, -g3 - psi]];
        for (e, [q1, q2, q3]) in elbows.into_iter().enumerate() {
            let (q2, q3) = refine_arm(arm, q1, q2, q3, &c);
            let r0c = rz(q1) * ry(q2 + q3);
            let w = r0c.transpose() * r;
            // w = Rz(q4) Ry(q5) Rz(q6).
            let s5 = w[(0, 2)].hypot(w[(1, 2)]);
            let q5 = s5.atan2(w[(2, 2)]);
            let (q4, q6) = if s5 > 1e-12 {
                (w[(1, 2)].atan2(w[(0, 2)]), w[(2, 1)].atan2(-w[(2, 0)]))
            } else {
                // Wrist singular: only q4 + q6 (or q4 - q6) is fixed; split it all to q4.
                let sum = w[(1, 0)].atan2(w[(0, 0)]);
                (if w[(2, 2)] > 0.0 { sum } else { -sum }, 0.0)
            };
            let pi = std::f64::consts::PI;
            let slot = 2 * (2 * side + e);
            out[slot] = Some(controller(arm, &[q1, q2, q3, q4, q5, q6]));
            out[slot + 1] = Some(controller(arm, &[q1, q2, q3, q4 + pi, -q5, q6 + pi]));
        }
    }
    out
}

/// The quadrant of an angle as ABB's `confdata` counts it: 0 for [0°,
/// 90°), 1 for [90°, 180°), -1 for [-90°, 0°), and so on.
pub fn quadrant(a_rad: f64) -> i32 {
    // A hair of tolerance so 90° computed as 89.99999999999 stays in 0.
    ((a_rad.to_degrees() + 1e-9) / 90.0).floor() as i32
}

/// The `confdata` of joints `j` (controller convention, radians), as
/// ABB's RAPID reference defines it for a serial six-axis arm (the
/// technical reference manual "RAPID Instructions, Functions and Data
/// types", data type `confdata`; its table restated in CEAD-group's
/// `py-opw-kinematics`, `AXIS_CONFIGURATION.md`): `cf1`, `cf4`, `cf6` the
/// quadrants of axes 1, 4 and 6; `cfx` 0..7 = 4 · (wrist centre behind
/// axis 1) + 2 · (wrist centre behind the lower arm) + (axis 5 negative).
/// "In front of axis 1": the wrist centre on the side the arm points to
/// at A1 (in the arm's plane); "in front of the lower arm": on the
/// forward side of the line through axes 2 and 3 (both in front at the
/// zero position).
pub fn robconf(arm: &ArmData, j: &Joints) -> [i32; 4] {
    let q = opw(arm, j);
    let (c, _) = arm_frame(arm, &q);
    let (s1, c1) = q[0].sin_cos();
    // The wrist centre in the arm's plane: x forward along A1, z up from
    // the shoulder height.
    let x = c.x * c1 + c.y * s1;
    let z = c.z - arm.c1;
    let behind_axis1 = x < 0.0;
    // The lower arm from axis 2 (a1, 0) along (sin q2, cos q2).
    let (s2, c2) = q[1].sin_cos();
    let side = c2 * (x - arm.a1) - s2 * z;
    let behind_lower = side < 0.0;
    let a5_negative = j[4] < 0.0;
    let cfx = 4 * behind_axis1 as i32 + 2 * behind_lower as i32 + a5_negative as i32;
    [quadrant(j[0]), quadrant(j[3]), quadrant(j[5]), cfx]
}

/// Two damped Gauss-Newton steps of A2 and A3 onto the wrist centre `c` (in
/// the arm's plane at A1 = `q1`): near a stretched or folded elbow the
/// closed form's `acos` loses digits (4e-9 mm off on one pose of 10,000),
/// the steps bring it back to the rounding of the data.
fn refine_arm(arm: &ArmData, q1: f64, mut q2: f64, mut q3: f64, c: &Point3) -> (f64, f64) {
    let k = arm.a2.hypot(arm.c3);
    let psi = arm.a2.atan2(arm.c3);
    let (s1, c1) = q1.sin_cos();
    // The target in the arm's plane.
    let tx = c.x * c1 + c.y * s1;
    let tz = c.z - arm.c1;
    for _ in 0..2 {
        let a = q2 + q3 + psi;
        let rx = arm.a1 + arm.c2 * q2.sin() + k * a.sin() - tx;
        let rz = arm.c2 * q2.cos() + k * a.cos() - tz;
        let j = nalgebra::Matrix2::new(
            arm.c2 * q2.cos() + k * a.cos(),
            k * a.cos(),
            -arm.c2 * q2.sin() - k * a.sin(),
            -k * a.sin(),
        );
        let jt = j.transpose();
        let m = jt * j + nalgebra::Matrix2::identity() * 1e-9;
        let Some(inv) = m.try_inverse() else {
            break;
        };
        let d = inv * jt * nalgebra::Vector2::new(rx, rz);
        q2 -= d.x;
        q3 -= d.y;
    }
    (q2, q3)
}

/// How far a configuration is from each singularity: the wrist (|A5|,
/// degrees), the elbow (the angle between the upper arm and the line to
/// the wrist centre from straight, degrees) and the shoulder (the wrist
/// centre's distance from axis 1, mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularityDistances {
    pub wrist_deg: f64,
    pub elbow_deg: f64,
    pub shoulder_mm: f64,
}

pub fn singularity_distances(arm: &ArmData, j: &Joints) -> SingularityDistances {
    let q = opw(arm, j);
    let psi = arm.a2.atan2(arm.c3);
    // The elbow is stretched (or folded) where q3 + ψ is 0 (or π).
    let e = wrap(q[2] + psi);
    let elbow = e.abs().min(std::f64::consts::PI - e.abs());
    let c = arm_frame(arm, &q).0;
    SingularityDistances {
        wrist_deg: wrap(q[4]).abs().to_degrees(),
        elbow_deg: elbow.to_degrees(),
        shoulder_mm: c.x.hypot(c.y),
    }
}

/// The joints within the arm's limits (degrees, inclusive).
pub fn within_limits(arm: &ArmData, j: &Joints) -> bool {
    j.iter()
        .zip(&arm.limits_deg)
        .all(|(a, (lo, hi))| (lo - 1e-9..=hi + 1e-9).contains(&a.to_degrees()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::core::rng::Rng;
    use crate::planner::model::robot::RobotModel;

    fn close(a: &Iso3, b: &Iso3, tol: f64) -> bool {
        (a.translation.vector - b.translation.vector).norm() < tol
            && (a.rotation.to_rotation_matrix().into_inner()
                - b.rotation.to_rotation_matrix().into_inner())
            .abs()
            .max()
                < tol
    }

    /// Random joints within the limits (A4 and A6 within ±180°, as IK
    /// returns them).
    fn random_joints(arm: &ArmData, rng: &mut Rng) -> Joints {
        let mut j = [0.0; 6];
        for (i, (lo, hi)) in arm.limits_deg.iter().enumerate() {
            let (lo, hi) = (lo.max(-179.0), hi.min(179.0));
            j[i] = rng.range(lo, hi).to_radians();
        }
        j
    }

    #[test]
    fn the_flange_at_zero_is_where_the_drawings_put_it() {
        // IRB 2600-12/1.65 at all zeros: wrist centre at x = a1 + c3 = 945,
        // z = c1 + c2 - a2 = 1260; the flange c4 = 85 further along x, its
        // z axis along the base's x.
        let arm = RobotModel::Irb2600_12_165.data();
        let t = forward(&arm, &[0.0; 6]);
        let p = t.translation.vector;
        assert!((p - Vec3::new(1030.0, 0.0, 1260.0)).norm() < 1e-9, "{p}");
        assert!((t.rotation * Vec3::z() - Vec3::x()).norm() < 1e-12);
        let c = wrist_centre(&arm, &[0.0; 6]);
        assert!((c - Point3::new(945.0, 0.0, 1260.0)).norm() < 1e-9);
        // IRB 4600-60/2.05: 175 + 960 + 135 = 1270 mm out, 495 + 900 + 175 up.
        let arm = RobotModel::Irb4600_60_205.data();
        let p = forward(&arm, &[0.0; 6]).translation.vector;
        assert!((p - Vec3::new(1270.0, 0.0, 1570.0)).norm() < 1e-9, "{p}");
        // A positive A2 leans the arm forward, a positive A3 lowers the forearm.
        let up = forward(&arm, &[0.0, 0.0, 10f64.to_radians(), 0.0, 0.0, 0.0]);
        assert!(up.translation.vector.z < 1570.0);
        let fwd = forward(&arm, &[0.0, 10f64.to_radians(), 0.0, 0.0, 0.0, 0.0]);
        assert!(fwd.translation.vector.x > 1270.0);
    }

    #[test]
    fn fk_of_every_ik_solution_is_the_pose_on_10000_random_poses_of_each_arm() {
        for model in RobotModel::ALL {
            let arm = model.data();
            let mut rng = Rng::new(24);
            let mut total = 0usize;
            let mut found = 0usize;
            for _ in 0..10_000 {
                let j = random_joints(&arm, &mut rng);
                let t = forward(&arm, &j);
                let sols = inverse(&arm, &t);
                assert!(
                    !sols.is_empty(),
                    "{}: no solution of a reachable pose",
                    arm.name
                );
                for s in &sols {
                    let back = forward(&arm, s);
                    assert!(
                        close(&back, &t, 1e-9),
                        "{}: FK(IK) off for {j:?} -> {s:?}: {} mm",
                        arm.name,
                        (back.translation.vector - t.translation.vector).norm()
                    );
                }
                total += sols.len();
                // The joints the pose came from are among the solutions.
                let d = |s: &Joints| {
                    s.iter()
                        .zip(&j)
                        .map(|(a, b)| wrap(a - b).abs())
                        .fold(0.0, f64::max)
                };
                if sols.iter().any(|s| d(s) < 1e-7) {
                    found += 1;
                }
            }
            assert_eq!(found, 10_000, "{}: IK returns the joints", arm.name);
            // Eight solutions for most poses (fewer where an arm branch is out of reach).
            assert!(total >= 10_000 * 4, "{}: {total}", arm.name);
        }
    }

    #[test]
    fn ik_of_known_joints_and_the_singularity_distances() {
        let arm = RobotModel::Irb2600_12_165.data();
        let j: Joints = [20.0, -10.0, 30.0, 45.0, -60.0, 90.0].map(|d: f64| d.to_radians());
        let sols = inverse(&arm, &forward(&arm, &j));
        assert_eq!(sols.len(), 8);
        assert!(sols
            .iter()
            .any(|s| s.iter().zip(&j).all(|(a, b)| wrap(a - b).abs() < 1e-9)));
        let d = singularity_distances(&arm, &j);
        assert!((d.wrist_deg - 60.0).abs() < 1e-9);
        // At zero the wrist centre is 945 mm from axis 1; A5 = 0 is singular.
        let z = singularity_distances(&arm, &[0.0; 6]);
        assert!((z.shoulder_mm - 945.0).abs() < 1e-9 && z.wrist_deg.abs() < 1e-12);
        assert!(within_limits(&arm, &j));
        assert!(!within_limits(
            &arm,
            &[0.0, 0.0, 80f64.to_radians(), 0.0, 0.0, 0.0]
        ));
        // Out of reach: no solution.
        let far = Iso3::translation(3000.0, 0.0, 500.0);
        assert!(inverse(&arm, &far).is_empty());
    }

    #[test]
    fn the_links_join_up_to_the_flange() {
        let arm = RobotModel::Irb4600_60_205.data();
        let j: Joints = [30.0, 20.0, -40.0, 60.0, 45.0, -30.0].map(|d: f64| d.to_radians());
        let p = link_points(&arm, &j);
        assert!((p[5] - wrist_centre(&arm, &j)).norm() < 1e-9);
        assert!((p[6].coords - forward(&arm, &j).translation.vector).norm() < 1e-9);
        // The link lengths are the arm's.
        assert!(((p[3] - p[2]).norm() - arm.c2).abs() < 1e-9);
        assert!(((p[4] - p[3]).norm() - arm.a2.abs()).abs() < 1e-9);
        assert!(((p[5] - p[4]).norm() - arm.c3).abs() < 1e-9);
    }

    #[test]
    fn robconf_of_hand_computed_cases() {
        // RAPID's confdata (ABB, "RAPID Instructions, Functions and Data
        // types", confdata; the table as restated in CEAD-group's
        // py-opw-kinematics AXIS_CONFIGURATION.md): cf1, cf4, cf6 the
        // quadrants floor(angle / 90°) of axes 1, 4, 6; cfx = 4·(wrist
        // centre behind axis 1) + 2·(behind the lower arm) + (A5 < 0).
        let arm = RobotModel::Irb2600_12_165.data();
        let deg = |j: [f64; 6]| j.map(f64::to_radians);
        // The calibration position: all in front, A5 = 0 counts positive.
        assert_eq!(robconf(&arm, &[0.0; 6]), [0, 0, 0, 0]);
        // A1 100° is quadrant 1, A4 190° quadrant 2, A6 -200° quadrant -3;
        // arm as at zero (wrist centre 945 mm ahead), A5 negative: cfx 1.
        assert_eq!(
            robconf(&arm, &deg([100.0, 0.0, 0.0, 190.0, -30.0, -200.0])),
            [1, 2, -3, 1]
        );
        // A3 -150°: the forearm turned up and back over the shoulder. In the
        // OPW frame q3 = -60°, the wrist centre at x = 150 + 803·sin(-60° -
        // 8.23°) = -596 mm: behind axis 1, and behind the (upright) lower
        // arm at x = 150 mm. A1 -45° is quadrant -1. cfx = 4 + 2 = 6.
        assert_eq!(
            robconf(&arm, &deg([-45.0, 0.0, -150.0, 0.0, 30.0, 0.0])),
            [-1, 0, 0, 6]
        );
        // A2 60° (leaning forward), A3 -150°: the wrist centre at x = 150 +
        // 700·sin 60° + 803·sin(-8.23°) = 641 mm (in front of axis 1),
        // z = 700·cos 60° + 803·cos(-8.23°) = 1145 mm above the shoulder;
        // across the lower arm's line (sin 60°, cos 60°) from (150, 0):
        // 0.5·491 - 0.866·1145 < 0, behind it. cfx 2; with A5 < 0, 3.
        assert_eq!(
            robconf(&arm, &deg([0.0, 60.0, -150.0, 0.0, 30.0, 0.0])),
            [0, 0, 0, 2]
        );
        assert_eq!(
            robconf(&arm, &deg([0.0, 60.0, -150.0, -10.0, -30.0, 95.0])),
            [0, -1, 1, 3]
        );
        // The eight solutions of a pose are the eight configurations, each
        // in its slot: cfx = slot with shoulder back = 4, elbow bit 2.
        let t = forward(&arm, &deg([20.0, -10.0, 30.0, 45.0, -60.0, 90.0]));
        let b = inverse_branches(&arm, &t);
        let cfx: Vec<i32> = b.iter().map(|j| robconf(&arm, &j.unwrap())[3]).collect();
        let mut sorted = cfx.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..8).collect::<Vec<i32>>(), "{cfx:?}");
    }
}
