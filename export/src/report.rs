//! What an export measured: sizes, and per network the difference from the f32
//! blob of the same model on held-out inputs, run by the runtime itself.
use std::fmt;

use microvalue_runtime::Model;
use serde::Serialize;

use crate::acting::{first_argmax, Agreement, Regret};
use crate::lower::Mode;
use crate::networks;
use crate::plan::{Cases, Plan};
use crate::quantise::WeightRounding;
use crate::Result;

/// One network of the exported blob against its f32 twin.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NetworkReport {
    /// The network's name.
    pub name: String,
    /// Input lengths, in port order.
    pub inputs: Vec<usize>,
    /// Output lengths, in port order.
    pub outputs: Vec<usize>,
    /// Ops in its sequence.
    pub ops: usize,
    /// Multiply-accumulates of one pass.
    pub macs: usize,
    /// Held-out cases compared.
    pub cases: usize,
    /// Largest |output - f32 output| over every case and output value.
    pub max_abs_diff: f32,
    /// Mean |output - f32 output|.
    pub mean_abs_diff: f32,
    /// For `q` (per head) and `behaviour`: how often the arg-max over actions is the f32 one.
    pub argmax_agreement: Option<f64>,
}

/// The report `microvalue export` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportReport {
    /// `wvf` or `dvf`.
    pub kind: String,
    /// The quantisation mode.
    pub mode: Mode,
    /// Size of the blob file.
    pub blob_bytes: usize,
    /// Scratch the blob's controller needs (`control::required_scratch`).
    pub scratch_bytes: usize,
    /// Goals in the blob's goal set.
    pub goals: usize,
    /// DDIM sampler steps (0 without a sampler).
    pub sampler_steps: usize,
    /// Where the held-out inputs came from.
    pub held_out: String,
    /// Where the calibration inputs came from (w8a8 activation ranges, weight rounding).
    pub calibration: Option<String>,
    /// How the int8 weights were rounded (none in f32).
    pub weight_rounding: Option<WeightRounding>,
    /// Whether every weight of the checkpoint is on the int8 grid already (trained with
    /// `--int8-steps`), so that the int8 weights are exactly the checkpoint's.
    pub weights_on_int8_grid: bool,
    /// Every network.
    pub networks: Vec<NetworkReport>,
    /// Chosen-action agreement of the controller with the f32 blob's.
    pub agreement: Option<Agreement>,
    /// The same agreement for f32 blobs whose weights are rounded to each width of
    /// `ExportOptions::precision_bits` (per channel, to nearest), activations in f32
    /// (`None` unless asked for: `microvalue export --precision-sweep`).
    pub precision: Option<Vec<PrecisionRow>>,
}

/// One weight width of the precision sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrecisionRow {
    /// Bits per weight (per-channel symmetric grid, rounded to nearest).
    pub weight_bits: u32,
    /// Decisions where the controller chose the f32 blob's action.
    pub agreed: usize,
    /// Decisions compared (those of [`Agreement`]).
    pub decisions: usize,
    /// What the differing decisions give up (see [`Agreement::regret`]).
    pub regret: Regret,
    /// Differing decisions whose choice the f32 blob's filter forbids.
    pub forbidden: usize,
}

/// Runs network `name` of `model` on one case, giving its outputs.
pub fn run_network(model: &Model<'_>, name: &str, case: &[Vec<f32>]) -> Result<Vec<Vec<f32>>> {
    let network = model.network(name)?;
    let mut scratch = vec![0u8; network.scratch_len()];
    let mut executor = network.executor(&mut scratch)?;
    for (port, values) in case.iter().enumerate() {
        executor.set_input(port, values)?;
    }
    executor.run()?;
    (0..network.output_count())
        .map(|port| {
            let mut out = vec![0.0; network.output_len(port)?];
            executor.read_output(port, &mut out)?;
            Ok(out)
        })
        .collect()
}

fn compare(
    name: &str,
    cases: &Cases,
    row: Option<usize>,
    model: &Model<'_>,
    reference: &Model<'_>,
) -> Result<NetworkReport> {
    let network = model.network(name)?;
    let (mut max, mut sum, mut count) = (0.0f32, 0.0f64, 0usize);
    let (mut rows, mut agreed) = (0usize, 0usize);
    for case in cases {
        let got = run_network(model, name, case)?;
        let want = run_network(reference, name, case)?;
        for (g, w) in got.iter().flatten().zip(want.iter().flatten()) {
            let diff = (g - w).abs();
            max = max.max(diff);
            sum += f64::from(diff);
            count += 1;
        }
        if let (Some(width), Some(g), Some(w)) = (row, got.first(), want.first()) {
            for (g, w) in g.chunks(width).zip(w.chunks(width)) {
                rows += 1;
                agreed += usize::from(first_argmax(g) == first_argmax(w));
            }
        }
    }
    Ok(NetworkReport {
        name: name.to_owned(),
        inputs: (0..network.input_count())
            .map(|i| network.input_len(i))
            .collect::<std::result::Result<_, _>>()?,
        outputs: (0..network.output_count())
            .map(|i| network.output_len(i))
            .collect::<std::result::Result<_, _>>()?,
        ops: network.op_count(),
        macs: 0,
        cases: cases.len(),
        max_abs_diff: max,
        mean_abs_diff: (sum / count.max(1) as f64) as f32,
        argmax_agreement: row.map(|_| agreed as f64 / rows.max(1) as f64),
    })
}

/// Every network of the plan, `model` against `reference` on the held-out cases.
pub(crate) fn compare_networks(
    plan: &Plan,
    model: &Model<'_>,
    reference: &Model<'_>,
) -> Result<Vec<NetworkReport>> {
    plan.graphs
        .iter()
        .zip(&plan.held_out)
        .map(|(graph, cases)| {
            let row = match graph.name.as_str() {
                networks::Q | networks::BEHAVIOUR => Some(plan.actions.len()),
                _ => None,
            };
            let mut report = compare(&graph.name, cases, row, model, reference)?;
            report.macs = graph.macs();
            Ok(report)
        })
        .collect()
}

impl fmt::Display for ExportReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} blob, mode {}: {} bytes, scratch {} bytes, {} goals, {} sampler steps",
            self.kind,
            self.mode.name(),
            self.blob_bytes,
            self.scratch_bytes,
            self.goals,
            self.sampler_steps
        )?;
        writeln!(f, "held-out inputs: {}", self.held_out)?;
        if let Some(calibration) = &self.calibration {
            writeln!(f, "calibration: {calibration}")?;
        }
        match self.weight_rounding {
            Some(_) if self.weights_on_int8_grid => writeln!(
                f,
                "int8 weights: exactly the checkpoint's (its weights are on the int8 grid, as --int8-steps trains them)"
            )?,
            Some(WeightRounding::Compensated) => {
                writeln!(f, "int8 weights: rounded against the calibration inputs")?
            }
            Some(WeightRounding::Nearest) => writeln!(f, "int8 weights: rounded to nearest")?,
            None => {}
        }
        writeln!(
            f,
            "{:<10} {:>14} {:>9} {:>5} {:>7} {:>12} {:>12} {:>9}",
            "network", "inputs", "outputs", "ops", "MACs", "max |diff|", "mean |diff|", "arg-max"
        )?;
        for n in &self.networks {
            let lens = |v: &[usize]| v.iter().map(usize::to_string).collect::<Vec<_>>().join("+");
            let agreement = n
                .argmax_agreement
                .map_or("-".to_string(), |a| format!("{:.2}%", 100.0 * a));
            writeln!(
                f,
                "{:<10} {:>14} {:>9} {:>5} {:>7} {:>12.3e} {:>12.3e} {:>9}",
                n.name,
                lens(&n.inputs),
                lens(&n.outputs),
                n.ops,
                n.macs,
                n.max_abs_diff,
                n.mean_abs_diff,
                agreement
            )?;
        }
        match &self.agreement {
            Some(a) => {
                write!(
                    f,
                    "chosen action agrees with f32: {}/{} = {:.2}% ({})",
                    a.agreed,
                    a.decisions,
                    100.0 * a.rate(),
                    a.over
                )?;
                if a.agreed < a.decisions {
                    write!(
                        f,
                        "\nwhere it differs, it gives up {:.1}% of the f32 values' spread on average, {:.1}% at most (choices the f32 filter forbids: {})",
                        100.0 * a.regret.mean,
                        100.0 * a.regret.max,
                        a.forbidden
                    )?;
                }
                match a.f32_other_noise_agreed {
                    Some(same) => write!(
                        f,
                        "\nf32 with other sampler noise agrees with itself: {same}/{} = {:.2}%",
                        a.decisions,
                        100.0 * same as f64 / a.decisions.max(1) as f64
                    ),
                    None => Ok(()),
                }?
            }
            None => write!(f, "chosen action agreement: not measured")?,
        }
        if let Some(rows) = &self.precision {
            let rows: Vec<String> = rows
                .iter()
                .map(|r| {
                    let rate = 100.0 * r.agreed as f64 / r.decisions.max(1) as f64;
                    format!(
                        "{} bits {}/{} = {rate:.2}%",
                        r.weight_bits, r.agreed, r.decisions
                    )
                })
                .collect();
            write!(
                f,
                "\nchosen action agrees with f32, weights rounded to nearest per channel, f32 activations: {}",
                rows.join(", ")
            )?;
        }
        Ok(())
    }
}
