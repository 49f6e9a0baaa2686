//! `microvalue sweep`: the WVF paper's data-size experiment. Success rate against the number of
//! noisy transitions for each offline learner, over several training seeds, as a table
//! (markdown and JSON) and a PNG plot with error bars.
//!
//! Every run keeps its checkpoint and its result under `--out`, each written atomically, so a
//! killed sweep started again with the same options continues where it stopped: finished runs
//! are read back, a half-trained one resumes from its last checkpoint.
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::write_atomically;
use anyhow::{bail, Context};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use microvalue_model::dataset::Dataset;
use microvalue_model::wvf::Algo;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;
use serde::{Deserialize, Serialize};

use crate::commands::train_wvf::{self, TrainWvfArgs};
use crate::plot;
use microvalue_sim::collect::collect;
use microvalue_sim::env::EnvConfig;
use microvalue_sim::policy::BehaviourKind;
use microvalue_sim::scenario::Scenario;

/// Options of `microvalue sweep`.
#[derive(Args, Debug, Clone)]
pub struct SweepArgs {
    /// Output directory: data, one directory per run, sweep.md, sweep.json, sweep.png.
    #[arg(long, default_value = "sweep-out")]
    pub out: PathBuf,
    /// Dataset to draw the subsets from (its first episodes); without it, reach episodes of
    /// the noisy behaviour are collected into OUT/data.mvd (reused when it exists).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Episodes to collect when --data is absent (enough for the largest size).
    #[arg(long, default_value_t = 14_000)]
    pub episodes: u64,
    /// Seed of the collection when --data is absent.
    #[arg(long, default_value_t = 1)]
    pub data_seed: u64,
    /// Dataset sizes in transitions: each subset is the longest prefix of whole episodes
    /// with at most this many transitions.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1000,3000,10000,30000,100000"
    )]
    pub sizes: Vec<usize>,
    /// Learners: `dqn`, `bcq-TAU` (discrete BCQ with threshold TAU) and `cbcq`.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "dqn,bcq-0.3,bcq-0.5,cbcq"
    )]
    pub learners: Vec<LearnerSpec>,
    /// Training seeds per learner and size (seeds 0, 1, ...).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Optimisation steps of every run.
    #[arg(long, default_value_t = 4000)]
    pub steps: u64,
    /// Evaluation episodes of every run (reach), or per task (regions).
    #[arg(long, default_value_t = 200)]
    pub eval_episodes: u64,
    /// Seed of the evaluation episodes; keep it apart from the collection seed.
    #[arg(long, default_value_t = 1_000_003)]
    pub eval_seed: u64,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// One learner of the sweep: an algorithm and, for discrete BCQ, its threshold.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearnerSpec {
    /// The algorithm.
    pub algo: Algo,
    /// Discrete BCQ's tau.
    pub bcq_tau: Option<f32>,
}

impl LearnerSpec {
    /// The name used on the command line, in tables and in run directories.
    pub fn name(&self) -> String {
        match self.bcq_tau {
            Some(tau) => format!("bcq-{tau}"),
            None => self.algo.to_string(),
        }
    }
}

impl std::str::FromStr for LearnerSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.split_once('-') {
            Some(("bcq", tau)) => {
                let tau: f32 = tau.parse().map_err(|_| {
                    format!("{s:?}: bcq's threshold must be a number, e.g. bcq-0.3")
                })?;
                if !(0.0..=1.0).contains(&tau) {
                    return Err(format!("{s:?}: bcq's threshold must lie in [0, 1]"));
                }
                Ok(LearnerSpec {
                    algo: Algo::Bcq,
                    bcq_tau: Some(tau),
                })
            }
            None if s == "dqn" || s == "cbcq" => Ok(LearnerSpec {
                algo: s
                    .parse()
                    .map_err(|e: microvalue_model::ModelError| e.to_string())?,
                bcq_tau: None,
            }),
            _ => Err(format!("unknown learner {s:?}: use dqn, bcq-TAU or cbcq")),
        }
    }
}

/// The measured outcome of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Learner name.
    pub learner: String,
    /// Requested dataset size.
    pub size: usize,
    /// Transitions actually used (whole episodes, at most `size`).
    pub transitions: usize,
    /// Training seed.
    pub seed: u64,
    /// Successes per evaluated task, in order (one for reach).
    pub successes: Vec<(String, u64)>,
    /// Evaluation episodes per task.
    pub episodes: u64,
    /// Training seconds.
    pub train_seconds: f64,
}

impl RunResult {
    /// Success rate over every evaluated task.
    pub fn success_rate(&self) -> f64 {
        let total: u64 = self.successes.iter().map(|(_, s)| s).sum();
        total as f64 / (self.episodes * self.successes.len().max(1) as u64) as f64
    }
}

/// Mean and sample standard deviation of the seeds' success rates of one learner and size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Learner name.
    pub learner: String,
    /// Requested dataset size.
    pub size: usize,
    /// Mean success rate over seeds.
    pub mean: f64,
    /// Sample standard deviation over seeds (0 for one seed).
    pub std: f64,
    /// The seeds' success rates.
    pub rates: Vec<f64>,
}

/// Runs `microvalue sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    if args.sizes.is_empty() || args.learners.is_empty() || args.seeds == 0 {
        bail!("the sweep needs at least one size, one learner and one seed");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let started = Instant::now();
    let dataset = sweep_data(args)?;
    let largest = *args.sizes.iter().max().unwrap_or(&0);
    if dataset.transitions() < largest {
        bail!(
            "the data has {} transitions, fewer than the largest size {largest}: collect more episodes",
            dataset.transitions()
        );
    }
    let total = (args.sizes.len() * args.learners.len()) as u64 * args.seeds;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "sweep [{elapsed_precise}] {wide_bar} {pos}/{len} runs  {msg}  eta {eta}",
        )
        .context("progress bar template")?,
    );
    let mut results = Vec::new();
    for &size in &args.sizes {
        let subset = prefix(&dataset, size);
        for learner in &args.learners {
            for seed in 0..args.seeds {
                let name = format!("{}-{size}-s{seed}", learner.name());
                bar.set_message(name.clone());
                results.push(run_one(args, &subset, *learner, size, seed, &name)?);
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();
    let cells = cells(&results, args);
    let markdown = table(&cells, args);
    write_atomically(&args.out.join("sweep.md"), markdown.as_bytes())?;
    let json = serde_json::json!({ "cells": cells, "runs": results });
    write_atomically(
        &args.out.join("sweep.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    plot(&cells, args, &args.out.join("sweep.png"))?;
    print!("{markdown}");
    println!(
        "wrote {0}/sweep.md, {0}/sweep.json and {0}/sweep.png in {1:.1} min",
        args.out.display(),
        started.elapsed().as_secs_f64() / 60.0
    );
    Ok(())
}

/// The dataset of the sweep: `--data`, or noisy reach episodes collected once into the output
/// directory.
fn sweep_data(args: &SweepArgs) -> anyhow::Result<Dataset> {
    let path = args
        .data
        .clone()
        .unwrap_or_else(|| args.out.join("data.mvd"));
    if path.exists() {
        return Ok(Dataset::read(&path)?);
    }
    if args.data.is_some() {
        bail!("{} does not exist", path.display());
    }
    let dataset = noisy_reach_data(args.episodes, args.data_seed);
    dataset
        .write(&path)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(dataset)
}

/// `episodes` reach episodes of the noisy behaviour, collection seed `seed`.
pub fn noisy_reach_data(episodes: u64, seed: u64) -> Dataset {
    let kind = BehaviourKind::Noisy;
    collect(
        &EnvConfig::default(),
        &Scenario::Reach,
        kind.name(),
        || kind.build(),
        episodes,
        seed,
        &|| {},
    )
}

/// The longest prefix of whole episodes of `dataset` with at most `size` transitions.
pub fn prefix(dataset: &Dataset, size: usize) -> Dataset {
    let mut used = 0;
    let episodes = dataset
        .episodes
        .iter()
        .take_while(|e| {
            used += e.steps.len();
            used <= size
        })
        .cloned()
        .collect();
    Dataset {
        meta: dataset.meta.clone(),
        episodes,
    }
}

/// Trains and evaluates one run, or reads its result back when an earlier sweep finished it.
fn run_one(
    args: &SweepArgs,
    data: &Dataset,
    learner: LearnerSpec,
    size: usize,
    seed: u64,
    name: &str,
) -> anyhow::Result<RunResult> {
    let dir = args.out.join("runs").join(name);
    let result_path = dir.join("result.json");
    if let Ok(text) = std::fs::read_to_string(&result_path) {
        let result: RunResult = serde_json::from_str(&text)
            .with_context(|| format!("reading {}", result_path.display()))?;
        if result.episodes == args.eval_episodes {
            return Ok(result);
        }
    }
    let checkpoint = dir.join("checkpoint");
    let train_args = TrainWvfArgs {
        algo: learner.algo,
        seed,
        steps: args.steps,
        resume: true,
        checkpoint_every: args.steps.div_ceil(4).max(1),
        quiet: true,
        bcq_tau: learner.bcq_tau.unwrap_or(TrainWvfArgs::DEFAULT_BCQ_TAU),
        ..TrainWvfArgs::defaults(learner.algo, PathBuf::new(), checkpoint.clone())
    };
    let report = train_wvf::train(data, &train_args)?;
    let successes = train_wvf::evaluate_checkpoint(
        &checkpoint,
        train_wvf::DEFAULT_REGION_TASKS,
        args.eval_episodes,
        args.eval_seed,
    )?;
    let result = RunResult {
        learner: learner.name(),
        size,
        transitions: data.transitions(),
        seed,
        successes,
        episodes: args.eval_episodes,
        train_seconds: report.manifest.train_seconds,
    };
    write_atomically(&result_path, serde_json::to_string(&result)?.as_bytes())?;
    Ok(result)
}

/// Mean and spread over seeds, one cell per learner and size.
fn cells(results: &[RunResult], args: &SweepArgs) -> Vec<Cell> {
    let mut cells = Vec::new();
    for learner in &args.learners {
        for &size in &args.sizes {
            let rates: Vec<f64> = results
                .iter()
                .filter(|r| r.learner == learner.name() && r.size == size)
                .map(RunResult::success_rate)
                .collect();
            let n = rates.len().max(1) as f64;
            let mean = rates.iter().sum::<f64>() / n;
            let std = if rates.len() > 1 {
                (rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            } else {
                0.0
            };
            cells.push(Cell {
                learner: learner.name(),
                size,
                mean,
                std,
                rates,
            });
        }
    }
    cells
}

/// The markdown table: one row per learner, one column per size, mean ± std in percent.
fn table(cells: &[Cell], args: &SweepArgs) -> String {
    let mut s = format!(
        "Success rate (%), mean ± std over {} training seeds, {} steps per run, {} evaluation episodes from seed {}.\n\n| learner |",
        args.seeds, args.steps, args.eval_episodes, args.eval_seed
    );
    for size in &args.sizes {
        s += &format!(" {size} |");
    }
    s += "\n|---|";
    s += &"---|".repeat(args.sizes.len());
    s += "\n";
    for learner in &args.learners {
        s += &format!("| {} |", learner.name());
        for c in cells.iter().filter(|c| c.learner == learner.name()) {
            s += &format!(" {:.1} ± {:.1} |", 100.0 * c.mean, 100.0 * c.std);
        }
        s += "\n";
    }
    s
}

/// Colours of the learners' lines, in `--learners` order.
pub const LINE_COLOURS: [RGBColor; 6] = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];

/// Success (y, 0 to 100%) against the dataset size (x, log scale), one line per learner with
/// mean ± std error bars over the training seeds, a title, axis labels and a legend.
fn plot(cells: &[Cell], args: &SweepArgs, path: &Path) -> anyhow::Result<()> {
    let xs: Vec<f64> = args
        .sizes
        .iter()
        .map(|&s| (s.max(1) as f64).log10())
        .collect();
    let lo = xs.iter().copied().fold(f64::INFINITY, f64::min) - 0.2;
    let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max) + 0.2;
    plot::render(path, (900, 560), |root| {
        let (top, chart_area) = root.split_vertically(56);
        top.draw_text("Success against dataset size", &plot::text(20), (16, 8))?;
        let subtitle = format!(
            "{} training seed{} (mean ± std), {} steps per run, {} evaluation episodes",
            args.seeds,
            if args.seeds == 1 { "" } else { "s" },
            args.steps,
            args.eval_episodes
        );
        top.draw_text(&subtitle, &plot::text(13), (16, 34))?;
        let mut chart = ChartBuilder::on(&chart_area)
            .margin_right(24)
            .margin_bottom(8)
            .margin_left(16)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(lo..hi, 0.0..100.0)?;
        // The x axis is labelled at the sweep's sizes themselves, below.
        chart
            .configure_mesh()
            .x_labels(0)
            .disable_x_mesh()
            .y_label_formatter(&|y| format!("{y:.0}%"))
            .x_desc("transitions in the dataset (log scale)")
            .y_desc("success rate")
            .label_style(plot::text(12))
            .axis_desc_style(plot::text(14))
            .light_line_style(BLACK.mix(0.05))
            .bold_line_style(BLACK.mix(0.15))
            .draw()?;
        for (&x, size) in xs.iter().zip(&args.sizes) {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, 0.0), (x, 100.0)],
                BLACK.mix(0.15),
            )))?;
            let (px, py) = chart.backend_coord(&(x, 0.0));
            root.draw_text(
                &size.to_string(),
                &plot::anchored(plot::text(12), HPos::Center),
                (px, py + 14),
            )?;
        }
        for (i, learner) in args.learners.iter().enumerate() {
            let colour = LINE_COLOURS[i % LINE_COLOURS.len()];
            // Small horizontal offsets keep overlapping error bars apart.
            let shift = (i as f64 - args.learners.len() as f64 / 2.0) * 0.015;
            let points: Vec<(f64, f64, f64)> = cells
                .iter()
                .filter(|c| c.learner == learner.name())
                .zip(&xs)
                .map(|(c, &x)| (x + shift, 100.0 * c.mean, 100.0 * c.std))
                .collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    points.iter().map(|&(x, m, _)| (x, m)).collect::<Vec<_>>(),
                    colour.stroke_width(2),
                )))?
                .label(learner.name())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            // Error bars: a vertical line from mean - std to mean + std with caps.
            let cap = 0.02;
            for &(x, m, s) in &points {
                let (low, high) = ((m - s).max(0.0), (m + s).min(100.0));
                for path in [
                    vec![(x, low), (x, high)],
                    vec![(x - cap, low), (x + cap, low)],
                    vec![(x - cap, high), (x + cap, high)],
                ] {
                    chart.draw_series(std::iter::once(PathElement::new(
                        path,
                        colour.stroke_width(2),
                    )))?;
                }
            }
            chart.draw_series(
                points
                    .iter()
                    .map(|&(x, m, _)| Circle::new((x, m), 4, colour.filled())),
            )?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font(plot::text(13))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .draw()?;
        Ok(())
    })
}
