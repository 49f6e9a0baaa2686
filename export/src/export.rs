//! From a checkpoint to a blob: the networks as graphs, their inputs for
//! calibration and for the report, the blob in the chosen mode and its f32 twin,
//! and the comparison of the two on held-out inputs.
use microvalue_model::dataset::{Dataset, Region};
use microvalue_model::dvf::condition::CONTEXT_STATES;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::dvf::sampler::{ddim_step, Prediction};
use microvalue_model::dvf::schedule::DdimStep;
use microvalue_model::wvf::Head;
use microvalue_runtime::control::{required_scratch, DvfReward};
use microvalue_runtime::format::{
    Head as BlobHead, Prediction as BlobPrediction, Region as BlobRegion, SchedulePair,
};
use microvalue_runtime::Model;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::acting::agreements;
use crate::acting::Agreement;
use crate::blob::{BlobBuilder, BlobMetadata, ControllerSpec, DvfSpec, WvfSpec};
use crate::goals::select_goals;
use crate::graph::Graph;
use crate::lower::{lower, Calibration, Mode};
use crate::networks;
use crate::plan::{Cases, ControllerPlan, Plan};
use crate::probes::{spread, Probe, Probes};
use crate::quantise::WeightRounding;
use crate::report::{compare_networks, ExportReport, PrecisionRow};
use crate::source::{DvfSource, Source, WvfSource};
use crate::vectors::GoldenVectors;
use crate::{ExportError, Result};

/// How to export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// Quantisation mode.
    pub mode: Mode,
    /// Goal-set size of a WVF regions model.
    pub goals: usize,
    /// DVF: samples per action (N).
    pub samples: u8,
    /// DVF: behaviour goals per task (the task's regions nearest the tool).
    pub behaviour_goals: u8,
    /// DVF: fixed sampler steps (K).
    pub sampler_steps: usize,
    /// DVF: weight of the exploration bonus.
    pub explore: f32,
    /// DVF: also write the learned reward network, for `DvfReward::Learned`. Off by default:
    /// the analytic rewards need no network, and an f32 reward network of two 64-wide layers
    /// adds about 18 KB of flash.
    pub learned_reward: bool,
    /// Most probes of each kind (calibration, held out).
    pub probes: usize,
    /// Cases per network in the golden-vector file.
    pub golden_cases: usize,
    /// Held-out states the chosen-action agreement is measured on (0: skip).
    pub agreement_states: usize,
    /// How int8 weights are rounded when there is calibration data.
    pub rounding: WeightRounding,
    /// Weight widths, each in [`PRECISION_BITS`], to also measure the agreement
    /// with (`ExportReport::precision`; empty, or no agreement states: none).
    /// `microvalue export --precision-sweep` asks for [`PRECISION_SWEEP_BITS`].
    pub precision_bits: Vec<u32>,
}

/// The weight widths of `microvalue export --precision-sweep`.
pub const PRECISION_SWEEP_BITS: [u32; 5] = [8, 10, 12, 14, 16];

/// The weight widths the precision sweep can round to: from a sign and one
/// level to what an f32 mantissa still resolves.
pub const PRECISION_BITS: std::ops::RangeInclusive<u32> = 2..=24;

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            mode: Mode::F32,
            goals: crate::goals::DEFAULT_GOALS,
            samples: 8,
            behaviour_goals: 1,
            sampler_steps: 4,
            explore: 0.0,
            learned_reward: false,
            probes: 2000,
            golden_cases: 3,
            agreement_states: 200,
            rounding: WeightRounding::default(),
            precision_bits: Vec::new(),
        }
    }
}

/// A written blob with its report and golden vectors.
#[derive(Debug, Clone)]
pub struct Exported {
    /// The blob.
    pub blob: Vec<u8>,
    /// The blob of the same model in f32 (the reference of the report).
    pub reference: Vec<u8>,
    /// What the export measured.
    pub report: ExportReport,
    /// Inputs and the runtime's outputs for every network of `blob`.
    pub golden: GoldenVectors,
}

/// The blob's name for what a denoiser predicts.
pub fn blob_prediction(prediction: Prediction) -> BlobPrediction {
    match prediction {
        Prediction::Noise => BlobPrediction::Noise,
        Prediction::Velocity => BlobPrediction::Velocity,
    }
}

fn digest_bytes(hex: &str) -> [u8; 32] {
    let mut bytes = [0u8; 32];
    let value = u32::from_str_radix(hex, 16).unwrap_or(0);
    bytes[..4].copy_from_slice(&value.to_be_bytes());
    bytes
}

/// The widths and goal layout of a model, as its checkpoint holds them.
#[derive(Debug, Clone, PartialEq)]
struct Widths {
    observation: usize,
    action: usize,
    goal_in_observation: Vec<usize>,
    success_distance: f32,
}

impl Widths {
    fn of(source: &Source) -> Self {
        match source {
            Source::Wvf(wvf) => Self::of_wvf(wvf),
            Source::Dvf(dvf) => Self::of_dvf(dvf),
        }
    }

    fn of_wvf(wvf: &WvfSource) -> Self {
        let info = &wvf.info;
        Widths {
            observation: info.normaliser.observation_dim(),
            action: info.action_table.first().map_or(0, Vec::len),
            goal_in_observation: info.normaliser.goal_in_observation.clone(),
            success_distance: info.rewards.goal_tolerance,
        }
    }

    fn of_dvf(dvf: &DvfSource) -> Self {
        let n = &dvf.model.normaliser;
        Widths {
            observation: n.observation_dim(),
            action: n.action_dim,
            goal_in_observation: n.goal_in_observation.clone(),
            success_distance: n.success_distance,
        }
    }

    /// Refuses a dataset of other widths than the model's.
    fn check(&self, dataset: &Dataset) -> Result<()> {
        let widths = (
            self.observation,
            self.goal_in_observation.len(),
            self.action,
        );
        Ok(dataset.meta.require_widths("the model", widths)?)
    }

    /// The blob's metadata for a model of these widths.
    fn metadata(&self, gamma: f32, digest: &str, what: String) -> Result<BlobMetadata> {
        let narrow = |what: &str, value: usize| {
            u16::try_from(value)
                .map_err(|_| ExportError::BadOption(format!("{what} {value} exceeds a blob's")))
        };
        Ok(BlobMetadata {
            gamma,
            observation_dim: narrow("an observation width of", self.observation)?,
            action_dim: narrow("an action width of", self.action)?,
            goal_dim: narrow("a goal width of", self.goal_in_observation.len())?,
            goal_in_observation: self
                .goal_in_observation
                .iter()
                .map(|&i| u8::try_from(i).unwrap_or(u8::MAX))
                .collect(),
            success_distance: self.success_distance,
            producer: format!("microvalue-export {} ({what})", env!("CARGO_PKG_VERSION")),
            dataset_digest: digest_bytes(digest),
        })
    }
}

/// The raw input of `q`: `[observation, goal, goal - achieved goal]`, as the runtime writes it.
fn q_input(obs: &[f32], goal: &[f32], goal_in_observation: &[usize]) -> Vec<f32> {
    let mut x = obs.to_vec();
    x.extend_from_slice(goal);
    x.extend(
        goal.iter()
            .zip(goal_in_observation)
            .map(|(g, &i)| g - obs[i]),
    );
    x
}

fn wvf_plan(source: &WvfSource, probes: &Probes, options: &ExportOptions) -> Result<Plan> {
    let info = &source.info;
    let at = &info.normaliser.goal_in_observation;
    let goals = select_goals(&info.goal_set, &info.regions, options.goals);
    let mut graphs = vec![networks::q_graph(&source.q, &info.normaliser)];
    if let Some((behaviour, _)) = &source.behaviour {
        graphs.push(networks::behaviour_graph(behaviour, &info.normaliser));
    }
    let cases = |probes: &[Probe]| -> Vec<Cases> {
        let q: Cases = probes
            .iter()
            .flat_map(|p| {
                let own = [p.goal.clone()];
                let goals = if goals.is_empty() {
                    &own[..]
                } else {
                    &goals[..]
                };
                goals
                    .iter()
                    .map(|g| vec![q_input(p.observation(), g, at)])
                    .collect::<Vec<_>>()
            })
            .collect();
        // The behaviour network reads the same state-goal input as `q`.
        vec![q.clone(), q]
    };
    let what = format!("wvf {}", info.algo);
    let widths = Widths::of_wvf(source);
    Ok(Plan {
        calibration: cases(&probes.calibration),
        held_out: cases(&probes.held_out),
        graphs,
        metadata: widths.metadata(source.gamma, &source.dataset_digest, what)?,
        schedule: Vec::new(),
        actions: info.action_table.clone(),
        goals,
        regions: info.regions.clone(),
        controller: ControllerPlan::Wvf {
            heads: info.heads.clone(),
            tau: source.behaviour.as_ref().map(|(_, tau)| *tau),
        },
    })
}

/// Inputs of the DVF networks along f32 sampler trajectories: for each probe's condition,
/// one seeded sample through every step of `schedule`. The behaviour goal is the probe's goal
/// (hidden for a model without `uses_goal`); a reward network sees the sampled future (goal
/// space) with that goal.
fn dvf_cases(
    model: &DvfModel,
    graphs: &[Graph],
    schedule: &[DdimStep],
    probes: &[Probe],
    seed: u64,
) -> Vec<Cases> {
    let [condition, timestep, denoiser, ..] = graphs else {
        return vec![Vec::new(); graphs.len()];
    };
    let timesteps: Cases = schedule
        .iter()
        .map(|s| vec![vec![s.timestep as f32]])
        .collect();
    let ht: Vec<Vec<f32>> = timesteps
        .iter()
        .map(|t| timestep.forward(&[&t[0]], |_| ()).remove(0))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut conditions, mut passes, mut rewards) = (Vec::new(), Vec::new(), Vec::new());
    for probe in probes {
        let goal = Some(&probe.goal[..]).filter(|_| model.uses_goal);
        let c = networks::raw_condition(&model.normaliser, &probe.history, &probe.action, goal);
        let hc = condition.forward(&[&c], |_| ()).remove(0);
        conditions.push(vec![c]);
        let mut x: Vec<f32> = (0..model.normaliser.goal_dim())
            .map(|_| StandardNormal.sample(&mut rng))
            .collect();
        for (step, ht) in schedule.iter().zip(&ht) {
            let inputs = vec![x.clone(), hc.clone(), ht.clone()];
            let e = denoiser
                .forward(&[&inputs[0], &inputs[1], &inputs[2]], |_| ())
                .remove(0);
            passes.push(inputs);
            let (x0, e) = model.prediction.split(&x, &e, step.abar);
            x = ddim_step(&x0, &e, step.abar_prev);
        }
        let future = model.normaliser.position_from_unit(&x);
        rewards.push(vec![[&future[..], &probe.goal].concat()]);
    }
    let mut cases = vec![conditions, timesteps, passes];
    if graphs.len() > cases.len() {
        cases.push(rewards);
    }
    cases
}

fn dvf_plan(
    source: &DvfSource,
    probes: &Probes,
    regions: Vec<Region>,
    options: &ExportOptions,
) -> Result<Plan> {
    let model = &source.model;
    let schedule = model
        .schedule()
        .ddim(options.sampler_steps)
        .map_err(|e| ExportError::BadOption(e.to_string()))?
        .steps()
        .to_vec();
    let mut graphs = vec![
        networks::condition_graph(model),
        networks::timestep_graph(model),
        networks::denoiser_graph(model),
    ];
    if options.learned_reward {
        graphs.push(networks::reward_graph(model).ok_or_else(|| {
            ExportError::BadOption("--learned-reward: the checkpoint has no reward model".into())
        })?);
    }
    if options.samples == 0 {
        return Err(ExportError::BadOption(
            "--samples must be at least 1".into(),
        ));
    }
    if options.behaviour_goals == 0 {
        return Err(ExportError::BadOption(
            "--behaviour-goals must be at least 1".into(),
        ));
    }
    Ok(Plan {
        calibration: dvf_cases(model, &graphs, &schedule, &probes.calibration, 1),
        held_out: dvf_cases(model, &graphs, &schedule, &probes.held_out, 2),
        graphs,
        metadata: Widths::of_dvf(source).metadata(
            model.gamma,
            &source.dataset_digest,
            "dvf".into(),
        )?,
        schedule,
        actions: model.action_table.clone(),
        goals: Vec::new(),
        regions,
        controller: ControllerPlan::Dvf {
            prediction: model.prediction,
            uses_goal: model.uses_goal,
            samples: options.samples,
            behaviour_goals: options.behaviour_goals,
            position_low: model.normaliser.low.to_vec(),
            position_high: model.normaliser.high.to_vec(),
            explore: options.explore,
            learned_reward: options.learned_reward,
        },
    })
}

/// What every graph's Dense layers see on its calibration cases.
fn calibrate(graphs: &[Graph], cases: &[Cases], rounding: WeightRounding) -> Vec<Calibration> {
    graphs
        .iter()
        .zip(cases)
        .map(|(graph, cases)| {
            let mut calibration = Calibration::new(rounding);
            for case in cases {
                let inputs: Vec<&[f32]> = case.iter().map(Vec::as_slice).collect();
                graph.forward(&inputs, |tap| {
                    calibration.observe(tap.layer, tap.input, tap.output)
                });
            }
            calibration
        })
        .collect()
}

fn blob_region(region: &Region) -> Result<BlobRegion> {
    let name = u8::try_from(region.name)
        .ok()
        .filter(u8::is_ascii_alphabetic)
        .ok_or_else(|| {
            ExportError::BadOption(format!(
                "region name {:?} is not an ASCII letter",
                region.name
            ))
        })?;
    Ok(BlobRegion {
        name,
        centre: heapless::Vec::from_slice(&region.centre).map_err(|_| {
            ExportError::BadOption(format!(
                "region {} has {} components, more than a blob holds",
                region.name,
                region.centre.len()
            ))
        })?,
        radius: region.radius,
    })
}

fn blob_head(head: &Head) -> Result<BlobHead> {
    Ok(match *head {
        Head::Reach => BlobHead::Reach,
        Head::Sup => BlobHead::Sup,
        Head::Inf => BlobHead::Inf,
        Head::Region(name) => BlobHead::Region(
            u8::try_from(name)
                .ok()
                .filter(u8::is_ascii_uppercase)
                .ok_or_else(|| {
                    ExportError::BadOption(format!("head region {name:?} is not A-Z"))
                })?,
        ),
    })
}

impl Plan {
    /// The blob's controller section.
    fn controller_spec(&self) -> Result<ControllerSpec> {
        Ok(match &self.controller {
            ControllerPlan::Wvf { heads, tau } => ControllerSpec::Wvf(WvfSpec {
                q: networks::Q.into(),
                heads: heads.iter().map(blob_head).collect::<Result<_>>()?,
                behaviour: tau.map(|tau| (networks::BEHAVIOUR.to_string(), tau)),
            }),
            ControllerPlan::Dvf {
                prediction,
                uses_goal,
                samples,
                behaviour_goals,
                position_low,
                position_high,
                explore,
                learned_reward,
            } => ControllerSpec::Dvf(DvfSpec {
                condition: networks::CONDITION.into(),
                timestep: networks::TIMESTEP.into(),
                denoiser: networks::DENOISER.into(),
                prediction: blob_prediction(*prediction),
                uses_goal: *uses_goal,
                reward: learned_reward.then(|| networks::REWARD.to_string()),
                samples: *samples,
                behaviour_goals: *behaviour_goals,
                context: CONTEXT_STATES as u8,
                position_low: position_low.clone(),
                position_high: position_high.clone(),
                explore: *explore,
            }),
        })
    }

    /// The blob in `mode`.
    pub(crate) fn build(&self, mode: Mode, calibration: Option<&[Calibration]>) -> Result<Vec<u8>> {
        self.build_graphs(&self.graphs, mode, calibration)
    }

    /// The f32 blob with every dense layer's weights rounded to `bits` bits.
    fn build_rounded(&self, bits: u32) -> Result<Vec<u8>> {
        let graphs: Vec<Graph> = self
            .graphs
            .iter()
            .map(|g| g.with_rounded_weights(bits))
            .collect();
        self.build_graphs(&graphs, Mode::F32, None)
    }

    fn build_graphs(
        &self,
        graphs: &[Graph],
        mode: Mode,
        calibration: Option<&[Calibration]>,
    ) -> Result<Vec<u8>> {
        let mut builder = BlobBuilder::new(self.metadata.clone());
        for (i, graph) in graphs.iter().enumerate() {
            let network = lower(graph, mode, calibration.and_then(|c| c.get(i)))?;
            builder = builder.network(network);
        }
        let schedule: Vec<SchedulePair> = self
            .schedule
            .iter()
            .map(|s| SchedulePair {
                timestep: s.timestep as u16,
                abar_t: s.abar,
                abar_prev: s.abar_prev,
            })
            .collect();
        let regions = self
            .regions
            .iter()
            .map(blob_region)
            .collect::<Result<Vec<_>>>()?;
        let actions: Vec<f32> = self.actions.iter().flatten().copied().collect();
        let goals: Vec<f32> = self.goals.iter().flatten().copied().collect();
        Ok(builder
            .controller(self.controller_spec()?)
            .schedule(&schedule)
            .actions(&actions)
            .goals(&goals)
            .regions(&regions)
            .build()?)
    }
}

/// Exports `source` as `options` say. `dataset` (the training data) gives the
/// calibration and held-out states, and a DVF's regions; without it, `w8a8` is
/// refused and the report uses states drawn from the checkpoint's normaliser.
pub fn export(
    source: &Source,
    dataset: Option<&Dataset>,
    options: &ExportOptions,
) -> Result<Exported> {
    if options.mode == Mode::W8A8 && dataset.is_none() {
        return Err(ExportError::NoCalibration);
    }
    if let Some(data) = dataset {
        Widths::of(source).check(data)?;
    }
    if let Some(bits) = options
        .precision_bits
        .iter()
        .find(|b| !PRECISION_BITS.contains(b))
    {
        return Err(ExportError::BadOption(format!(
            "precision sweep: {bits}-bit weights; widths from {} to {} bits",
            PRECISION_BITS.start(),
            PRECISION_BITS.end()
        )));
    }
    let probes = match (dataset, source) {
        (Some(data), _) => Probes::from_dataset(data, options.probes),
        (None, Source::Wvf(wvf)) => {
            let n = &wvf.info.normaliser;
            let statistics = (&n.mean[..], &n.std[..]);
            let table = &wvf.info.action_table;
            Probes::synthetic(statistics, &n.goal_in_observation, table, options.probes, 3)
        }
        (None, Source::Dvf(dvf)) => {
            let n = &dvf.model.normaliser;
            let statistics = (&n.obs_mean[..], &n.obs_std[..]);
            let table = &dvf.model.action_table;
            Probes::synthetic(statistics, &n.goal_in_observation, table, options.probes, 3)
        }
    };
    let plan = match source {
        Source::Wvf(wvf) => wvf_plan(wvf, &probes, options)?,
        Source::Dvf(dvf) => {
            let regions = dataset.map(|d| d.meta.regions.clone()).unwrap_or_default();
            dvf_plan(dvf, &probes, regions, options)?
        }
    };
    // w8a8 needs activation ranges; w8 needs moments only to round against them.
    let calibrated = match options.mode {
        Mode::F32 => false,
        Mode::W8 => options.rounding == WeightRounding::Compensated,
        Mode::W8A8 => true,
    };
    let calibration = (calibrated && dataset.is_some())
        .then(|| calibrate(&plan.graphs, &plan.calibration, options.rounding));
    let blob = plan.build(options.mode, calibration.as_deref())?;
    let reference = plan.build(Mode::F32, None)?;
    let (networks, golden, scratch_bytes, agreement, precision) = {
        let model = Model::from_bytes(&blob)?;
        let reference_model = Model::from_bytes(&reference)?;
        let networks = compare_networks(&plan, &model, &reference_model)?;
        let golden = GoldenVectors::record(&blob, &model, &plan.held_out, options.golden_cases)?;
        let states = spread(probes.held_out.clone(), options.agreement_states);
        let (agreement, precision) = if options.agreement_states > 0 {
            let (agreement, precision) =
                agreement_and_precision(&plan, &model, &reference_model, &states, options)?;
            (Some(agreement), precision)
        } else {
            (None, None)
        };
        (
            networks,
            golden,
            required_scratch(&model)?,
            agreement,
            precision,
        )
    };
    let report = ExportReport {
        kind: source.kind().into(),
        mode: options.mode,
        blob_bytes: blob.len(),
        scratch_bytes,
        goals: plan.goals.len(),
        sampler_steps: plan.schedule.len(),
        held_out: probes.origin.clone(),
        calibration: calibration
            .is_some()
            .then(|| "even-numbered episodes of the dataset".to_string()),
        weight_rounding: match (options.mode, &calibration) {
            (Mode::F32, _) => None,
            (_, Some(_)) => Some(options.rounding),
            (_, None) => Some(WeightRounding::Nearest),
        },
        weights_on_int8_grid: plan.graphs.iter().all(|g| g.weights_on_grid(8)),
        networks,
        agreement,
        precision,
    };
    Ok(Exported {
        blob,
        reference,
        report,
        golden,
    })
}

/// The chosen-action agreement of `model` with the f32 `reference`, and, when
/// `options.precision_bits` asks for widths, that of f32 blobs whose weights
/// are rounded to each (activations in f32): how many weight bits the model's
/// decisions need, beside what int8 gives. The reference decides once for all.
fn agreement_and_precision(
    plan: &Plan,
    model: &Model<'_>,
    reference: &Model<'_>,
    states: &[Probe],
    options: &ExportOptions,
) -> Result<(Agreement, Option<Vec<PrecisionRow>>)> {
    let blobs: Vec<Vec<u8>> = options
        .precision_bits
        .iter()
        .map(|&bits| plan.build_rounded(bits))
        .collect::<Result<_>>()?;
    let rounded: Vec<Model<'_>> = blobs
        .iter()
        .map(|blob| Model::from_bytes(blob))
        .collect::<std::result::Result<_, _>>()?;
    let mut models = vec![model];
    models.extend(&rounded);
    let mut agreements = agreements(&models, reference, states, DvfReward::Dense)?.into_iter();
    let agreement = agreements
        .next()
        .ok_or(ExportError::Internal("no agreement"))?;
    let precision = (!options.precision_bits.is_empty()).then(|| {
        options
            .precision_bits
            .iter()
            .zip(agreements)
            .map(|(&bits, a)| PrecisionRow {
                weight_bits: bits,
                agreed: a.agreed,
                decisions: a.decisions,
                regret: a.regret,
                forbidden: a.forbidden,
            })
            .collect()
    });
    Ok((agreement, precision))
}
