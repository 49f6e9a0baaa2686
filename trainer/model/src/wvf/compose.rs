//! Boolean composition of base WVFs at evaluation time (no retraining).
//!
//! For values of one goal, `OR = elementwise max`, `AND = elementwise min` and
//! `NOT A = (SUP + INF) - A`: a [`TaskAlgebra`] over which the runtime's [`TaskExpr`] folds.
use microvalue_runtime::task::{TaskAlgebra, TaskExpr};

use super::inputs::Head;

/// Why a formula cannot be composed from a model's heads.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ComposeError {
    /// The formula names a region the model has no head for.
    #[error("the task names region {0:?}, which this model has no WVF for")]
    UnknownRegion(char),
    /// NOT needs the SUP and INF WVFs, which a single-goal model lacks.
    #[error("NOT needs the SUP and INF WVFs; this model has none (train on a regions dataset)")]
    NoBounds,
}

/// The values `Q_bar(s, g, .)` of every head for one state and goal: `heads x width`.
pub struct HeadValues<'a> {
    heads: &'a [Head],
    values: &'a [f32],
    width: usize,
}

impl<'a> HeadValues<'a> {
    /// Wraps `values` laid out head-major (`values[h * width + i]`).
    ///
    /// # Panics
    /// If `values.len() != heads.len() * width`.
    pub fn new(heads: &'a [Head], values: &'a [f32], width: usize) -> Self {
        assert_eq!(
            values.len(),
            heads.len() * width,
            "one row of values per head"
        );
        HeadValues {
            heads,
            values,
            width,
        }
    }

    /// The values of head number `h`.
    pub fn row(&self, h: usize) -> &'a [f32] {
        &self.values[h * self.width..(h + 1) * self.width]
    }

    fn head(&self, wanted: Head) -> Option<&'a [f32]> {
        let h = self.heads.iter().position(|&x| x == wanted)?;
        Some(&self.values[h * self.width..(h + 1) * self.width])
    }

    /// The composed values of `task`.
    pub fn compose(&self, task: &TaskExpr) -> Result<Vec<f32>, ComposeError> {
        let bounds = match (self.head(Head::Sup), self.head(Head::Inf)) {
            (Some(sup), Some(inf)) => Some(sup.iter().zip(inf).map(|(s, i)| s + i).collect()),
            _ => None,
        };
        task.evaluate(&mut WvfAlgebra {
            values: self,
            bounds,
        })
    }
}

/// The WVF reading of a task: values per action, combined by max, min and `SUP + INF - x`.
struct WvfAlgebra<'v, 'a> {
    values: &'v HeadValues<'a>,
    bounds: Option<Vec<f32>>,
}

type Composed = Result<Vec<f32>, ComposeError>;

impl TaskAlgebra for WvfAlgebra<'_, '_> {
    type Value = Composed;

    fn leaf(&mut self, region: usize) -> Composed {
        // Region index i is the region named by the i-th capital letter.
        let name = char::from(b'A' + region as u8);
        self.values
            .head(Head::Region(name))
            .map(<[f32]>::to_vec)
            .ok_or(ComposeError::UnknownRegion(name))
    }

    fn or(&mut self, a: Composed, b: Composed) -> Composed {
        Ok(a?.iter().zip(b?).map(|(x, y)| x.max(y)).collect())
    }

    fn and(&mut self, a: Composed, b: Composed) -> Composed {
        Ok(a?.iter().zip(b?).map(|(x, y)| x.min(y)).collect())
    }

    fn not(&mut self, a: Composed) -> Composed {
        let bounds = self.bounds.as_ref().ok_or(ComposeError::NoBounds)?;
        Ok(bounds.iter().zip(a?).map(|(b, x)| b - x).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(text: &str) -> TaskExpr {
        text.parse().unwrap()
    }

    const HEADS: [Head; 5] = [
        Head::Region('A'),
        Head::Region('B'),
        Head::Region('C'),
        Head::Sup,
        Head::Inf,
    ];

    /// Exact WVF values for a goal in each of A, B, C (columns): a head is R_MAX = 0 where the
    /// goal is desired and R_MIN = -1 where not (values at the goal, one step away).
    fn exact() -> Vec<f32> {
        vec![
            0.0, -1.0, -1.0, // A
            -1.0, 0.0, -1.0, // B
            -1.0, -1.0, 0.0, // C
            0.0, 0.0, 0.0, // SUP
            -1.0, -1.0, -1.0, // INF
        ]
    }

    #[test]
    fn composition_gives_the_values_of_the_composed_task() {
        let values = exact();
        let hv = HeadValues::new(&HEADS, &values, 3);
        assert_eq!(hv.compose(&task("A|B")).unwrap(), [0.0, 0.0, -1.0]);
        assert_eq!(hv.compose(&task("{A,B}&{B,C}")).unwrap(), [-1.0, 0.0, -1.0]);
        assert_eq!(hv.compose(&task("!A")).unwrap(), [-1.0, 0.0, 0.0]);
        assert_eq!(hv.compose(&task("(A|B)&!C")).unwrap(), [0.0, 0.0, -1.0]);
    }

    #[test]
    fn unknown_regions_and_missing_bounds_are_errors() {
        let values = exact();
        let hv = HeadValues::new(&HEADS, &values, 3);
        assert_eq!(
            hv.compose(&task("E")),
            Err(ComposeError::UnknownRegion('E'))
        );
        let heads = [Head::Region('A')];
        let one = [0.5f32];
        let hv = HeadValues::new(&heads, &one, 1);
        assert_eq!(hv.compose(&task("!A")), Err(ComposeError::NoBounds));
    }
}
