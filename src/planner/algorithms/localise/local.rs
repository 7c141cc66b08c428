//! The local registration's schedule (a coarse pass and a tighter one) and
//! the best fit over several starts.

use crate::planner::algorithms::registration::{
    align, better_score, Kernel, LocalParams, RegistrationResult, Source, Target,
};
use crate::planner::core::error::Result;
use crate::planner::core::progress::Progress;
use crate::planner::geometry::math::Iso3;
use crate::planner::model::params::RigidParams;

/// Local registration through a schedule of passes (each starting where the
/// last ended).
pub fn align_schedule(
    source: &Source,
    target: &Target,
    init: &Iso3,
    passes: &[LocalParams],
    progress: &Progress,
) -> Result<Vec<RegistrationResult>> {
    let mut t = *init;
    let mut out = Vec::new();
    for p in passes {
        let r = align(source, target, &t, p, progress)?;
        t = r.t_target_from_source;
        out.push(r);
    }
    Ok(out)
}

/// The local passes: the coarse one, and a tighter one where
/// `fine_correspondence_mm` asks (at least 1.5 voxels).
pub fn local_schedule(p: &RigidParams, voxel_mm: f64) -> Vec<LocalParams> {
    let kernel = if p.tukey_mm > 0.0 {
        Kernel::Tukey { c: p.tukey_mm }
    } else {
        Kernel::None
    };
    let coarse = LocalParams {
        cost: p.method,
        kernel,
        trim_fraction: p.trim_fraction,
        max_correspondence_mm: p.max_correspondence_mm,
        max_iterations: p.max_iterations,
        relative_tolerance: 1e-6,
        max_normal_angle_deg: p.max_normal_angle_deg,
    };
    let mut schedule = vec![coarse.clone()];
    if p.fine_correspondence_mm > 0.0 {
        let d = p.fine_correspondence_mm.max(1.5 * voxel_mm);
        let kernel = if p.tukey_mm > 0.0 {
            Kernel::Tukey {
                c: p.tukey_mm.min(d),
            }
        } else {
            Kernel::None
        };
        schedule.push(LocalParams {
            max_correspondence_mm: d,
            kernel,
            ..coarse
        });
    }
    schedule
}

/// The best final fit of the schedule over every start tried so far
/// (fitness, then RMSE: [`better_score`]).
pub struct BestFit<'a> {
    source: &'a Source<'a>,
    target: &'a Target<'a>,
    schedule: &'a [LocalParams],
    progress: &'a Progress,
    pub passes: Option<Vec<RegistrationResult>>,
}

impl<'a> BestFit<'a> {
    pub fn new(
        source: &'a Source<'a>,
        target: &'a Target<'a>,
        schedule: &'a [LocalParams],
        progress: &'a Progress,
    ) -> Self {
        BestFit {
            source,
            target,
            schedule,
            progress,
            passes: None,
        }
    }

    /// Runs the schedule from each of `inits`, keeping the best: the
    /// starts refined side by side (both cores; each independent of the
    /// others), then taken in order, so the choice is the one made one
    /// start after another.
    pub fn try_from(&mut self, inits: &[Iso3]) -> Result<()> {
        use rayon::prelude::*;
        let score = RegistrationResult::score;
        let runs: Vec<Vec<RegistrationResult>> = inits
            .par_iter()
            .map(|init| {
                align_schedule(self.source, self.target, init, self.schedule, self.progress)
            })
            .collect::<Result<_>>()?;
        for passes in runs {
            let better = self
                .passes
                .as_ref()
                .is_none_or(|b| better_score(score(&passes), score(b)));
            if better {
                self.passes = Some(passes);
            }
        }
        Ok(())
    }

    /// The best pose so far.
    pub fn pose(&self) -> Option<Iso3> {
        self.passes
            .as_ref()
            .and_then(|b| b.last())
            .map(|r| r.t_target_from_source)
    }

    /// Whether the best fit is below `fitness` (or there is none).
    pub fn poorer_than(&self, fitness: f64) -> bool {
        self.passes
            .as_ref()
            .is_none_or(|b| RegistrationResult::score(b).0 < fitness)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::geometry::math::{Point3, Vec3};
    use crate::planner::geometry::mesh::TriMesh;
    use crate::planner::geometry::normals::{local_frames, Orientation};
    use crate::planner::geometry::spatial::KdTree;
    use crate::planner::model::params::Cost;
    use crate::planner::synth::shapes;

    /// The starts refined side by side choose exactly what refining them
    /// one after another chose: the same passes, bit for bit, from the
    /// same start.
    #[test]
    fn starts_refined_side_by_side_choose_as_one_after_another() {
        let m: TriMesh = shapes::build_mesh(&shapes::shape(shapes::PartKind::Cover), 3.0).unwrap();
        let tp = m.sample_uniform(6000, 1).unwrap().points;
        let tree = KdTree::new(&tp);
        let tf = local_frames(&tp, 15, Orientation::AwayFrom(Point3::new(0.0, 0.0, 15.0))).unwrap();
        let truth = Iso3::new(Vec3::new(3.0, -2.0, 1.5), Vec3::new(0.02, -0.03, 0.05));
        let sp: Vec<Point3> = m.sample_uniform(3000, 2).unwrap().points;
        let moved: Vec<Point3> = sp.iter().map(|p| truth.inverse() * p).collect();
        let sf = local_frames(&moved, 15, Orientation::AwayFrom(Point3::origin())).unwrap();
        let target = Target {
            points: &tp,
            tree: &tree,
            grid: None,
            normals: Some(&tf.normals),
            covariances: Some(&tf.covariances),
        };
        let source = Source {
            points: &moved,
            normals: Some(&sf.normals),
            covariances: Some(&sf.covariances),
        };
        let lp = LocalParams {
            cost: Cost::Plane,
            max_correspondence_mm: 10.0,
            max_iterations: 30,
            ..Default::default()
        };
        let schedule = [
            lp.clone(),
            LocalParams {
                max_correspondence_mm: 3.0,
                ..lp
            },
        ];
        // Starts near the truth and far from it (another basin).
        let inits = [
            Iso3::identity(),
            Iso3::new(Vec3::new(1.0, 0.5, 0.0), Vec3::new(0.0, 0.0, 0.03)),
            Iso3::new(Vec3::new(-1.0, 0.0, 0.5), Vec3::new(0.01, 0.0, 0.0)),
            Iso3::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 3.1)),
        ];
        let none = Progress::none();
        let mut best = BestFit::new(&source, &target, &schedule, &none);
        best.try_from(&inits).unwrap();
        let chosen = best.passes.unwrap();
        // One start after another, as before.
        let mut serial: Option<Vec<RegistrationResult>> = None;
        for init in &inits {
            let passes = align_schedule(&source, &target, init, &schedule, &none).unwrap();
            let score = RegistrationResult::score;
            if serial
                .as_ref()
                .is_none_or(|b| better_score(score(&passes), score(b)))
            {
                serial = Some(passes);
            }
        }
        let serial = serial.unwrap();
        assert_eq!(chosen.len(), serial.len());
        for (a, b) in chosen.iter().zip(&serial) {
            assert_eq!(a.t_target_from_source, b.t_target_from_source);
            assert_eq!(a.fitness, b.fitness);
            assert_eq!(a.iterations, b.iterations);
        }
        // And it is the truth, found from the near starts.
        let err = chosen.last().unwrap().t_target_from_source * truth.inverse();
        assert!(err.rotation.angle().to_degrees() < 0.1, "{err:?}");
    }
}
