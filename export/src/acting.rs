//! Acting with a blob through the runtime's own controllers, and the agreement of
//! a quantised blob's choices with its f32 twin's on held-out states.
use microvalue_runtime::control::{
    required_scratch, Controller, DvfController, DvfReward, Objective, WvfController,
};
use microvalue_runtime::format::ControllerDesc;
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::Model;

use crate::probes::Probe;
use crate::report::Agreement;
use crate::{ExportError, Result};

/// Runs `body` with the controller the blob's controller section names, in a
/// scratch buffer of the size it needs; `reward` is a DVF's valuation.
pub fn with_controller<R>(
    model: &Model<'_>,
    reward: DvfReward,
    body: impl FnOnce(&mut dyn Controller) -> Result<R>,
) -> Result<R> {
    let mut scratch = vec![0u8; required_scratch(model)?];
    match model.controller() {
        ControllerDesc::Wvf(_) => body(&mut WvfController::new(model, &mut scratch)?),
        ControllerDesc::Dvf(_) => body(&mut DvfController::new(model, &mut scratch, reward)?),
        ControllerDesc::None => Err(ExportError::BadOption(
            "the blob has no controller section (a bare set of networks)".into(),
        )),
    }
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

/// How often `model` chooses the action `reference` (its f32 twin) chooses, over
/// `probes` and, with regions, every task of [`agreement_tasks`] (else each
/// probe's own goal); both draw the same sampler noise (seed = decision number).
/// A WVF acts on the probe's current observation, a DVF values the actions on
/// the probe's whole observation history.
pub fn agreement(
    model: &Model<'_>,
    reference: &Model<'_>,
    probes: &[Probe],
    reward: DvfReward,
) -> Result<Agreement> {
    let tasks = agreement_tasks(model.regions().len());
    let actions = model.actions().len();
    let is_dvf = matches!(model.controller(), ControllerDesc::Dvf(_));
    let mut scratch = [
        vec![0u8; required_scratch(model)?],
        vec![0u8; required_scratch(reference)?],
    ];
    let [a, b] = &mut scratch;
    let (mut wvf, mut dvf) = (Vec::new(), Vec::new());
    for (m, s) in [(model, a), (reference, b)] {
        if is_dvf {
            dvf.push(DvfController::new(m, s, reward)?);
        } else {
            wvf.push(WvfController::new(m, s)?);
        }
    }
    let (mut decisions, mut agreed) = (0usize, 0usize);
    for probe in probes {
        let goal = [Objective::Goal(probe.goal)];
        let task_objectives: Vec<Objective<'_>> = tasks.iter().map(Objective::Task).collect();
        let objectives = if tasks.is_empty() {
            &goal[..]
        } else {
            &task_objectives[..]
        };
        for objective in objectives {
            let seed = decisions as u64;
            let mut chosen = [0usize; 2];
            for (i, slot) in chosen.iter_mut().enumerate() {
                *slot = match (dvf.get_mut(i), wvf.get_mut(i)) {
                    (Some(d), _) => {
                        let history: Vec<f32> = probe.history.iter().flatten().copied().collect();
                        let mut values = vec![0.0; actions];
                        d.q_values(&history, *objective, seed, &mut values)?;
                        first_argmax(&values)
                    }
                    (None, Some(w)) => {
                        w.reset();
                        w.act(probe.observation(), *objective, seed)?.index
                    }
                    (None, None) => return Err(ExportError::Internal("no controller")),
                };
            }
            decisions += 1;
            agreed += usize::from(chosen[0] == chosen[1]);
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
    Ok(Agreement {
        over,
        decisions,
        agreed,
    })
}
