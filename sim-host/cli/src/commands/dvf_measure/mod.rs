//! `microvalue dvf measure`: what few sampling steps cost. Occupancy quality (energy distance
//! to the futures of simulator rollouts from the exact same state) and value accuracy
//! (Spearman, relative RMSE of Q against the rollouts' discounted returns) for the DDIM
//! sampler at K in {1, 2, 4, 8} and 100-step ancestral sampling, N in {4, 8, 16}, beside the
//! value accuracy of N draws of the rollouts' own occupancy (independent, and on a Latin
//! hypercube); a markdown table, a CSV of every probe's values and a PNG of sampled beside
//! rollout futures.
//!
//! * [`accuracy`]: probes, their rollouts' values, and the measurement itself;
//! * [`metrics`]: energy distance, Spearman correlation, relative RMSE.
pub mod accuracy;
pub mod metrics;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use microvalue_model::dataset::Dataset;
use microvalue_model::dvf::condition::CONTEXT_STATES;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::dvf::reward::Reward;
use microvalue_model::dvf::sampler::Sampler;
use microvalue_model::widths::{fixed, GOAL_DIM, OBS_DIM, WIDTHS};
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use microvalue_sim::collect::{collection_task, episode_seeds};
use microvalue_sim::env::{Action, EnvConfig, Observation, ReachEnv, SimState};
use microvalue_sim::policy::{action_table, BehaviourKind, Policy, TaskSpec};
use microvalue_sim::scenario::Scenario;

use crate::plot;
use accuracy::{measure, Measurement, Probe, Rollout};

/// Measure a trained DVF against simulator rollouts of the behaviour.
#[derive(Args, Debug)]
pub struct MeasureArgs {
    /// DVF checkpoint directory (`microvalue train dvf --out`).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// The training dataset (for its scenario and behaviour).
    #[arg(long)]
    pub data: PathBuf,
    /// States to probe (each with several actions).
    #[arg(long, default_value_t = 32)]
    pub states: usize,
    /// Actions per state: the behaviour's own and random table entries.
    #[arg(long, default_value_t = 3)]
    pub actions: usize,
    /// Rollouts of the behaviour from each restored state.
    #[arg(long, default_value_t = 64)]
    pub rollouts: usize,
    /// Samples per Q estimate (N) to measure, comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = [4, 8, 16])]
    pub samples: Vec<usize>,
    /// Independent sampler seed sets per Q estimate; each accuracy is their mean.
    #[arg(long, default_value_t = 8)]
    pub repeats: usize,
    /// Seed of the probe episodes (far from the collection seeds).
    #[arg(long, default_value_t = 7_000_000)]
    pub seed: u64,
    /// Hide the behaviour's goal from the model (the goal-marginal occupancy), to measure
    /// what knowing it is worth.
    #[arg(long)]
    pub hide_goal: bool,
    /// Where to write `dvf-measure.md`, `dvf-probe-values.csv` and `dvf-futures.png`.
    #[arg(long, default_value = "docs/measurements")]
    pub out: PathBuf,
}

/// The sampler step counts measured: every K a blob can carry up to 8, in powers of two.
const SAMPLING_STEPS: [usize; 4] = [1, 2, 4, 8];
/// Model and rollout samples per energy distance.
const OCCUPANCY_SAMPLES: usize = 64;

/// A state to probe: the simulator state, the observations up to it, and the actions to try.
struct ProbeState {
    state: SimState,
    history: Vec<[f32; OBS_DIM]>,
    goal: [f32; GOAL_DIM],
    actions: Vec<Action>,
}

fn behaviour(dataset: &Dataset) -> anyhow::Result<BehaviourKind> {
    let name = &dataset.meta.behaviour;
    BehaviourKind::by_name(name)
        .ok_or_else(|| anyhow::anyhow!("dataset behaviour {name:?} is no built-in controller"))
}

fn scenario(dataset: &Dataset) -> Scenario {
    if dataset.meta.regions.is_empty() {
        Scenario::Reach
    } else {
        Scenario::Regions(dataset.meta.regions.clone())
    }
}

/// Runs the behaviour for a random number of steps of a fresh episode and keeps that state.
fn probe_state(
    env: &mut ReachEnv,
    kind: BehaviourKind,
    task: &TaskSpec,
    seed: u64,
    index: u64,
    actions: usize,
) -> Option<ProbeState> {
    let (env_seed, controller_seed) = episode_seeds(seed, index);
    let mut rng = ChaCha8Rng::seed_from_u64(controller_seed ^ 0xD1F);
    let mut behaviour = kind.build();
    behaviour.reset(controller_seed);
    let mut obs = env.reset(env_seed);
    let mut history = vec![obs.observation];
    for _ in 0..rng.random_range(0..12) {
        let step = env.step(behaviour.act(&obs, task));
        if step.terminated || step.truncated {
            return None;
        }
        obs = step.observation;
        history.push(obs.observation);
    }
    let keep = history.len().saturating_sub(CONTEXT_STATES + 1);
    let table = action_table();
    let mut chosen = vec![behaviour.act(&obs, task)];
    while chosen.len() < actions {
        chosen.push(table[rng.random_range(0..table.len())]);
    }
    Some(ProbeState {
        state: env.state(),
        history: history.split_off(keep),
        goal: obs.desired_goal,
        actions: chosen,
    })
}

/// One rollout: restore, take `action`, then follow a fresh behaviour until the episode ends.
fn rollout(
    env: &mut ReachEnv,
    kind: BehaviourKind,
    task: &TaskSpec,
    state: &SimState,
    action: Action,
    seed: u64,
) -> Rollout {
    env.restore(state);
    let mut behaviour = kind.build();
    behaviour.reset(seed);
    let mut positions = Vec::new();
    let mut action = action;
    loop {
        let step = env.step(action);
        positions.push(step.observation.achieved_goal);
        if step.terminated || step.truncated {
            return Rollout {
                positions,
                terminated: step.terminated,
            };
        }
        let obs: Observation = step.observation;
        action = behaviour.act(&obs, task);
    }
}

fn probes(dataset: &Dataset, args: &MeasureArgs) -> anyhow::Result<Vec<Probe>> {
    let kind = behaviour(dataset)?;
    let scenario = scenario(dataset);
    let task = collection_task(&scenario);
    let mut env = ReachEnv::new(EnvConfig::default(), scenario.clone());
    let mut states = Vec::with_capacity(args.states);
    let mut index = 0;
    while states.len() < args.states {
        if let Some(p) = probe_state(&mut env, kind, &task, args.seed, index, args.actions) {
            states.push(p);
        }
        index += 1;
        anyhow::ensure!(
            index < 100 * args.states as u64 + 100,
            "episodes keep ending before a probe state"
        );
    }
    let jobs: Vec<(usize, usize)> = (0..states.len())
        .flat_map(|s| (0..args.actions).map(move |a| (s, a)))
        .collect();
    Ok(jobs
        .par_iter()
        .map_init(
            || ReachEnv::new(EnvConfig::default(), scenario.clone()),
            |env, &(s, a)| {
                let p = &states[s];
                let rollouts = (0..args.rollouts)
                    .map(|r| {
                        rollout(
                            env,
                            kind,
                            &task,
                            &p.state,
                            p.actions[a],
                            episode_seeds(args.seed ^ 0xA5A5, (s * 1000 + a * 100 + r) as u64).1,
                        )
                    })
                    .collect();
                Probe {
                    history: p.history.clone(),
                    action: p.actions[a],
                    goal: (!args.hide_goal).then_some(p.goal),
                    rewards: vec![
                        Reward::GoalDistance {
                            goal: p.goal.to_vec(),
                        },
                        Reward::GoalReached {
                            goal: p.goal.to_vec(),
                            radius: dataset.meta.success_distance,
                        },
                    ],
                    rollouts,
                }
            },
        )
        .collect())
}

/// Runs the measurement and writes the table and the figure.
pub fn run(args: &MeasureArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        !args.samples.is_empty() && !args.samples.contains(&0),
        "--samples needs at least one count, each at least 1"
    );
    anyhow::ensure!(args.repeats > 0, "--repeats must be at least 1");
    let dataset = Dataset::read(&args.data)?;
    dataset
        .meta
        .require_widths("the Panda simulation", WIDTHS)?;
    let model = DvfModel::load(&args.checkpoint)?;
    let probes = probes(&dataset, args)?;
    let mut samplers: Vec<Sampler> = SAMPLING_STEPS
        .iter()
        .map(|&k| model.ddim(k))
        .collect::<Result<_, _>>()?;
    samplers.push(model.ancestral());
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let measurement = measure(
        &model,
        &probes,
        &samplers,
        (&args.samples, args.repeats),
        OCCUPANCY_SAMPLES,
        &mut rng,
    )?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let table = table(&measurement, probes.len(), args);
    let md = args.out.join("dvf-measure.md");
    let command: Vec<String> = std::env::args().skip(1).collect();
    let header = format!("Written by `microvalue {}`.\n\n", command.join(" "));
    super::write_atomically(&md, format!("{header}{table}").as_bytes())?;
    let csv = args.out.join("dvf-probe-values.csv");
    super::write_atomically(
        &csv,
        probe_values(&measurement, &probes, args.actions).as_bytes(),
    )?;
    let png = args.out.join("dvf-futures.png");
    plot_futures(&model, &probes, &samplers[2], &png)?;
    print!("{table}");
    println!(
        "wrote {}, {} and {}",
        md.display(),
        csv.display(),
        png.display()
    );
    Ok(())
}

/// One CSV row per sampler, N and probe: the rollout values beside the model's (the mean
/// over the sampler seed sets; in the `exact (...)` rows, that of the N-draw estimate from
/// the rollouts' own occupancy), with the tool's distance to the goal at the probe state, to
/// see which probes a model misvalues.
fn probe_values(m: &Measurement, probes: &[Probe], actions: usize) -> String {
    let mut s = String::from(
        "sampler,samples,probe,state,action,distance_to_goal_m,rollout_dense,model_dense,rollout_sparse,model_sparse\n",
    );
    let distances: Vec<f32> = probes
        .iter()
        .map(
            |probe| match (probe.history.last(), probe.rewards.first()) {
                (Some(o), Some(Reward::GoalDistance { goal })) => (0..GOAL_DIM)
                    .map(|d| (o[d] - goal[d]).powi(2))
                    .sum::<f32>()
                    .sqrt(),
                _ => f32::NAN,
            },
        )
        .collect();
    for pair in m.accuracy.chunks(2) {
        let (dense, sparse) = (&pair[0], &pair[1]);
        for (i, distance) in distances.iter().enumerate() {
            let _ = writeln!(
                s,
                "{},{},{i},{},{},{distance:.4},{:.4},{:.4},{:.4},{:.4}",
                dense.sampler,
                dense.samples,
                i / actions.max(1),
                i % actions.max(1),
                m.truth[0][i],
                dense.values[i],
                m.truth[1][i],
                sparse.values[i]
            );
        }
    }
    s
}

fn table(m: &Measurement, probes: usize, args: &MeasureArgs) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{probes} probes ({} states x {} actions), {} rollouts each, {OCCUPANCY_SAMPLES} samples per energy distance.\n",
        args.states, args.actions, args.rollouts
    );
    if let [dense, sparse] = m.split_half_spearman[..] {
        let _ = writeln!(
            s,
            "Split-half Spearman of the rollouts themselves (even against odd rollouts, {} each): dense {dense:.3}, sparse {sparse:.3}.\n",
            args.rollouts / 2
        );
    }
    let _ = writeln!(s, "| sampler | energy distance (m) |\n|---|---|");
    for row in &m.quality {
        let _ = writeln!(s, "| {} | {:.4} |", row.sampler, row.energy_distance);
    }
    let _ = writeln!(
        s,
        "\nValue accuracy: mean over {} sampler seed sets (Spearman ± its standard deviation over them).\n",
        args.repeats
    );
    let _ = writeln!(
        s,
        "| sampler | N | Spearman dense | rel. RMSE dense | Spearman sparse | rel. RMSE sparse |\n|---|---|---|---|---|---|"
    );
    for pair in m.accuracy.chunks(2) {
        let (dense, sparse) = (&pair[0], &pair[1]);
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} ± {:.3} | {:.3} | {:.3} ± {:.3} | {:.3} |",
            dense.sampler,
            dense.samples,
            dense.spearman,
            dense.spearman_sd,
            dense.relative_rmse,
            sparse.spearman,
            sparse.spearman_sd,
            sparse.relative_rmse
        );
    }
    s
}

/// Top (x-y) and side (x-z) views of four probes: futures of the rollouts' own discounted
/// occupancy in blue, the model's sampled futures in red, the tool's position in black, the
/// reward's goal in green; axes in metres over the dataset's goal bounds.
fn plot_futures(
    model: &DvfModel,
    probes: &[Probe],
    sampler: &Sampler,
    path: &Path,
) -> anyhow::Result<()> {
    const FUTURES: usize = 256;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let step = (probes.len() / 4).max(1);
    let mut shown = Vec::new();
    for (col, (index, probe)) in probes.iter().enumerate().step_by(step).take(4).enumerate() {
        let samples = accuracy::panda_points(model.sample_futures(
            sampler,
            &probe.history,
            &probe.action,
            probe.goal.as_ref().map(|g| &g[..]),
            FUTURES,
            col as u64,
        )?);
        let truth: Vec<[f32; 3]> = (0..FUTURES)
            .map(|i| probe.rollouts[i % probe.rollouts.len()].sample(model.gamma, &mut rng))
            .collect();
        let here = probe.history[probe.history.len() - 1];
        let goal = match &probe.rewards[0] {
            Reward::GoalDistance { goal } => fixed(goal),
            _ => [here[0], here[1], here[2]],
        };
        shown.push((index, samples, truth, [here[0], here[1], here[2]], goal));
    }
    plot::render(path, (1400, 780), |root| {
        let (top, grid) = root.split_vertically(74);
        top.draw_text(
            &format!(
                "DVF futures per probe: {FUTURES} from the rollouts' discounted occupancy, \
                 {FUTURES} sampled by the model ({} DDIM steps)",
                sampler.passes()
            ),
            &plot::text(20),
            (16, 10),
        )?;
        let legend = [
            (RGBColor(40, 90, 200), "rollout futures (the truth)"),
            (RED, "model samples"),
            (BLACK, "tool now"),
            (RGBColor(0, 150, 60), "goal of the reward"),
        ];
        let mut x = 16;
        for (colour, label) in legend {
            top.draw(&Circle::new((x + 6, 52), 6, colour.filled()))?;
            top.draw_text(
                label,
                &plot::anchored(plot::text(14), HPos::Left),
                (x + 18, 52),
            )?;
            x += 40 + 8 * label.len() as i32;
        }
        let panels = grid.split_evenly((2, 4));
        for (col, (index, samples, truth, here, goal)) in shown.iter().enumerate() {
            for (row, (a, b, view)) in [(0usize, 1usize, "top view"), (0, 2, "side view")]
                .into_iter()
                .enumerate()
            {
                let area = &panels[row * 4 + col];
                let (x_range, y_range) = view_window(
                    truth.iter().chain(samples.iter()).chain([here, goal]),
                    (a, b),
                );
                let mut chart = ChartBuilder::on(area)
                    .caption(format!("probe {index}: {view}"), plot::text(14))
                    .margin(6)
                    .x_label_area_size(34)
                    .y_label_area_size(48)
                    .build_cartesian_2d(x_range, y_range)?;
                chart
                    .configure_mesh()
                    .x_labels(5)
                    .y_labels(5)
                    .x_label_formatter(&metres)
                    .y_label_formatter(&metres)
                    .x_desc(AXES[a])
                    .y_desc(AXES[b])
                    .label_style(plot::text(11))
                    .axis_desc_style(plot::text(12))
                    .light_line_style(TRANSPARENT)
                    .bold_line_style(BLACK.mix(0.1))
                    .draw()?;
                let dot = |p: &[f32; 3], colour: RGBColor| {
                    Circle::new((p[a], p[b]), 2, colour.mix(0.35).filled())
                };
                // The model's samples first, so the truth stays visible where they overlap.
                chart.draw_series(samples.iter().map(|p| dot(p, legend[1].0)))?;
                chart.draw_series(truth.iter().map(|p| dot(p, legend[0].0)))?;
                chart.draw_series([
                    Circle::new((here[a], here[b]), 5, BLACK.filled()),
                    Circle::new((goal[a], goal[b]), 5, legend[3].0.filled()),
                ])?;
            }
        }
        Ok(())
    })
}

/// Axis titles of the goal space's coordinates.
const AXES: [&str; 3] = ["x (m)", "y (m)", "z (m)"];

/// The window of one view, coordinates `a` and `b` of `points`: their extent with a margin of a
/// tenth of it (at least 2 cm), both axes as wide as the wider, so that distances read alike.
fn view_window<'p>(
    points: impl Iterator<Item = &'p [f32; 3]> + Clone,
    (a, b): (usize, usize),
) -> (std::ops::Range<f32>, std::ops::Range<f32>) {
    let extent = |k: usize| {
        let (lo, hi) = points
            .clone()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[k]), hi.max(p[k]))
            });
        ((lo + hi) / 2.0, hi - lo)
    };
    let ((ca, wa), (cb, wb)) = (extent(a), extent(b));
    let half = (wa.max(wb) * 1.2 / 2.0).max(0.02);
    (ca - half..ca + half, cb - half..cb + half)
}

/// A tick label in metres, two decimals, without a sign on zero.
fn metres(v: &f32) -> String {
    let v = if v.abs() < 0.005 { 0.0 } else { *v };
    format!("{v:.2}")
}
