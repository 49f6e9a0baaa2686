//! Acting with a blob through the runtime's own controllers, and the agreement of
//! a quantised blob's choices with its f32 twin's on held-out states.
use microvalue_runtime::control::{
    required_scratch, BlobController, Controller, DvfController, DvfReward, Objective,
    WvfController,
};
use microvalue_runtime::format::ControllerDesc;
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::Model;

use crate::probes::Probe;
use crate::Result;
use serde::Serialize;

/// How often the blob's controller chooses the f32 blob's action.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Agreement {
    /// What was asked (tasks or goals), in words.
    pub over: String,
    /// Decisions compared.
    pub decisions: usize,
    /// Decisions where both chose the same action.
    pub agreed: usize,
    /// Where the choices differ, what the blob's choice gives up by the f32
    /// blob's own values: `(best - value of the blob's choice) / (best - worst)`
    /// over the actions the f32 blob allows (0: a tie, 1: its worst action; an
    /// action it forbids counts 1), the mean and the largest over those decisions.
    pub regret: Regret,
    /// Differing decisions whose choice the f32 blob forbids (a WVF-BCQ
    /// behaviour filter that int8 moved across its threshold).
    pub forbidden: usize,
    /// DVF: decisions where the f32 blob with other sampler noise chooses what
    /// it chooses with the shared noise, the agreement its own sampling allows
    /// (`None` for a WVF, which draws no noise).
    pub f32_other_noise_agreed: Option<usize>,
}

/// What disagreeing choices give up (see [`Agreement::regret`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Regret {
    /// Mean over the differing decisions (0 when there are none).
    pub mean: f64,
    /// Largest over the differing decisions (0 when there are none).
    pub max: f64,
}

impl Agreement {
    /// `agreed / decisions`.
    pub fn rate(&self) -> f64 {
        self.agreed as f64 / self.decisions.max(1) as f64
    }
}

/// Runs `body` with the controller the blob's controller section names, in a
/// scratch buffer of the size it needs; `reward` is a DVF's valuation.
pub fn with_controller<R>(
    model: &Model<'_>,
    reward: DvfReward,
    body: impl FnOnce(&mut dyn Controller) -> Result<R>,
) -> Result<R> {
    // A blob without a controller section fails here, with the runtime's ControllerMismatch.
    let mut scratch = vec![0u8; required_scratch(model)?];
    let mut controller =
        BlobController::new(model, &mut scratch, reward).map_err(|e| match (e, reward) {
            (microvalue_runtime::Error::UnsupportedObjective, DvfReward::Learned) => {
                crate::ExportError::BadOption(
                    "the blob holds no learned reward network: export the DVF with \
                     --learned-reward"
                        .into(),
                )
            }
            (e, _) => e.into(),
        })?;
    body(&mut controller)
}

/// The tasks agreement is measured on for a blob with `regions` regions: every
/// single region, then (as far as there are regions) `A|B`, `!A`, `{A,B}&{B,C}`
/// and `(A|B)&!C`, the evaluation tasks of the WVF and DVF commands.
pub fn agreement_tasks(regions: usize) -> Vec<TaskExpr> {
    let mut texts: Vec<String> = (0..regions.min(26))
        .map(|i| char::from(b'A' + i as u8).to_string())
        .collect();
    if regions >= 2 {
        texts.extend(["A|B".to_string(), "!A".to_string()]);
    }
    if regions >= 3 {
        texts.extend(["{A,B}&{B,C}".to_string(), "(A|B)&!C".to_string()]);
    }
    texts.iter().filter_map(|t| t.parse().ok()).collect()
}

/// Index of the first maximum (0 when empty).
pub(crate) fn first_argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if *v > values[best] {
            best = i;
        }
    }
    best
}

/// The values a controller gives every action for one decision.
enum Valuer<'m, 'a, 's> {
    Wvf(WvfController<'m, 'a, 's>),
    // Boxed: the DVF controller carries its observation history inline.
    Dvf(Box<DvfController<'m, 'a, 's>>),
}

impl Valuer<'_, '_, '_> {
    /// `Q` of each of `actions` actions for `objective` at `probe` (a WVF reads
    /// the current observation, a DVF the whole `history`, the probe's
    /// observations end to end, and the sampler `seed`).
    fn values(
        &mut self,
        (probe, history): (&Probe, &[f32]),
        objective: Objective<'_>,
        seed: u64,
        actions: usize,
    ) -> Result<Vec<f32>> {
        let mut values = vec![0.0; actions];
        match self {
            Valuer::Wvf(wvf) => wvf.q_values(probe.observation(), objective, &mut values)?,
            Valuer::Dvf(dvf) => dvf.q_values(history, objective, seed, &mut values)?,
        }
        Ok(values)
    }
}

/// What choosing `chosen` instead of the best action gives up by `values`, as a
/// share of their spread over the allowed (finite) actions; `None` for an
/// action they forbid (`-inf`).
fn regret(values: &[f32], chosen: usize) -> Option<f64> {
    let finite = values.iter().copied().filter(|v| v.is_finite());
    let (low, high) = finite.fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    let v = values.get(chosen).copied().filter(|v| v.is_finite())?;
    Some(if high > low {
        f64::from((high - v) / (high - low))
    } else {
        0.0
    })
}

/// Sampler noise of the f32 blob's second opinion (any seed the decisions never use).
const OTHER_NOISE: u64 = 0x5851_F42D_4C95_7F2D;

/// How often each of `models` chooses the action `reference` (their f32 twin)
/// chooses, over `probes` and, with regions, every task of [`agreement_tasks`]
/// (else each probe's own goal); all draw the same sampler noise (seed =
/// decision number), and the reference decides once for all of them. Where a
/// choice differs, the reference's values say what it gives up; a DVF's
/// reference also decides again with other noise, the agreement its own
/// sampling allows.
pub fn agreements(
    models: &[&Model<'_>],
    reference: &Model<'_>,
    probes: &[Probe],
    reward: DvfReward,
) -> Result<Vec<Agreement>> {
    let tasks = agreement_tasks(reference.regions().len());
    let actions = reference.actions().len();
    let is_dvf = matches!(reference.controller(), ControllerDesc::Dvf(_));
    let valuer = |m, s| -> Result<Valuer<'_, '_, '_>> {
        Ok(if is_dvf {
            Valuer::Dvf(Box::new(DvfController::new(m, s, reward)?))
        } else {
            Valuer::Wvf(WvfController::new(m, s)?)
        })
    };
    let mut reference_scratch = vec![0u8; required_scratch(reference)?];
    let mut f32_blob = valuer(reference, &mut reference_scratch)?;
    let mut scratch: Vec<Vec<u8>> = models
        .iter()
        .map(|m| Ok(vec![0u8; required_scratch(m)?]))
        .collect::<Result<_>>()?;
    let mut quantised: Vec<Valuer<'_, '_, '_>> = models
        .iter()
        .zip(&mut scratch)
        .map(|(m, s)| valuer(m, s))
        .collect::<Result<_>>()?;
    let mut tallies = vec![Tally::default(); models.len()];
    let (mut decisions, mut other_noise_agreed) = (0usize, 0usize);
    for probe in probes {
        let history: Vec<f32> = probe.history.iter().flatten().copied().collect();
        let at = (probe, history.as_slice());
        let goal = [Objective::Goal(&probe.goal)];
        let task_objectives: Vec<Objective<'_>> = tasks.iter().map(Objective::Task).collect();
        let objectives = if tasks.is_empty() {
            &goal[..]
        } else {
            &task_objectives[..]
        };
        for objective in objectives {
            let seed = decisions as u64;
            let values = f32_blob.values(at, *objective, seed, actions)?;
            let best = first_argmax(&values);
            if is_dvf {
                let again = f32_blob.values(at, *objective, seed ^ OTHER_NOISE, actions)?;
                other_noise_agreed += usize::from(first_argmax(&again) == best);
            }
            decisions += 1;
            for (valuer, tally) in quantised.iter_mut().zip(&mut tallies) {
                let chosen = first_argmax(&valuer.values(at, *objective, seed, actions)?);
                tally.add(&values, best, chosen);
            }
        }
    }
    let over = if tasks.is_empty() {
        format!(
            "{} held-out states, each with its episode's goal",
            probes.len()
        )
    } else {
        let names: Vec<String> = tasks.iter().map(ToString::to_string).collect();
        format!(
            "{} held-out states x tasks {}",
            probes.len(),
            names.join(", ")
        )
    };
    Ok(tallies
        .iter()
        .map(|tally| tally.agreement(&over, decisions, is_dvf.then_some(other_noise_agreed)))
        .collect())
}

/// One model's decisions against the reference's.
#[derive(Clone, Default)]
struct Tally {
    agreed: usize,
    regret_sum: f64,
    regret_max: f64,
    forbidden: usize,
}

impl Tally {
    /// Counts choosing `chosen` where the reference, valuing the actions `values`,
    /// chose `best`.
    fn add(&mut self, values: &[f32], best: usize, chosen: usize) {
        if chosen == best {
            self.agreed += 1;
            return;
        }
        let r = regret(values, chosen).unwrap_or_else(|| {
            self.forbidden += 1;
            1.0
        });
        self.regret_sum += r;
        self.regret_max = self.regret_max.max(r);
    }

    fn agreement(&self, over: &str, decisions: usize, other_noise: Option<usize>) -> Agreement {
        let differing = decisions - self.agreed;
        Agreement {
            over: over.to_owned(),
            decisions,
            agreed: self.agreed,
            regret: Regret {
                mean: if differing == 0 {
                    0.0
                } else {
                    self.regret_sum / differing as f64
                },
                max: self.regret_max,
            },
            forbidden: self.forbidden,
            f32_other_noise_agreed: other_noise,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regret_is_the_share_of_the_spread_given_up() {
        let values = [1.0, 3.0, f32::NEG_INFINITY, 2.0];
        assert_eq!(regret(&values, 1), Some(0.0), "the best gives up nothing");
        assert_eq!(regret(&values, 0), Some(1.0), "the worst allowed action");
        assert_eq!(regret(&values, 3), Some(0.5));
        assert_eq!(regret(&values, 2), None, "a forbidden action");
        assert_eq!(regret(&[2.0, 2.0], 1), Some(0.0), "a tie");
    }
}
