//! The measurements of how good the occupancy and its values are: energy distance between
//! sample sets, Spearman rank correlation and relative RMSE.

/// Euclidean distance in 3-D.
fn distance(a: &[f32; 3], b: &[f32; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| f64::from(x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn mean_distance(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let sum: f64 = a
        .iter()
        .flat_map(|x| b.iter().map(move |y| distance(x, y)))
        .sum();
    sum / (a.len() * b.len()) as f64
}

/// The energy distance `2 E|X - Y| - E|X - X'| - E|Y - Y'|` between two samples (V-statistic:
/// the within-sample means include the zero self-distances), in the samples' units. Zero for
/// identical samples, positive for different laws as the samples grow.
///
/// ```
/// use microvalue_cli::commands::dvf_measure::metrics::energy_distance;
/// let a = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
/// assert_eq!(energy_distance(&a, &a), 0.0);
/// assert!(energy_distance(&a, &[[5.0, 0.0, 0.0]]) > 0.0);
/// ```
pub fn energy_distance(x: &[[f32; 3]], y: &[[f32; 3]]) -> f64 {
    if x.is_empty() || y.is_empty() {
        return f64::NAN;
    }
    2.0 * mean_distance(x, y) - mean_distance(x, x) - mean_distance(y, y)
}

/// Ranks with ties given their mean rank (1-based).
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut ranks = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = rank;
        }
        i = j + 1;
    }
    ranks
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

/// Spearman's rank correlation (Pearson correlation of the tie-averaged ranks); NaN when
/// either side is constant or the lengths differ.
///
/// ```
/// use microvalue_cli::commands::dvf_measure::metrics::spearman;
/// assert!((spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 35.0]) - 1.0).abs() < 1e-12);
/// ```
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    if a.len() != b.len() || a.len() < 2 {
        return f64::NAN;
    }
    pearson(&ranks(a), &ranks(b))
}

/// `sqrt(mean (estimate - truth)^2) / sqrt(mean truth^2)`: RMSE relative to the truth's size.
pub fn relative_rmse(estimate: &[f64], truth: &[f64]) -> f64 {
    if estimate.len() != truth.len() || truth.is_empty() {
        return f64::NAN;
    }
    let n = truth.len() as f64;
    let mse: f64 = estimate
        .iter()
        .zip(truth)
        .map(|(e, t)| (e - t).powi(2))
        .sum::<f64>()
        / n;
    let scale: f64 = truth.iter().map(|t| t * t).sum::<f64>() / n;
    (mse / scale).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_distance_grows_with_a_shift_and_vanishes_for_the_same_law() {
        // Two interleaved grids of the same square: close to zero; a shifted copy: clearly positive.
        let grid = |offset: f32| -> Vec<[f32; 3]> {
            (0..20)
                .flat_map(|i| {
                    (0..20).map(move |j| [i as f32 / 20.0 + offset, j as f32 / 20.0, 0.0])
                })
                .collect()
        };
        let a = grid(0.0);
        let b: Vec<[f32; 3]> = grid(0.0)
            .iter()
            .map(|p| [p[0] + 0.025, p[1] + 0.025, 0.0])
            .collect();
        let shifted = grid(0.5);
        let same = energy_distance(&a, &b);
        let far = energy_distance(&a, &shifted);
        assert!(same.abs() < 0.01, "same law: {same}");
        assert!(far > 0.2, "shifted by 0.5: {far}");
        assert!(energy_distance(&a, &grid(1.0)) > far);
    }

    #[test]
    fn spearman_handles_ties_and_order() {
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // Ties: x = [1, 1, 2], y = [1, 2, 3] -> ranks [1.5, 1.5, 3] vs [1, 2, 3]: r = sqrt(3)/2.
        let r = spearman(&[1.0, 1.0, 2.0], &[1.0, 2.0, 3.0]);
        assert!((r - 3f64.sqrt() / 2.0).abs() < 1e-12, "{r}");
        assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
    }

    #[test]
    fn relative_rmse_is_scale_free() {
        let truth = [-10.0, -20.0, -5.0];
        let est: Vec<f64> = truth.iter().map(|t| t * 1.1).collect();
        assert!((relative_rmse(&est, &truth) - 0.1).abs() < 1e-12);
        assert_eq!(relative_rmse(&truth, &truth), 0.0);
    }
}
