//! The demo's report: `report.json` (everything measured), `report.md` (the tables, with the
//! commands that reproduce each number) and `success.png`.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use microvalue_sim::evaluate::EvalReport;
use microvalue_sim::plot::{success_bars, Bar, Panel};
use serde::Serialize;

use super::jobs::write_atomically;
use super::{Evaluation, Plan};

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
}

/// Everything the demo measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Sizes of the run.
    pub plan: Plan,
    /// Success per controller, scenario and task.
    pub evaluations: Vec<Row>,
    /// Wall-clock time of every job.
    pub timings: Vec<Timing>,
}

impl Report {
    /// Reads the evaluations' JSON files.
    pub fn gather(
        plan: &Plan,
        evaluations: &[Evaluation],
        timings: Vec<Timing>,
    ) -> anyhow::Result<Self> {
        let evaluations = evaluations
            .iter()
            .map(|e| {
                let text = std::fs::read_to_string(&e.file)
                    .with_context(|| format!("reading {}", e.file.display()))?;
                let result = serde_json::from_str(text.trim())
                    .with_context(|| format!("parsing {}", e.file.display()))?;
                Ok(Row {
                    controller: e.controller.clone(),
                    result,
                })
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(Report {
            plan: plan.clone(),
            evaluations,
            timings,
        })
    }

    /// Writes `report.json`, `report.md` and `success.png` into `dir`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let json = serde_json::to_string_pretty(self)?;
        write_atomically(&dir.join("report.json"), json.as_bytes())?;
        let png = dir.join("success.png");
        success_bars(&png, "success rate, 95% interval", &self.panels())?;
        write_atomically(&dir.join("report.md"), self.markdown().as_bytes())
    }

    /// One panel per scenario and task.
    fn panels(&self) -> Vec<Panel> {
        let mut panels: BTreeMap<(String, String), Vec<Bar>> = BTreeMap::new();
        let mut order = Vec::new();
        for row in &self.evaluations {
            let key = (row.result.scenario.clone(), task_name(&row.result));
            if !panels.contains_key(&key) {
                order.push(key.clone());
            }
            panels.entry(key).or_default().push(Bar {
                label: row.controller.clone(),
                value: row.result.success_rate,
                interval: row.result.success_interval_95,
            });
        }
        order
            .into_iter()
            .map(|key| Panel {
                title: if key.0 == key.1 {
                    key.0.clone()
                } else {
                    format!("{}: {}", key.0, key.1)
                },
                bars: panels.remove(&key).unwrap_or_default(),
            })
            .collect()
    }

    fn markdown(&self) -> String {
        let p = &self.plan;
        let mut md = String::new();
        let _ = writeln!(md, "# microvalue demo report\n");
        let _ = writeln!(
            md,
            "Data: {} noisy-behaviour episodes per scenario (collection seeds from 1). Training: \
             {} steps per World Value Function, {} for the Diffusion Value Function. Evaluation: \
             {} episodes per controller and task from seed {}, seeds never used in collection.\n",
            p.collect_episodes, p.wvf_steps, p.dvf_steps, p.eval_episodes, p.eval_seed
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

fn task_name(report: &EvalReport) -> String {
    report
        .task
        .clone()
        .map(|t| t.to_string())
        .unwrap_or_else(|| "reach".into())
}

/// `text` as inline code in a markdown table cell (a bare `|` would end the cell).
fn md_code(text: &str) -> String {
    format!("`{}`", text.replace('|', "\\|"))
}
