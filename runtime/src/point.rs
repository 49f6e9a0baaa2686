//! [`Point`]: a short vector of a blob's width (a goal, a region centre, an action, a
//! sampled future), held inline so that controllers stay free of allocation.

use core::ops::{Deref, DerefMut};

use crate::format::{MAX_ACTION_DIM, MAX_GOAL_DIM};

/// Most components of a [`Point`]: the longer of a goal and an action.
pub const MAX_POINT_DIM: usize = if MAX_GOAL_DIM > MAX_ACTION_DIM {
    MAX_GOAL_DIM
} else {
    MAX_ACTION_DIM
};

/// Up to [`MAX_POINT_DIM`] f32 components; reads as a slice of exactly its length.
///
/// ```
/// use microvalue_runtime::Point;
/// let goal = Point::from_slice(&[0.1, 0.0, 0.2]).unwrap();
/// assert_eq!(goal.len(), 3);
/// assert_eq!(goal.distance(&[0.1, 0.0, 0.0]), 0.2);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    values: [f32; MAX_POINT_DIM],
    len: u8,
}

impl Point {
    /// The point of `values`; `None` for more than [`MAX_POINT_DIM`] of them.
    pub fn from_slice(values: &[f32]) -> Option<Self> {
        let mut point = Point::zeros(values.len())?;
        point
            .values
            .get_mut(..values.len())?
            .copy_from_slice(values);
        Some(point)
    }

    /// `len` zeros; `None` for `len` above [`MAX_POINT_DIM`].
    pub fn zeros(len: usize) -> Option<Self> {
        (len <= MAX_POINT_DIM).then_some(Point {
            values: [0.0; MAX_POINT_DIM],
            len: len as u8,
        })
    }

    /// The point of component `i` = `f(i)` for `i` in `0..len`; `None` for `len` above
    /// [`MAX_POINT_DIM`].
    pub fn from_fn(len: usize, mut f: impl FnMut(usize) -> f32) -> Option<Self> {
        let mut point = Point::zeros(len)?;
        for (i, slot) in point.iter_mut().enumerate() {
            *slot = f(i);
        }
        Some(point)
    }

    /// Euclidean distance to `other`, squares summed in index order over the shorter
    /// of the two.
    pub fn distance(&self, other: &[f32]) -> f32 {
        distance(self, other)
    }
}

impl Deref for Point {
    type Target = [f32];

    fn deref(&self) -> &[f32] {
        let len = usize::from(self.len);
        self.values.get(..len).unwrap_or(&[])
    }
}

impl DerefMut for Point {
    fn deref_mut(&mut self) -> &mut [f32] {
        let len = usize::from(self.len);
        self.values.get_mut(..len).unwrap_or(&mut [])
    }
}

/// Euclidean distance of two points, squares summed in index order over the shorter.
pub(crate) fn distance(a: &[f32], b: &[f32]) -> f32 {
    let squares = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y));
    crate::kernels::sqrtf(squares.fold(0.0, |sum, v| sum + v))
}
