//! Choosing the goal set a blob carries.
//!
//! The runtime's WVF controller evaluates the Q network (and discrete BCQ's
//! behaviour network) once per goal of the blob at every control step, so the
//! goal set's size sets the cost against the Cortex-M4 budget of 1.0 M
//! instructions per step (`docs/wvf.md`). The subset is chosen per region, an
//! equal share each, by farthest-point selection from the region's goals in the
//! checkpoint's goal set (which the trainer itself picked from the data's terminal
//! states), so every region keeps goals spread over its extent.
use microvalue_model::dataset::Region;
use microvalue_model::wvf::inputs::{distance, farthest_points};

/// Default goal-set size: 1 goal for each of 4 regions, as the trainer's own default
/// (`docs/method.md#wvf-acting`). Entering a region counts for every goal in it, so more goals
/// per region only add chances for an over-estimate under the max, and each goal costs one pass
/// of `q` and of the behaviour network on the device: 8 goals do not fit the 1.0 M budget
/// (`docs/measurements/firmware.md`).
pub const DEFAULT_GOALS: usize = 4;

/// At most `size` goals of `goals`: `size / regions` per region (the first
/// `size % regions` regions get one more), each region's share by farthest-point
/// selection among the goals inside it; goals outside every region are used only
/// without regions.
pub fn select_goals(goals: &[Vec<f32>], regions: &[Region], size: usize) -> Vec<Vec<f32>> {
    if regions.is_empty() {
        return farthest_points(goals, size);
    }
    let (share, extra) = (size / regions.len(), size % regions.len());
    regions
        .iter()
        .enumerate()
        .flat_map(|(i, region)| {
            let inside: Vec<Vec<f32>> = goals
                .iter()
                .filter(|g| distance(g, &region.centre) < region.radius)
                .cloned()
                .collect();
            farthest_points(&inside, share + usize::from(i < extra))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_region_gets_its_share_of_spread_out_goals() {
        let region = |name, x| Region {
            name,
            centre: vec![x, 0.0, 0.0],
            radius: 0.1,
        };
        let regions = [region('A', 0.0), region('B', 1.0)];
        let goals: Vec<Vec<f32>> = [0.0, 0.01, 0.05, 1.0, 1.02, 0.5]
            .iter()
            .map(|&x| vec![x, 0.0, 0.0])
            .collect();
        let chosen = select_goals(&goals, &regions, 3);
        assert_eq!(
            chosen,
            [[0.01, 0.0, 0.0], [0.05, 0.0, 0.0], [1.0, 0.0, 0.0]].map(|g| g.to_vec())
        );
        assert_eq!(
            select_goals(&goals, &[], 2),
            [[0.5, 0.0, 0.0], [1.02, 0.0, 0.0]].map(|g| g.to_vec())
        );
    }
}
