//! The plain f32 operations the trained DVF networks use beside their dense layers
//! ([`crate::dense::DenseLayer`]) outside burn (sampling, acting, export): LayerNorm and Mish,
//! each written out so the runtime can mirror them.
use serde::{Deserialize, Serialize};

/// LayerNorm over one vector: `(x - mean) / sqrt(var + eps) * gamma + beta` (biased variance).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Norm {
    /// Scale.
    pub gamma: Vec<f32>,
    /// Shift.
    pub beta: Vec<f32>,
    /// Added to the variance.
    pub epsilon: f32,
}

impl Norm {
    /// Normalises `x` in place.
    pub fn apply(&self, x: &mut [f32]) {
        let n = x.len() as f32;
        let mean = x.iter().sum::<f32>() / n;
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
        let inv = 1.0 / (var + self.epsilon).sqrt();
        for ((v, g), b) in x.iter_mut().zip(&self.gamma).zip(&self.beta) {
            *v = (*v - mean) * inv * g + b;
        }
    }
}

/// Mish: `x tanh(softplus(x))`.
pub fn mish(x: f32) -> f32 {
    // softplus(x) = ln(1 + e^x), written to stay finite for large |x|.
    let softplus = if x > 20.0 { x } else { x.exp().ln_1p() };
    x * softplus.tanh()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mish_matches_its_definition_and_limits() {
        for &x in &[-30.0f32, -3.0, -0.5, 0.0, 0.7, 4.0, 25.0] {
            let want = f64::from(x) * (1.0 + f64::from(x).exp()).ln().tanh();
            assert!((f64::from(mish(x)) - want).abs() < 1e-5, "mish({x})");
        }
    }

    #[test]
    fn norm_gives_zero_mean_unit_variance_before_scale() {
        let norm = Norm {
            gamma: vec![1.0; 4],
            beta: vec![0.0; 4],
            epsilon: 1e-5,
        };
        let mut x = [1.0, 2.0, 3.0, 6.0];
        norm.apply(&mut x);
        let mean: f32 = x.iter().sum::<f32>() / 4.0;
        let var: f32 = x.iter().map(|v| v * v).sum::<f32>() / 4.0;
        assert!(mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-4);
    }
}
