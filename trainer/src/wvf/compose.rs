//! Boolean composition of base WVFs at evaluation time (no retraining).
//!
//! For values of one goal, `OR = elementwise max`, `AND = elementwise min` and
//! `NOT A = (SUP + INF) - A`. A task formula only has to fold itself over these four
//! operations ([`TaskFormula`]); the runtime's task expressions, or any other formula type, plug
//! in by implementing that one method.
use super::data::Head;

/// A Boolean formula over region names that can fold itself into any algebra.
pub trait TaskFormula {
    /// Evaluates the formula with `leaf` for a region name and the three operators.
    fn fold<T>(
        &self,
        leaf: &mut dyn FnMut(char) -> T,
        or: &mut dyn FnMut(T, T) -> T,
        and: &mut dyn FnMut(T, T) -> T,
        not: &mut dyn FnMut(T) -> T,
    ) -> T;
}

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

    /// The composed values of `formula`.
    pub fn compose(&self, formula: &impl TaskFormula) -> Result<Vec<f32>, ComposeError> {
        let bounds: Option<Vec<f32>> = match (self.head(Head::Sup), self.head(Head::Inf)) {
            (Some(sup), Some(inf)) => Some(sup.iter().zip(inf).map(|(s, i)| s + i).collect()),
            _ => None,
        };
        let mut leaf = |name: char| -> Result<Vec<f32>, ComposeError> {
            self.head(Head::Region(name))
                .map(<[f32]>::to_vec)
                .ok_or(ComposeError::UnknownRegion(name))
        };
        let mut or = |a: Result<Vec<f32>, ComposeError>, b: Result<Vec<f32>, ComposeError>| {
            Ok(a?.iter().zip(b?).map(|(x, y)| x.max(y)).collect())
        };
        let mut and = |a: Result<Vec<f32>, ComposeError>, b: Result<Vec<f32>, ComposeError>| {
            Ok(a?.iter().zip(b?).map(|(x, y)| x.min(y)).collect())
        };
        let mut not = |a: Result<Vec<f32>, ComposeError>| {
            let bounds = bounds.as_ref().ok_or(ComposeError::NoBounds)?;
            Ok(bounds.iter().zip(a?).map(|(b, x)| b - x).collect())
        };
        formula.fold(&mut leaf, &mut or, &mut and, &mut not)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A minimal formula type for tests.
    pub(crate) enum F {
        L(char),
        Or(Box<F>, Box<F>),
        And(Box<F>, Box<F>),
        Not(Box<F>),
    }

    impl TaskFormula for F {
        fn fold<T>(
            &self,
            leaf: &mut dyn FnMut(char) -> T,
            or: &mut dyn FnMut(T, T) -> T,
            and: &mut dyn FnMut(T, T) -> T,
            not: &mut dyn FnMut(T) -> T,
        ) -> T {
            match self {
                F::L(c) => leaf(*c),
                F::Or(a, b) => {
                    let (x, y) = (a.fold(leaf, or, and, not), b.fold(leaf, or, and, not));
                    or(x, y)
                }
                F::And(a, b) => {
                    let (x, y) = (a.fold(leaf, or, and, not), b.fold(leaf, or, and, not));
                    and(x, y)
                }
                F::Not(a) => {
                    let x = a.fold(leaf, or, and, not);
                    not(x)
                }
            }
        }
    }

    pub(crate) fn l(c: char) -> Box<F> {
        Box::new(F::L(c))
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
        let or = F::Or(l('A'), l('B'));
        assert_eq!(hv.compose(&or).unwrap(), [0.0, 0.0, -1.0]);
        // {A,B} & {B,C} = {B}
        let and = F::And(
            Box::new(F::Or(l('A'), l('B'))),
            Box::new(F::Or(l('B'), l('C'))),
        );
        assert_eq!(hv.compose(&and).unwrap(), [-1.0, 0.0, -1.0]);
        assert_eq!(hv.compose(&F::Not(l('A'))).unwrap(), [-1.0, 0.0, 0.0]);
        // (A|B) & !C = {A, B}
        let nested = F::And(Box::new(F::Or(l('A'), l('B'))), Box::new(F::Not(l('C'))));
        assert_eq!(hv.compose(&nested).unwrap(), [0.0, 0.0, -1.0]);
    }

    #[test]
    fn unknown_regions_and_missing_bounds_are_errors() {
        let values = exact();
        let hv = HeadValues::new(&HEADS, &values, 3);
        assert_eq!(
            hv.compose(&F::L('Z')),
            Err(ComposeError::UnknownRegion('Z'))
        );
        let heads = [Head::Region('A')];
        let one = [0.5f32];
        let hv = HeadValues::new(&heads, &one, 1);
        assert_eq!(hv.compose(&F::Not(l('A'))), Err(ComposeError::NoBounds));
    }
}
