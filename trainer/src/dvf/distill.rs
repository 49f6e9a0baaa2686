//! Distillation of the occupancy denoiser into a K-step one (fewer steps at equal quality come
//! from distillation: `docs/method.md#distillation`), in the manner of progressive distillation
//! (Salimans and Ho, 2022) but in one round: the teacher is the trained denoiser sampled with
//! deterministic DDIM through *every* training timestep, the student has the same architecture,
//! starts from the teacher's weights and keeps the fixed K-step trailing sampler, so a distilled
//! model is a drop-in replacement (same networks, same sampler, same checkpoint layout).
//!
//! For a student step from `t_j` to `t_{j+1}` (levels `abar`, `abar'`), a training point
//! `x_t = sqrt(abar) x_0 + sqrt(1 - abar) eps` from the data is carried by the teacher through
//! the timesteps `t_j, t_j - 1, .., t_{j+1} + 1` to `x'`. The one DDIM step that lands on `x'`
//! has the clean estimate and noise `(x0*, e*)` solving
//!
//! ```text
//! x_t = sqrt(abar)  x0* + sqrt(1 - abar)  e*
//! x'  = sqrt(abar') x0* + sqrt(1 - abar') e*
//! ```
//!
//! and the student regresses the output those imply ([`Prediction::target`]). The few-step
//! sampler's blur comes from its last step jumping from `t = 24` straight to clean data, where
//! the posterior mean collapses structure finer than that step's noise; the distilled last step
//! lands where the fine ODE does instead.
use microvalue_model::dvf::networks::DenseDenoiser;
use microvalue_model::dvf::sampler::{ddim_step, Prediction};
use microvalue_model::dvf::schedule::{CosineSchedule, DdimStep};

/// A frozen teacher and the student's K-step timetable.
#[derive(Clone, Debug)]
pub struct Distiller {
    /// The frozen denoiser.
    pub teacher: DenseDenoiser,
    /// The student's steps, noisiest first.
    student: Vec<DdimStep>,
    /// `abar_t` for every training timestep.
    abar: Vec<f32>,
    /// The teacher's timestep projections for every training timestep.
    t_proj: Vec<Vec<f32>>,
}

impl Distiller {
    /// A distiller of `teacher` into `k` steps of `schedule`'s trailing timetable.
    ///
    /// # Panics
    /// If `k` is not a valid number of sampler steps (the learner checks it first).
    pub fn new(teacher: DenseDenoiser, schedule: &CosineSchedule, k: usize) -> Self {
        let student = schedule
            .ddim(k)
            .expect("the learner validated K")
            .steps()
            .to_vec();
        let t_proj = (0..schedule.steps())
            .map(|t| teacher.timestep_projection(t))
            .collect();
        Distiller {
            teacher,
            student,
            abar: (0..schedule.steps())
                .map(|t| schedule.abar(t) as f32)
                .collect(),
            t_proj,
        }
    }

    /// Number of student steps K.
    pub fn spans(&self) -> usize {
        self.student.len()
    }

    /// The training example of student step `span` for clean point `x0`, noise `eps` and
    /// condition `c`: the noisy input, the output the student should give, and its timestep.
    pub fn target(
        &self,
        span: usize,
        x0: &[f32],
        eps: &[f32],
        c: &[f32],
        prediction: Prediction,
    ) -> (Vec<f32>, Vec<f32>, usize) {
        let step = self.student[span];
        let stop = self.student.get(span + 1).map(|s| s.timestep);
        let (a, s) = (step.abar.sqrt(), (1.0 - step.abar).sqrt());
        let x_t: Vec<f32> = x0.iter().zip(eps).map(|(x0, e)| a * x0 + s * e).collect();
        let c_proj = self.teacher.condition_projection(c);
        let mut x = x_t.clone();
        let last = stop.map_or(0, |t| t + 1);
        for u in (last..=step.timestep).rev() {
            let o = self.teacher.predict_noise(&x, &self.t_proj[u], &c_proj);
            let (x0_hat, e) = prediction.split(&x, &o, self.abar[u]);
            let abar_prev = if u == 0 { 1.0 } else { self.abar[u - 1] };
            x = ddim_step(&x0_hat, &e, abar_prev);
        }
        let (a2, s2) = (
            step.abar_prev.sqrt(),
            (1.0 - step.abar_prev).max(0.0).sqrt(),
        );
        let det = a * s2 - s * a2;
        let output = x_t
            .iter()
            .zip(&x)
            .map(|(x_t, x)| {
                let x0_star = (s2 * x_t - s * x) / det;
                let e_star = (a * x - a2 * x_t) / det;
                prediction.target(x0_star, e_star, step.abar)
            })
            .collect();
        (x_t, output, step.timestep)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dvf::denoiser::OccupancyDenoiser;
    use crate::weight_grid::WeightGrid;
    use microvalue_model::dvf::networks::{DenoiserShape, DenoiserWidths};

    #[test]
    fn the_targets_make_one_student_step_land_where_the_teacher_goes() {
        let device = burn::tensor::Device::flex();
        device.seed(5);
        let shape = DenoiserShape {
            hidden: 8,
            blocks: 1,
            time_embedding: 8,
        };
        let widths = DenoiserWidths {
            goal: 3,
            condition: 37,
        };
        let mut teacher =
            OccupancyDenoiser::new(&shape, widths, &device).to_dense(&shape, WeightGrid::Float);
        // A tame teacher (small outputs) keeps the fine path inside the unit box, where one
        // clipped DDIM step can match it exactly.
        let out = &mut teacher.out;
        out.weight
            .iter_mut()
            .chain(&mut out.bias)
            .for_each(|w| *w *= 0.05);
        let schedule = CosineSchedule::new(100);
        let distiller = Distiller::new(teacher.clone(), &schedule, 4);
        let c = [0.1f32; 37];
        let (x0, eps) = ([0.2f32, -0.3, 0.5], [0.7f32, 0.1, -1.1]);
        for (prediction, first) in [(Prediction::Noise, 1), (Prediction::Velocity, 0)] {
            // The noise parametrisation's first step divides by sqrt(abar(99)): skip it.
            for span in first..4 {
                let (x_t, o, t) = distiller.target(span, &x0, &eps, &c, prediction);
                let step = distiller.student[span];
                assert_eq!(t, step.timestep);
                // The teacher's fine path, again by hand.
                let c_proj = teacher.condition_projection(&c);
                let mut x = x_t.clone();
                let stop = distiller
                    .student
                    .get(span + 1)
                    .map_or(0, |s| s.timestep + 1);
                for u in (stop..=t).rev() {
                    let e = teacher.predict_noise(&x, &teacher.timestep_projection(u), &c_proj);
                    let (x0_hat, e) = prediction.split(&x, &e, schedule.abar(u) as f32);
                    x = ddim_step(&x0_hat, &e, schedule.abar_prev(u) as f32);
                }
                // One student step with output o from x_t.
                let (x0_hat, e) = prediction.split(&x_t, &o, step.abar);
                assert!(x0_hat.iter().all(|v| v.abs() < 1.0), "clipped: {x0_hat:?}");
                let landed = ddim_step(&x0_hat, &e, step.abar_prev);
                for i in 0..3 {
                    assert!(
                        (landed[i] - x[i]).abs() < 1e-4,
                        "{prediction:?} span {span}: {landed:?} vs {x:?}"
                    );
                }
            }
        }
    }
}
