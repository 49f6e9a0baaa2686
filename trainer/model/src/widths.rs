//! The Panda's widths (observation 6: TCP position and velocity; goal 3: a TCP position;
//! action 3), for the code that works with the simulated Panda only. The learners and their
//! models take their widths from the data; the Panda simulation refuses a dataset or model of
//! other widths with [`DatasetMeta::require_widths`](crate::dataset::DatasetMeta::require_widths).

/// Width of an observation.
pub const OBS_DIM: usize = 6;
/// Width of an achieved / desired goal; the observation's first `GOAL_DIM` numbers.
pub const GOAL_DIM: usize = 3;
/// Width of a continuous action.
pub const ACTION_DIM: usize = 3;
/// (observation, goal, action) widths, as [`DatasetMeta::require_widths`](crate::dataset::DatasetMeta::require_widths) takes them.
pub const WIDTHS: (usize, usize, usize) = (OBS_DIM, GOAL_DIM, ACTION_DIM);

/// The first `N` numbers of `values` as an array; `values` has been checked to hold them.
pub fn fixed<const N: usize>(values: &[f32]) -> [f32; N] {
    std::array::from_fn(|i| values[i])
}
