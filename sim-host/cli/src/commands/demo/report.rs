//! The demo's report: `report.json` (everything measured), `report.md` (the tables, with the
//! commands that reproduce each number), `success.png` and `costs.png`.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::plot::{bar_chart, heat_map, Bar, Grid, Panel, Rate};
use anyhow::Context;
use microvalue_sim::evaluate::EvalReport;
use serde::Serialize;

use serde_json::Value;

use super::{Evaluation, Export, Plan};
use crate::commands::write_atomically;

/// Clock of the Cortex-M4 the instruction counts are converted at (one instruction per cycle,
/// no wait states: a lower bound on time).
const M4_HZ: f64 = 168e6;

/// Wall-clock time of one job.
#[derive(Clone, Debug, Serialize)]
pub struct Timing {
    /// Job name.
    pub job: String,
    /// The command it ran.
    pub command: String,
    /// Seconds, measured when it ran (possibly in an earlier, resumed demo).
    pub seconds: f64,
}

/// One evaluation's result.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// Controller name in the report.
    pub controller: String,
    /// What `microvalue eval --json` printed.
    pub result: EvalReport,
    /// With the firmware in the loop: instructions per step and link statistics.
    pub pil: Option<Value>,
}

/// One exported blob.
#[derive(Clone, Debug, Serialize)]
pub struct ExportRow {
    /// Model name.
    pub model: String,
    /// Scenario name.
    pub scenario: String,
    /// Quantisation mode.
    pub mode: String,
    /// What `microvalue export --json` printed.
    pub report: Value,
}

/// Everything the demo measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Sizes of the run.
    pub plan: Plan,
    /// Success per controller, scenario and task.
    pub evaluations: Vec<Row>,
    /// Every exported blob: sizes, scratch, agreement with f32.
    pub exports: Vec<ExportRow>,
    /// Wall-clock time of every job.
    pub timings: Vec<Timing>,
}

impl Report {
    /// Reads the evaluations' JSON files.
    pub fn gather(
        plan: &Plan,
        evaluations: &[Evaluation],
        exports: &[Export],
        timings: Vec<Timing>,
    ) -> anyhow::Result<Self> {
        let evaluations = evaluations
            .iter()
            .map(|e| {
                let value = read_json(&e.file)?;
                let result = serde_json::from_value(value.clone())
                    .with_context(|| format!("parsing {}", e.file.display()))?;
                Ok(Row {
                    controller: e.controller.clone(),
                    result,
                    pil: value.get("pil").cloned(),
                })
            })
            .collect::<anyhow::Result<_>>()?;
        let exports = exports
            .iter()
            .map(|e| {
                Ok(ExportRow {
                    model: e.model.clone(),
                    scenario: e.scenario.clone(),
                    mode: e.mode.clone(),
                    report: read_json(&e.file)?,
                })
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(Report {
            plan: plan.clone(),
            evaluations,
            exports,
            timings,
        })
    }

    /// Writes `report.json`, `report.md`, `success.png` and `costs.png` into `dir`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let json = serde_json::to_string_pretty(self)?;
        write_atomically(&dir.join("report.json"), json.as_bytes())?;
        let png = dir.join("success.png");
        heat_map(
            &png,
            "Success per controller and task",
            &self.success_grid(),
        )?;
        let costs = dir.join("costs.png");
        bar_chart(
            &costs,
            "Blob costs per controller and mode",
            &self.cost_panels(),
        )?;
        write_atomically(&dir.join("report.md"), self.markdown(dir).as_bytes())
    }

    /// Controllers (rows, in evaluation order) by scenario and task (columns).
    fn success_grid(&self) -> Grid {
        let mut rows: Vec<String> = Vec::new();
        let mut columns: Vec<(String, String)> = Vec::new();
        let mut rates = BTreeMap::new();
        for row in &self.evaluations {
            let task = match &row.result.task {
                Some(task) => format!("task {task}"),
                None => "the episode's goal".into(),
            };
            let column = (row.result.scenario.clone(), task);
            if !rows.contains(&row.controller) {
                rows.push(row.controller.clone());
            }
            if !columns.contains(&column) {
                columns.push(column.clone());
            }
            let rate = Rate {
                value: row.result.success_rate,
                interval: row.result.success_interval_95,
            };
            rates.insert((row.controller.clone(), column), rate);
        }
        let cells = rows
            .iter()
            .map(|r| {
                columns
                    .iter()
                    .map(|c| rates.get(&(r.clone(), c.clone())).copied())
                    .collect()
            })
            .collect();
        Grid {
            rows,
            columns,
            cells,
        }
    }

    fn markdown(&self, dir: &Path) -> String {
        let p = &self.plan;
        let mut md = String::new();
        let _ = writeln!(md, "# microvalue demo report\n");
        let _ =
            writeln!(
            md,
            "Data: {} noisy-behaviour episodes per scenario (collection seeds from 1). Training: \
             {} steps per World Value Function, {} for the Diffusion Value Function{}. \
             Evaluation: {} episodes per controller and task from seed {}, seeds never used in \
             collection.\n",
            p.collect_episodes,
            p.wvf_steps,
            p.dvf_steps,
            if p.int8_steps > 0 {
                format!(", the last {} of each with the weights on the int8 grid", p.int8_steps)
            } else {
                String::new()
            },
            p.eval_episodes,
            p.eval_seed
        );
        let _ = writeln!(md, "![success per controller and task](success.png)\n");
        let mut scenarios: Vec<&str> = Vec::new();
        for row in &self.evaluations {
            if !scenarios.contains(&row.result.scenario.as_str()) {
                scenarios.push(&row.result.scenario);
            }
        }
        for scenario in scenarios {
            self.success_table(&mut md, scenario);
        }
        let _ = writeln!(md, "![blob bytes, scratch and Cortex-M4 cost](costs.png)\n");
        self.cost_table(&mut md);
        let sweep = std::fs::read_to_string(dir.join("sweep").join("sweep.md")).unwrap_or_default();
        let _ = writeln!(
            md,
            "## Success against dataset size (reach)\n\n![success against dataset size](sweep/sweep.png)\n\n{sweep}"
        );
        let _ = writeln!(md, "## Jobs\n\n| job | seconds | command |\n|---|---:|---|");
        for t in &self.timings {
            let _ = writeln!(
                md,
                "| {} | {:.1} | {} |",
                t.job,
                t.seconds,
                md_code(&t.command)
            );
        }
        let total: f64 = self.timings.iter().map(|t| t.seconds).sum();
        let _ = writeln!(md, "\nTotal: {total:.0} s.");
        md
    }

    /// Success (95% interval) of every controller on every task of `scenario`.
    fn success_table(&self, md: &mut String, scenario: &str) {
        let rows: Vec<&Row> = self
            .evaluations
            .iter()
            .filter(|r| r.result.scenario == scenario)
            .collect();
        let mut tasks: Vec<String> = Vec::new();
        let mut controllers: Vec<&str> = Vec::new();
        for row in &rows {
            let task = task_name(&row.result);
            if !tasks.contains(&task) {
                tasks.push(task);
            }
            if !controllers.contains(&row.controller.as_str()) {
                controllers.push(&row.controller);
            }
        }
        let _ = writeln!(md, "## {scenario}: success rate (95% Wilson interval)\n");
        let header: Vec<String> = tasks.iter().map(|t| md_code(t)).collect();
        let _ = writeln!(md, "| controller | {} |", header.join(" | "));
        let _ = writeln!(md, "|---|{}", "---:|".repeat(tasks.len()));
        for controller in controllers {
            let cells: Vec<String> = tasks
                .iter()
                .map(|task| {
                    rows.iter()
                        .find(|r| r.controller == controller && &task_name(&r.result) == task)
                        .map(|r| {
                            let (lo, hi) = r.result.success_interval_95;
                            format!(
                                "{:.1}% ({:.1}-{:.1})",
                                100.0 * r.result.success_rate,
                                100.0 * lo,
                                100.0 * hi
                            )
                        })
                        .unwrap_or_default()
                })
                .collect();
            let _ = writeln!(md, "| {controller} | {} |", cells.join(" | "));
        }
        let _ = writeln!(md);
    }
}

impl Report {
    /// The in-the-loop evaluation of an exported blob, if the demo ran one.
    fn in_the_loop(&self, export: &ExportRow) -> Option<(&Row, &Value)> {
        let label = format!(
            "{} {} blob, Cortex-M4 in the loop",
            export.model, export.mode
        );
        self.evaluations
            .iter()
            .find(|row| row.controller == label && row.result.scenario == export.scenario)
            .and_then(|row| row.pil.as_ref().map(|p| (row, p)))
    }

    /// Panels of `costs.png`: flash (blob bytes), RAM (scratch bytes) and Cortex-M4
    /// instructions per control step of every exported blob.
    fn cost_panels(&self) -> Vec<Panel> {
        let label = |e: &ExportRow| format!("{} {} {}", e.scenario, e.model, e.mode);
        let bytes = |key: &str| -> Vec<Bar> {
            self.exports
                .iter()
                .filter_map(|e| {
                    let value = e.report[key].as_f64()?;
                    Some(Bar {
                        label: label(e),
                        value,
                        text: format!("{} B", thousands(value)),
                    })
                })
                .collect()
        };
        let instructions = self
            .exports
            .iter()
            .filter_map(|e| {
                let mean = self.in_the_loop(e)?.1["mean_instructions"].as_f64()?;
                Some(Bar {
                    label: label(e),
                    value: mean,
                    text: format!("{} ({:.1} ms)", thousands(mean), 1e3 * mean / M4_HZ),
                })
            })
            .collect();
        vec![
            Panel {
                title: "flash: blob bytes".into(),
                bars: bytes("blob_bytes"),
            },
            Panel {
                title: "RAM: scratch bytes".into(),
                bars: bytes("scratch_bytes"),
            },
            Panel {
                title: "Cortex-M4 instructions per control step, mean in the loop (ms at 168 MHz)"
                    .into(),
                bars: instructions,
            },
        ]
    }

    /// Blob bytes, scratch, agreement with f32 and Cortex-M4 instructions per blob.
    fn cost_table(&self, md: &mut String) {
        let _ = writeln!(
            md,
            "## Blobs: size, memory, agreement, Cortex-M4 cost\n\n\
             Instructions per control step are counted by the firmware in qemu (`-icount \
             shift=0`) over the in-the-loop episodes; time assumes one instruction per cycle at \
             168 MHz (a lower bound). Agreement: how often the blob's controller chooses the f32 \
             blob's action on held-out dataset states, with the same sampler noise; for a DVF, in \
             brackets, how often the f32 blob agrees with itself under other sampler noise. Given \
             up: where the choices differ, the f32 values' loss from its best action to the \
             blob's choice as a share of their spread over the actions (mean / largest; an action \
             the f32 BCQ filter forbids counts 100%).\n\n\
             | model | scenario | mode | blob bytes | scratch bytes | agreement | given up | M4 \
             instructions per step (mean / max) | M4 ms per step | success in the loop |\n\
             |---|---|---|---:|---:|---:|---:|---:|---:|---:|"
        );
        for e in &self.exports {
            let r = &e.report;
            let a = &r["agreement"];
            let (agreement, given_up) = match (a["agreed"].as_f64(), a["decisions"].as_f64()) {
                (Some(agreed), Some(d)) if d > 0.0 => {
                    let noise = a["f32_other_noise_agreed"]
                        .as_f64()
                        .map_or(String::new(), |n| format!(" ({:.1}%)", 100.0 * n / d));
                    let regret = &a["regret"];
                    let share = |v: &serde_json::Value| 100.0 * v.as_f64().unwrap_or(f64::NAN);
                    (
                        format!("{:.1}%{noise}", 100.0 * agreed / d),
                        format!(
                            "{:.1} / {:.1}%",
                            share(&regret["mean"]),
                            share(&regret["max"])
                        ),
                    )
                }
                _ => ("-".into(), "-".into()),
            };
            let (instructions, ms, success) = match self.in_the_loop(e) {
                Some((row, p)) => {
                    let mean = p["mean_instructions"].as_f64().unwrap_or(f64::NAN);
                    let max = p["max_instructions"].as_f64().unwrap_or(f64::NAN);
                    (
                        format!("{mean:.0} / {max:.0}"),
                        format!("{:.2}", 1e3 * mean / M4_HZ),
                        format!("{}/{}", row.result.successes, row.result.episodes),
                    )
                }
                None => ("-".into(), "-".into(), "-".into()),
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {agreement} | {given_up} | {instructions} | {ms} | {success} |",
                e.model, e.scenario, e.mode, r["blob_bytes"], r["scratch_bytes"]
            );
        }
        let _ = writeln!(md);
    }
}

fn task_name(report: &EvalReport) -> String {
    report
        .task
        .clone()
        .map(|t| t.to_string())
        .unwrap_or_else(|| "reach".into())
}

/// `value` rounded to an integer with thousands separated by commas.
fn thousands(value: f64) -> String {
    let digits = format!("{:.0}", value.max(0.0));
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn read_json(path: &Path) -> anyhow::Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(text.trim()).with_context(|| format!("parsing {}", path.display()))
}

/// `text` as inline code in a markdown table cell (a bare `|` would end the cell).
fn md_code(text: &str) -> String {
    format!("`{}`", text.replace('|', "\\|"))
}

#[cfg(test)]
mod tests {
    use super::thousands;

    #[test]
    fn thousands_are_separated_by_commas() {
        assert_eq!(thousands(0.0), "0");
        assert_eq!(thousands(999.4), "999");
        assert_eq!(thousands(1_000.0), "1,000");
        assert_eq!(thousands(3_264_117.0), "3,264,117");
    }
}
