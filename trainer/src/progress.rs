//! The training progress bar: steps done, loss, steps per second, time left.
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Progress of one training run, drawn on stderr (hidden when `visible` is false or stderr is
/// not a terminal).
pub struct TrainProgress {
    bar: ProgressBar,
    started: Instant,
    first_step: u64,
}

impl TrainProgress {
    /// A bar for a run of `total` steps that starts at step `first_step` (non-zero on resume).
    pub fn new(label: &str, total: u64, first_step: u64, visible: bool) -> Self {
        let target = if visible {
            ProgressDrawTarget::stderr_with_hz(4)
        } else {
            ProgressDrawTarget::hidden()
        };
        let bar = ProgressBar::with_draw_target(Some(total), target);
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} steps  {msg}  eta {eta}",
            )
            .expect("static template"),
        );
        bar.set_prefix(label.to_string());
        bar.set_position(first_step);
        bar.enable_steady_tick(Duration::from_millis(500));
        TrainProgress {
            bar,
            started: Instant::now(),
            first_step,
        }
    }

    /// Reports that `step` steps are done and the latest loss.
    pub fn update(&self, step: u64, loss: f32) {
        self.bar.set_position(step);
        self.bar.set_message(format!(
            "loss {loss:.4}  {:.0} steps/s",
            self.steps_per_second(step)
        ));
    }

    /// Steps per second since this bar was created.
    pub fn steps_per_second(&self, step: u64) -> f64 {
        let seconds = self.started.elapsed().as_secs_f64().max(1e-9);
        step.saturating_sub(self.first_step) as f64 / seconds
    }

    /// Leaves the bar's last state on screen.
    pub fn finish(&self) {
        self.bar.finish();
    }
}
