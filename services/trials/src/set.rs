//! A set of recorded trials — demonstrations (`bilateral teleop`) or autonomous runs of a model
//! (`bilateral run`) — one trial folder each, with an `index.json` rewritten after every trial
//! so an interrupted set is still described.

use crate::binaries::Binaries;
use crate::lock::{lock_run_folder, RunLock};
use crate::trial::{is_start_failure, ModelRun, TrialPlan, TrialRunner};
use analysis::summary::{CommandSource, TaskMeasure, TrialSummary};
use anyhow::{bail, Context, Result};
use serde::Serialize;
use shared::clock::ClockMode;
use shared::config::SystemConfig;
use shared::task::{Condition, Task};
use std::path::{Path, PathBuf};

/// What the user asked for, validated.
#[derive(Debug, Clone)]
pub struct SetRequest {
    /// Task.
    pub task: Task,
    /// The conditions, each run `trials` times; empty: `trials` trials cycling through the
    /// paper's demonstration conditions.
    pub conditions: Vec<Condition>,
    /// Number of trials (per condition when `conditions` are given).
    pub trials: usize,
    /// Seed of trial 0; trial i uses seed + i.
    pub seed: u64,
    /// Clock mode.
    pub clock: ClockMode,
    /// Output folder.
    pub out: PathBuf,
    /// Trial length, s.
    pub duration_s: f64,
    /// Keep finished trials of an earlier, interrupted run and run only the missing ones.
    pub resume: bool,
    /// `Some`: the model drives the slave alone (no operator); `None`: demonstrations.
    pub model: Option<ModelRun>,
    /// Processes, scheduling and policies.
    pub config: SystemConfig,
}

#[derive(Debug, Serialize)]
struct IndexEntry {
    trial: String,
    condition: String,
    seed: u64,
    success: bool,
    /// Why the trial was lost (a process died, a fault stopped a process): it has no
    /// finished folder, its evidence is in `.trial-NNN.partial`, and `--resume` reruns it.
    #[serde(skip_serializing_if = "Option::is_none")]
    lost: Option<String>,
}

#[derive(Debug, Serialize)]
struct Index<'a> {
    task: Task,
    #[serde(skip_serializing_if = "Option::is_none")]
    model: Option<&'a ModelRun>,
    clock: String,
    trials_planned: usize,
    trials_done: usize,
    successes: usize,
    lost: usize,
    format: &'a str,
    trials: &'a [IndexEntry],
}

/// The plans of every trial of `req`: without conditions, trial i runs demonstration
/// condition i (cycling) with seed + i; with conditions, each condition in turn is run
/// `trials` times with seeds seed … seed + trials − 1 (every condition meets the same plants
/// and persons), trial folders numbered through.
pub fn plans(req: &SetRequest) -> Vec<TrialPlan> {
    let cycle = req.task.demonstration_conditions();
    let runs: Vec<(Condition, u64)> = if req.conditions.is_empty() {
        (0..req.trials)
            .map(|i| (cycle[i % cycle.len()], i as u64))
            .collect()
    } else {
        req.conditions
            .iter()
            .flat_map(|c| (0..req.trials as u64).map(move |j| (*c, j)))
            .collect()
    };
    runs.into_iter()
        .enumerate()
        .map(|(i, (condition, offset))| TrialPlan {
            index: i,
            condition,
            seed: req.seed.wrapping_add(offset),
            clock: req.clock,
            duration_s: req.duration_s,
            model: req.model.clone(),
            tag: 0,
        })
        .collect()
}

fn prepare_out(out: &Path, plans: &[TrialPlan], resume: bool) -> Result<RunLock> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create the output folder {}", out.display()))?;
    let probe = out.join(".write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("the output folder {} is not writable", out.display()))?;
    let _ = std::fs::remove_file(&probe);
    let lock = lock_run_folder(out)?;
    if !resume {
        if let Some(p) = plans.iter().find(|p| p.final_dir(out).exists()) {
            bail!(
                "{} already holds {}: choose another --out, or pass --resume to keep finished trials and run the rest",
                out.display(),
                p.final_dir(out).display()
            );
        }
    }
    Ok(lock)
}

fn write_index(out: &Path, req: &SetRequest, entries: &[IndexEntry]) -> Result<()> {
    let index = Index {
        task: req.task,
        model: req.model.as_ref(),
        clock: req.clock.to_string(),
        trials_planned: req.trials * req.conditions.len().max(1),
        trials_done: entries.len(),
        successes: entries.iter().filter(|e| e.success).count(),
        lost: entries.iter().filter(|e| e.lost.is_some()).count(),
        format: "each trial-NNN/ holds samples.npy (1 ms records), trace.npy (marks on the paper), summary.json, plot.png, timing-controller.json and logs/; schema.json here describes every field (type, unit, role); see docs/demonstrations.md, 'Dataset format'",
        trials: entries,
    };
    let tmp = out.join(".index.json.tmp");
    let path = out.join("index.json");
    std::fs::write(&tmp, serde_json::to_string_pretty(&index)?)
        .with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The task's own measure in a dozen words.
fn headline(s: &TrialSummary) -> String {
    let m = &s.measure;
    let lead = match s.command_source {
        CommandSource::Master => "master leads",
        CommandSource::Model => "model command leads",
    };
    match m {
        TaskMeasure::Drawing {
            line_along_edge_m, ..
        } => format!("line along the ruler {:.1} cm", line_along_edge_m * 100.0),
        TaskMeasure::Erasing {
            erased_fraction,
            reversals,
            reversals_in_band,
            ..
        } => format!(
            "{reversals_in_band}/{reversals} reversals in band, {:.0} % erased, {lead} {:.0} ms",
            erased_fraction * 100.0,
            s.command_lead_s.unwrap_or(f64::NAN) * 1e3
        ),
        TaskMeasure::Writing {
            letter,
            letters_correct_in_a_row,
            letters_attempted,
            ..
        } => format!("{letters_correct_in_a_row}/{letters_attempted} letters {letter:?} in a row"),
    }
}

/// A kept trial's verdict and whether it ended in safe stop, from its summary.json (an
/// unreadable summary counts as a failed trial without a safe stop).
fn read_kept_summary(dir: &Path) -> (bool, bool) {
    let v = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let success = v
        .as_ref()
        .and_then(|v| v.get("success")?.as_bool())
        .unwrap_or(false);
    let safe_stop = v
        .as_ref()
        .is_some_and(|v| v.get("safe_stop_s").is_some_and(|s| !s.is_null()));
    (success, safe_stop)
}

/// What a finished set did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SetOutcome {
    /// Trials done (kept ones included).
    pub done: usize,
    /// Trials the task's judge passed.
    pub successes: usize,
    /// Trials in which the controller entered safe stop (a fault, not a verdict).
    pub safe_stops: usize,
    /// Trials lost (a process died or failed mid-trial): no folder, a failure in the count.
    pub lost: usize,
}

/// Runs the set. A trial whose processes fail is lost alone (reported, its evidence kept in
/// its `.partial` folder) and the set goes on with fresh processes; processes that cannot
/// start at all stop the set.
pub fn run_set(req: &SetRequest) -> Result<SetOutcome> {
    let bins = Binaries::beside_current_exe()?;
    let plans = plans(req);
    // Held until the set ends: a second run into the same folder is refused at once.
    let _lock = prepare_out(&req.out, &plans, req.resume)?;
    dataset::schema::write_schema(&req.out)
        .with_context(|| format!("writing {}/schema.json", req.out.display()))?;
    let mut runner = TrialRunner::new(&bins, &req.config, 0);
    let mut entries = Vec::with_capacity(plans.len());
    let mut safe_stops = 0;
    for plan in &plans {
        let final_dir = plan.final_dir(&req.out);
        let name = final_dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if req.resume && final_dir.exists() {
            let (success, safe_stop) = read_kept_summary(&final_dir);
            safe_stops += usize::from(safe_stop);
            println!("{name}  kept from the earlier run");
            entries.push(IndexEntry {
                trial: name,
                condition: plan.condition.to_string(),
                seed: plan.seed,
                success,
                lost: None,
            });
            continue;
        }
        let result = match runner.run(&req.out, plan) {
            Ok(result) => result,
            Err(e) if is_start_failure(&e) => return Err(e),
            Err(e) => {
                println!(
                    "{name}  {:<24} seed {:<6} LOST: {e:#}",
                    plan.condition.to_string(),
                    plan.seed
                );
                entries.push(IndexEntry {
                    trial: name,
                    condition: plan.condition.to_string(),
                    seed: plan.seed,
                    success: false,
                    lost: Some(format!("{e:#}")),
                });
                write_index(&req.out, req, &entries)?;
                continue;
            }
        };
        let Some(result) = result else {
            write_index(&req.out, req, &entries)?;
            bail!(
                "interrupted during {name}; {} finished trials are complete in {}",
                entries.len(),
                req.out.display()
            );
        };
        let s = &result.summary;
        // How the slave followed its command: the master, or the model.
        let (position, force) = (
            s.sync_rms_rad.iter().cloned().fold(0.0, f64::max),
            s.force_sum_rms_nm.iter().cloned().fold(0.0, f64::max),
        );
        let bilateral = match s.command_source {
            CommandSource::Master => format!("  sync {position:.4} rad  |τm+τs| {force:.4} N·m"),
            CommandSource::Model => {
                format!("  tracking {position:.4} rad  |τcmd+τs| {force:.4} N·m")
            }
        };
        // A safe stop is a fault, not a verdict: say when and why.
        let fault = match (s.safe_stop_s, &s.safe_stop_reason) {
            (Some(t), reason) => {
                safe_stops += 1;
                format!(
                    "  SAFE STOP at {t:.3} s ({})",
                    reason.as_deref().unwrap_or("cause not recorded")
                )
            }
            (None, _) => String::new(),
        };
        let rerun = if result.reran_after.is_some() {
            "  [run a second time: the first attempt's recorder was never connected]"
        } else {
            ""
        };
        println!(
            "{name}  {:<24} seed {:<6} {}  {}{bilateral}{fault}  ({:.2} s wall, {:.0}× real time){rerun}",
            plan.condition.to_string(),
            plan.seed,
            if s.success { "success" } else { "FAILED " },
            headline(s),
            result.wall_s,
            plan.duration_s / result.wall_s
        );
        entries.push(IndexEntry {
            trial: name,
            condition: plan.condition.to_string(),
            seed: plan.seed,
            success: s.success,
            lost: None,
        });
        write_index(&req.out, req, &entries)?;
    }
    runner.finish();
    let successes = entries.iter().filter(|e| e.success).count();
    if req.model.is_none() {
        let names: Vec<String> = entries
            .iter()
            .filter(|e| e.lost.is_none())
            .map(|e| e.trial.clone())
            .collect();
        let groups = analysis::demonstration::write_set_statistics(&req.out, &names)?;
        if !groups.is_empty() {
            println!(
                "demonstrations (written to {}):",
                req.out.join("demonstrations.json").display()
            );
            for g in &groups {
                println!("  {}", g.line());
            }
        }
    }
    Ok(SetOutcome {
        done: entries.len(),
        successes,
        safe_stops,
        lost: entries.iter().filter(|e| e.lost.is_some()).count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(conditions: &[&str], trials: usize) -> SetRequest {
        SetRequest {
            task: Task::Drawing,
            conditions: conditions
                .iter()
                .map(|c| Condition::parse(Task::Drawing, c).unwrap())
                .collect(),
            trials,
            seed: 10001,
            clock: ClockMode::Lockstep,
            out: PathBuf::from("/nonexistent"),
            duration_s: 3.0,
            resume: false,
            model: None,
            config: SystemConfig::default(),
        }
    }

    #[test]
    fn several_conditions_each_meet_the_same_seeds_in_turn() {
        let plans = plans(&request(
            &["inclination=-25,line=A", "inclination=75,line=C"],
            2,
        ));
        let got: Vec<(usize, String, u64)> = plans
            .iter()
            .map(|p| (p.index, p.condition.to_string(), p.seed))
            .collect();
        assert_eq!(
            got,
            [
                (0, "inclination=-25,line=A".to_string(), 10001),
                (1, "inclination=-25,line=A".to_string(), 10002),
                (2, "inclination=75,line=C".to_string(), 10001),
                (3, "inclination=75,line=C".to_string(), 10002),
            ]
        );
    }

    #[test]
    fn without_conditions_trials_cycle_through_the_demonstration_conditions() {
        let plans = plans(&request(&[], 4));
        let cycle = Task::Drawing.demonstration_conditions();
        for (i, p) in plans.iter().enumerate() {
            assert_eq!(
                (p.condition, p.seed),
                (cycle[i % cycle.len()], 10001 + i as u64)
            );
        }
    }
}
