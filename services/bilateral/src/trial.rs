//! One trial through the real processes: recorder, controller and hardware started by the
//! supervisor under a private iceoryx2 prefix, then the recording judged, summarised and
//! plotted. The trial folder is written as `.trial-NNN.partial` and renamed to `trial-NNN`
//! only when everything in it is complete, so a crash never leaves a half-written trial that
//! looks finished.

use crate::binaries::Binaries;
use analysis::plot::plot_trial;
use analysis::summary::TrialSummary;
use anyhow::{bail, Context, Result};
use dataset::{read_npy, SampleRecord, TraceRecord};
use shared::clock::ClockMode;
use shared::task::{Condition, DEMONSTRATION_LETTERS};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use supervisor::config::{OnFailure, SystemConfig};
use supervisor::{EventLog, ProcessSpec, Run, RunOutcome, RunRecord};

/// What one trial runs.
#[derive(Debug, Clone)]
pub struct TrialPlan {
    /// Index within the set (names the folder).
    pub index: usize,
    /// Environment.
    pub condition: Condition,
    /// Seed of the plant variation and the operator.
    pub seed: u64,
    /// Clock mode.
    pub clock: ClockMode,
    /// Length, s.
    pub duration_s: f64,
    /// `Some`: the model drives the slave alone; `None`: the operator demonstrates.
    pub model: Option<ModelRun>,
    /// Distinguishes trials of the same index run at the same time (an eval sweep runs
    /// several models side by side); part of the iceoryx2 prefix.
    pub tag: u64,
}

/// An autonomous run's model and how the controller uses it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelRun {
    /// The ONNX file.
    pub path: PathBuf,
    /// What the file's contract says (kind, training, size), as `bilateral-inference --check`
    /// printed it.
    pub contract: String,
    /// Ramp between model commands instead of holding them.
    pub interpolate: bool,
}

impl TrialPlan {
    /// Folder of the finished trial.
    pub fn final_dir(&self, out: &Path) -> PathBuf {
        out.join(format!("trial-{:03}", self.index))
    }

    /// Folder while the trial runs.
    pub fn partial_dir(&self, out: &Path) -> PathBuf {
        out.join(format!(".trial-{:03}.partial", self.index))
    }

    /// 1 ms cycles recorded: samples 0 ..= duration.
    pub fn cycles(&self) -> u64 {
        (self.duration_s * 1000.0).round() as u64 + 1
    }
}

/// What a finished trial produced.
#[derive(Debug)]
pub struct TrialResult {
    /// The summary written to summary.json.
    pub summary: TrialSummary,
    /// The trial folder.
    pub dir: PathBuf,
    /// Wall time of the processes, s.
    pub wall_s: f64,
}

fn os(v: impl Into<OsString>) -> OsString {
    v.into()
}

/// Scheduling and extra arguments from a config section.
fn scheduling(
    clock: ClockMode,
    priority: Option<i32>,
    cpu: Option<usize>,
    extra: &[String],
) -> Vec<OsString> {
    let mut args = Vec::new();
    if clock == ClockMode::Realtime {
        if let Some(p) = priority {
            args.extend([os("--priority"), os(p.to_string())]);
        }
        if let Some(c) = cpu {
            args.extend([os("--cpu"), os(c.to_string())]);
        }
    }
    args.extend(extra.iter().map(os));
    args
}

/// The processes of one trial, in start order: recorder, inference (autonomous runs: it must
/// be subscribed before the first state exists, and serves until the controller has
/// finished), controller, hardware (it starts the clock).
fn process_specs(
    bins: &Binaries,
    config: &SystemConfig,
    plan: &TrialPlan,
    partial: &Path,
) -> Vec<ProcessSpec> {
    let task = plan.condition.task().to_string();
    let condition = plan.condition.to_string();
    let clock = plan.clock.to_string();
    let out: OsString = partial.as_os_str().to_owned();
    let (hw, ctl, inf, rec) = (
        &config.hardware,
        &config.controller,
        &config.inference,
        &config.recorder,
    );
    let mut recorder = vec![
        os("--out"),
        out.clone(),
        os("--cycles"),
        os(plan.cycles().to_string()),
        os("--task"),
        os(&task),
        os("--condition"),
        os(&condition),
    ];
    recorder.extend(rec.args.iter().map(os));
    let mut controller = vec![
        os("--clock"),
        os(&clock),
        os("--out"),
        out.clone(),
        os("--miss-policy"),
        os(ctl.miss_policy.to_string()),
        os("--miss-run-limit"),
        os(ctl.miss_run_limit.to_string()),
        os("--max-command-age-cycles"),
        os(ctl.max_command_age_cycles.to_string()),
    ];
    let mut hardware = vec![
        os("--task"),
        os(&task),
        os("--condition"),
        os(&condition),
        os("--seed"),
        os(plan.seed.to_string()),
        os("--clock"),
        os(&clock),
        os("--duration-s"),
        os(plan.duration_s.to_string()),
        os("--watchdog-ms"),
        os(hw.watchdog_ms.to_string()),
        os("--out"),
        out.clone(),
    ];
    let mut specs = vec![ProcessSpec {
        role: "recorder",
        program: bins.recorder.clone(),
        args: recorder,
        stop_after: None,
        continue_on_failure: rec.on_failure == OnFailure::Continue,
    }];
    if let Some(model) = &plan.model {
        let mut args = vec![
            os("--model"),
            model.path.clone().into(),
            os("--task"),
            os(&task),
            os("--clock"),
            os(&clock),
            os("--intra-threads"),
            os(inf.intra_threads.to_string()),
            os("--range-margin"),
            os(inf.range_margin.to_string()),
            os("--out"),
            out.clone(),
        ];
        args.extend(scheduling(plan.clock, inf.priority, inf.cpu, &inf.args));
        specs.push(ProcessSpec {
            role: "inference",
            program: bins.inference.clone(),
            args,
            stop_after: Some("controller"),
            continue_on_failure: inf.on_failure == OnFailure::Continue,
        });
        controller.push(os("--autonomous"));
        if model.interpolate {
            controller.push(os("--interpolate"));
        }
        hardware.push(os("--no-operator"));
    }
    if let (ClockMode::Realtime, Some(lead)) = (plan.clock, hw.phase_lead_us) {
        hardware.push(os("--phase-lead-us"));
        hardware.push(os(lead.to_string()));
    }
    controller.extend(scheduling(plan.clock, ctl.priority, ctl.cpu, &ctl.args));
    hardware.extend(scheduling(plan.clock, hw.priority, hw.cpu, &hw.args));
    specs.push(ProcessSpec {
        role: "controller",
        program: bins.controller.clone(),
        args: controller,
        stop_after: None,
        continue_on_failure: ctl.on_failure == OnFailure::Continue,
    });
    specs.push(ProcessSpec {
        role: "hardware",
        program: hw.program.clone().unwrap_or_else(|| bins.sim.clone()),
        args: hardware,
        stop_after: None,
        continue_on_failure: hw.on_failure == OnFailure::Continue,
    });
    specs
}

/// Writes the run's event log, its deadline-miss report and the jitter histogram.
fn write_report(dir: &Path, record: &RunRecord) {
    let result = EventLog::from_record(record)
        .write(dir)
        .map_err(anyhow::Error::from)
        .and_then(|_| analysis::reporting::report(dir));
    if let Err(e) = result {
        tracing::warn!("the report of {} is incomplete: {e:#}", dir.display());
    }
}

/// Runs one trial; `Ok(None)` if it was interrupted by a signal (the partial folder stays).
pub fn run_trial(
    bins: &Binaries,
    config: &SystemConfig,
    out: &Path,
    plan: &TrialPlan,
) -> Result<Option<TrialResult>> {
    let partial = plan.partial_dir(out);
    if partial.exists() {
        std::fs::remove_dir_all(&partial)
            .with_context(|| format!("removing the unfinished {}", partial.display()))?;
    }
    let logs = partial.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let condition = plan.condition.to_string();
    let clock = plan.clock.to_string();
    let specs = process_specs(bins, config, plan, &partial);
    let prefix = format!("bl{}t{}g{}_", std::process::id(), plan.index, plan.tag);
    let limit = Duration::from_secs_f64(plan.duration_s * 3.0 + 30.0);
    let t0 = Instant::now();
    let ready = Duration::from_secs_f64(config.supervisor.ready_timeout_s);
    let run = Run::start(&specs, &prefix, &logs, ready)
        .with_context(|| format!("starting trial {}", plan.index))?;
    let (outcome, record) = run.wait(limit);
    // The report is written whatever happened: a failed run is the one that needs it most.
    write_report(&partial, &record);
    match outcome
        .with_context(|| format!("trial {} ({condition}, seed {})", plan.index, plan.seed))?
    {
        RunOutcome::Completed => {}
        RunOutcome::CompletedWithFailures(roles) => tracing::warn!(
            "trial {}: {} died during the run (allowed by the config); see report.txt",
            plan.index,
            roles.join(", ")
        ),
        RunOutcome::Interrupted => return Ok(None),
    }
    let wall_s = t0.elapsed().as_secs_f64();

    let samples: Vec<SampleRecord> = read_npy(partial.join("samples.npy"))?;
    // Only a simulator sees the marks on the paper; a real driver leaves no trace.npy, and
    // then the judges see no ink (the recording itself is complete).
    let trace = partial.join("trace.npy");
    let marks: Vec<TraceRecord> = if trace.is_file() {
        read_npy(&trace)?
    } else {
        tracing::warn!(
            "trial {}: no trace.npy (a hardware driver); the task is judged without ink",
            plan.index
        );
        Vec::new()
    };
    if samples.len() as u64 != plan.cycles() {
        bail!(
            "trial {}: recorded {} samples, expected {}",
            plan.index,
            samples.len(),
            plan.cycles()
        );
    }
    let mut summary = TrialSummary::compute(
        &samples,
        &marks,
        &plan.condition,
        plan.seed,
        &clock,
        DEMONSTRATION_LETTERS,
    )?;
    if plan.model.is_some() {
        // Nobody holds the master: its figures would describe an idle arm.
        summary.demonstration = None;
    }
    summary.write_json(partial.join("summary.json"))?;
    plot_trial(
        partial.join("plot.png"),
        &samples,
        &marks,
        &plan.condition,
        &summary,
    )?;
    let run_json = serde_json::json!({
        "model": plan.model,
        "processes_wall_s": wall_s,
        "analysis_wall_s": t0.elapsed().as_secs_f64() - wall_s,
        "real_time_factor": plan.duration_s / wall_s,
        "iceoryx2_prefix": prefix,
    });
    std::fs::write(
        partial.join("run.json"),
        serde_json::to_string_pretty(&run_json)?,
    )
    .with_context(|| format!("writing {}", partial.join("run.json").display()))?;
    let dir = plan.final_dir(out);
    std::fs::rename(&partial, &dir)
        .with_context(|| format!("renaming {} to {}", partial.display(), dir.display()))?;
    // Rewritten under the final name (the report names its folder).
    analysis::reporting::report(&dir)?;
    Ok(Some(TrialResult {
        summary,
        dir,
        wall_s,
    }))
}
