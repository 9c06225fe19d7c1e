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
use shared::config::{OnFailure, SystemConfig};
use shared::msg::TrialStart;
use shared::task::{Condition, DEMONSTRATION_LETTERS, VALIDATION_LETTERS};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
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
    /// The conditions the model was trained for (`key=value`, its contract's
    /// `bilateral.conditions`); empty: every condition of its task.
    pub conditions: Vec<String>,
}

impl ModelRun {
    /// Whether the model was trained for `condition` (it has every `key=value` the model's
    /// contract names).
    pub fn trained_for(&self, condition: &Condition) -> bool {
        let text = condition.to_string();
        let pairs: Vec<&str> = text.split(',').collect();
        self.conditions.iter().all(|c| pairs.contains(&c.as_str()))
    }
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
    /// Why the trial was run a second time, if it was: its first attempt's recorder was never
    /// connected to a publisher ([`TrialRunner::run`]).
    pub reran_after: Option<String>,
}

fn os(v: impl Into<OsString>) -> OsString {
    v.into()
}

/// The processes of one trial, in start order: recorder, inference (autonomous runs: it must
/// be subscribed before the first state exists, and serves until the controller has
/// finished), controller, hardware (it starts the clock).
///
/// Every setting reaches the processes in one piece: `config_file`, the resolved
/// configuration ([`SystemConfig::write_resolved`]), from which each reads its own section.
/// The command line carries only what the run is: task, clock, model, and the trial.
///
/// `partial: None` starts them to serve trial after trial (`--serve-trials`): what differs
/// between trials (condition, seed, length, folder) then comes with each trial's announcement.
fn process_specs(
    bins: &Binaries,
    config: &SystemConfig,
    config_file: &Path,
    plan: &TrialPlan,
    partial: Option<&Path>,
) -> Vec<ProcessSpec> {
    let task = plan.condition.task().to_string();
    let condition = plan.condition.to_string();
    let clock = plan.clock.to_string();
    let (hw, ctl, inf, rec) = (
        &config.hardware,
        &config.controller,
        &config.inference,
        &config.recorder,
    );
    // Per trial: its folder (and, for the recorder and the hardware, what the trial is);
    // serving: the flag that makes the process wait for announcements instead.
    let out = |v: &mut Vec<OsString>| match partial {
        Some(dir) => v.extend([os("--out"), dir.as_os_str().to_owned()]),
        None => v.push(os("--serve-trials")),
    };
    let settings = || [os("--config"), config_file.as_os_str().to_owned()];
    let mut recorder = vec![os("--task"), os(&task), os("--clock"), os(&clock)];
    out(&mut recorder);
    if partial.is_some() {
        recorder.extend([
            os("--cycles"),
            os(plan.cycles().to_string()),
            os("--condition"),
            os(&condition),
        ]);
    }
    recorder.extend(rec.args.iter().map(os));
    let mut controller = vec![os("--clock"), os(&clock)];
    controller.extend(settings());
    out(&mut controller);
    if partial.is_some() {
        // Draws the teleoperation perturbation, where one is configured.
        controller.extend([os("--seed"), os(plan.seed.to_string())]);
    }
    let mut hardware = vec![os("--task"), os(&task), os("--clock"), os(&clock)];
    hardware.extend(settings());
    if partial.is_some() {
        hardware.extend([
            os("--condition"),
            os(&condition),
            os("--seed"),
            os(plan.seed.to_string()),
            os("--duration-s"),
            os(plan.duration_s.to_string()),
        ]);
    }
    out(&mut hardware);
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
        ];
        args.extend(settings());
        out(&mut args);
        args.extend(inf.args.iter().map(os));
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
    controller.extend(ctl.args.iter().map(os));
    hardware.extend(hw.args.iter().map(os));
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

/// Served lockstep sets: `--lockstep-cpu` for the controller and inference (the pair's first
/// core) and the simulator (its second), wherever the configuration names no core itself.
fn keep_to_cores(
    specs: &mut [ProcessSpec],
    config: &SystemConfig,
    (first, second): (usize, usize),
) {
    for spec in specs {
        let core = match spec.role {
            "controller" if config.controller.cpu.is_none() => first,
            "inference" if config.inference.cpu.is_none() => first,
            "hardware" if config.hardware.cpu.is_none() => second,
            _ => continue,
        };
        spec.args
            .extend([os("--lockstep-cpu"), os(core.to_string())]);
    }
}

/// Writes the run's event log (`events.json`).
fn write_events(dir: &Path, record: &RunRecord) {
    if let Err(e) = EventLog::from_record(record).write(dir) {
        tracing::warn!("the event log of {} is incomplete: {e}", dir.display());
    }
}

/// Writes the deadline-miss report and the jitter histogram into a trial folder that stays
/// partial (a failed trial is the one whose report is needed most); a finished trial gets
/// them once, under its final name.
fn report_partial(dir: &Path) {
    if let Err(e) = analysis::reporting::report(dir) {
        tracing::warn!("the report of {} is incomplete: {e:#}", dir.display());
    }
}

/// Creates a fresh `.trial-NNN.partial/logs` for `plan`. An unfinished one from an earlier
/// attempt (a lost or interrupted trial, a crashed supervisor: the evidence) is kept, renamed
/// `.trial-NNN.partial-K` (K = 1, 2, … the first free).
fn fresh_partial(out: &Path, plan: &TrialPlan) -> Result<PathBuf> {
    let partial = plan.partial_dir(out);
    if partial.exists() {
        let kept = (1..)
            .map(|k| PathBuf::from(format!("{}-{k}", partial.display())))
            .find(|p| !p.exists())
            .expect("a free name");
        std::fs::rename(&partial, &kept).with_context(|| {
            format!(
                "keeping the unfinished {} as {}",
                partial.display(),
                kept.display()
            )
        })?;
        tracing::info!("kept the earlier attempt's folder as {}", kept.display());
    }
    let logs = partial.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    Ok(partial)
}

/// Runs one trial through processes started for it alone; `Ok(None)` if it was interrupted
/// by a signal (the partial folder stays).
pub fn run_trial(
    bins: &Binaries,
    config: &SystemConfig,
    out: &Path,
    plan: &TrialPlan,
) -> Result<Option<TrialResult>> {
    let partial = fresh_partial(out, plan)?;
    let logs = partial.join("logs");
    let condition = plan.condition.to_string();
    let config_file = config
        .write_resolved(&logs)
        .with_context(|| format!("writing the configuration into {}", logs.display()))?;
    let specs = process_specs(bins, config, &config_file, plan, Some(&partial));
    let prefix =
        shared::ipc::run_prefix(shared::ipc::RunScope::Trial, plan.index as u64, plan.tag)?;
    announce_prefix(&partial, plan, &prefix)?;
    let t0 = Instant::now();
    let ready = Duration::from_secs_f64(config.supervisor.ready_timeout_s);
    let run = Run::start(&specs, &prefix, &logs, ready)
        .with_context(|| format!("starting trial {}", plan.index))?;
    let (outcome, record) = run.wait(trial_limit(plan));
    write_events(&partial, &record);
    let outcome =
        outcome.with_context(|| format!("trial {} ({condition}, seed {})", plan.index, plan.seed));
    match outcome {
        Ok(RunOutcome::Completed) => {}
        Ok(RunOutcome::CompletedWithFailures(roles)) => tracing::warn!(
            "trial {}: {} died during the run (allowed by the config); see report.txt",
            plan.index,
            roles.join(", ")
        ),
        Ok(RunOutcome::Interrupted) => {
            report_partial(&partial);
            return Ok(None);
        }
        Err(e) => {
            report_partial(&partial);
            return Err(e);
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    finish_trial(out, plan, &partial, &prefix, wall_s)
        .inspect_err(|_| report_partial(&partial))
        .map(Some)
}

/// Says under which iceoryx2 prefix a trial's processes run, before they start: on the
/// console and in the trial's `run.json` (completed when the trial ends), so a live run can be
/// inspected and the resources of a dead one found.
fn announce_prefix(partial: &Path, plan: &TrialPlan, prefix: &str) -> Result<()> {
    let path = partial.join("run.json");
    let early = serde_json::json!({ "model": plan.model, "iceoryx2_prefix": prefix });
    std::fs::write(&path, serde_json::to_string_pretty(&early)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let logs = partial.join("logs");
    shared::ipc::write_inspection_config(&logs, prefix)?;
    tracing::info!(
        "trial {}: processes under iceoryx2 prefix {prefix} (inspect live: cd {} && iox2 service list)",
        plan.index,
        logs.display()
    );
    Ok(())
}

/// The longest a trial may take through the processes.
fn trial_limit(plan: &TrialPlan) -> Duration {
    Duration::from_secs_f64(plan.duration_s * 3.0 + 30.0)
}

/// Whether `plan` can run through processes that serve the whole set: lockstep with the
/// simulator, and no process allowed to die (a set of processes lives and fails as one).
/// Realtime trials always start fresh processes: a clean start (scheduling, locked memory,
/// the hardware's enable) matters more there than the 0.1 s it costs.
pub fn servable(config: &SystemConfig, plan: &TrialPlan) -> bool {
    plan.clock == ClockMode::Lockstep
        && !config.supervisor.processes_per_trial
        && config.hardware.program.is_none()
        && [
            &config.hardware.on_failure,
            &config.controller.on_failure,
            &config.inference.on_failure,
            &config.recorder.on_failure,
        ]
        .iter()
        .all(|f| **f != OnFailure::Continue)
}

/// Whether a trial failed only because its recorder was never connected to a publisher.
fn never_connected(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<supervisor::RunError>(),
            Some(supervisor::RunError::ChildFailed { role: "recorder", status, .. })
                if shared::process::status_means_unconnected(status)
        )
    })
}

/// Adds `reran_after` to the trial's `run.json`.
fn note_rerun(dir: &Path, why: &str) -> Result<()> {
    let path = dir.join("run.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut run: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    if let Some(map) = run.as_object_mut() {
        map.insert(
            "reran_after".into(),
            serde_json::Value::String(why.to_string()),
        );
    }
    std::fs::write(&path, serde_json::to_string_pretty(&run)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// Whether a trial's error is one of starting the processes (a model refused at its warm-up,
/// a missing binary, a process that never said READY): the next trial would meet it too.
pub fn is_start_failure(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<supervisor::RunError>(),
            Some(supervisor::RunError::Spawn(_))
        )
    })
}

/// The processes of a set that live across its trials.
struct Live {
    run: Run,
    prefix: String,
    /// Where the processes' own logs go; each trial gets its slice in its `logs/`.
    logs: PathBuf,
    /// What the processes were started for: task, model, interpolation.
    key: String,
}

/// Runs the trials of a set, each through the set's processes where it can
/// ([`servable`]), else through processes of its own ([`run_trial`]). After a trial whose
/// processes failed, the next trial starts fresh ones.
pub struct TrialRunner<'a> {
    bins: &'a Binaries,
    config: &'a SystemConfig,
    /// This job's lockstep cores (see [`job_cores`]).
    cores: Option<(usize, usize)>,
    live: Option<Live>,
    sessions: u64,
}

/// The (controller and inference, hardware) cores of lockstep job `job`, for the processes
/// whose `cpu` setting names none ([`shared::realtime::lockstep_cores`]): jobs side by side
/// keep to pairs of their own instead of every job's pair taking the same two cores.
fn job_cores(job: usize) -> Option<(usize, usize)> {
    shared::realtime::lockstep_cores(job)
        .inspect_err(|e| tracing::warn!("lockstep processes left where the kernel puts them: {e}"))
        .ok()
        .flatten()
}

fn session_key(plan: &TrialPlan) -> String {
    format!(
        "{}|{:?}|{}",
        plan.condition.task(),
        plan.model.as_ref().map(|m| &m.path),
        plan.model.as_ref().is_some_and(|m| m.interpolate)
    )
}

/// Copies what each process logged from `from[i]` bytes on into `dir/<role>.log`.
fn copy_log_slices(logs: &[(&'static str, PathBuf)], from: &[u64], dir: &Path) {
    for ((role, log), start) in logs.iter().zip(from) {
        let slice = std::fs::read(log)
            .map(|bytes| bytes.get(*start as usize..).unwrap_or_default().to_vec())
            .unwrap_or_default();
        let path = dir.join(format!("{role}.log"));
        if let Err(e) = std::fs::write(&path, slice) {
            tracing::warn!("cannot write {}: {e}", path.display());
        }
    }
}

impl<'a> TrialRunner<'a> {
    /// A runner with no processes started yet, for job `job` of those running side by side
    /// (0 when there is one).
    pub fn new(bins: &'a Binaries, config: &'a SystemConfig, job: usize) -> Self {
        Self {
            bins,
            config,
            cores: job_cores(job),
            live: None,
            sessions: 0,
        }
    }

    /// Runs one trial into `out`; `Ok(None)` if it was interrupted by a signal (the partial
    /// folder stays). An error fails this trial alone; [`is_start_failure`] tells whether
    /// the processes could not even start.
    ///
    /// A trial whose recorder was never connected to one of its publishers
    /// ([`shared::process::UNCONNECTED_REASON`]: the trial ran, iceoryx2 did not deliver it)
    /// runs once more through fresh processes. It is not a blind retry: that failure, and only
    /// it, says the trial itself was sound, and the run is deterministic, so the second
    /// attempt records what the first should have. The first attempt's folder stays beside the
    /// trial (`.trial-NNN.partial-1`), and its `run.json` says why (`reran_after`).
    pub fn run(&mut self, out: &Path, plan: &TrialPlan) -> Result<Option<TrialResult>> {
        match self.run_once(out, plan) {
            Err(e) if never_connected(&e) => {
                let why = format!("{e:#}");
                tracing::warn!(
                    "trial {}: {}; running it again through fresh processes",
                    plan.index,
                    shared::process::UNCONNECTED_REASON
                );
                let mut result = self.run_once(out, plan)?;
                if let Some(r) = result.as_mut() {
                    note_rerun(&r.dir, &why)?;
                    r.reran_after = Some(why);
                }
                Ok(result)
            }
            other => other,
        }
    }

    fn run_once(&mut self, out: &Path, plan: &TrialPlan) -> Result<Option<TrialResult>> {
        if !servable(self.config, plan) {
            self.finish();
            return run_trial(self.bins, self.config, out, plan);
        }
        let key = session_key(plan);
        if self.live.as_ref().is_some_and(|l| l.key != key) {
            self.finish();
        }
        let partial = fresh_partial(out, plan)?;
        if self.live.is_none() {
            self.live = Some(self.start(out, plan, key)?);
        }
        let live = self.live.as_mut().expect("started");
        let folder = partial
            .to_str()
            .with_context(|| format!("{}: the trial folder is not UTF-8", partial.display()))?;
        let condition = plan.condition.to_string();
        let message = TrialStart::new(0, plan.seed, plan.duration_s, &condition, folder)?;
        let early = serde_json::json!({ "model": plan.model, "iceoryx2_prefix": live.prefix });
        std::fs::write(
            partial.join("run.json"),
            serde_json::to_string_pretty(&early)?,
        )
        .with_context(|| format!("writing {}", partial.join("run.json").display()))?;
        let logs = live.run.logs();
        let from: Vec<u64> = logs
            .iter()
            .map(|(_, log)| std::fs::metadata(log).map_or(0, |m| m.len()))
            .collect();
        let t0 = Instant::now();
        let (outcome, record) = live.run.trial(&message, trial_limit(plan));
        let wall_s = t0.elapsed().as_secs_f64();
        let trial_logs = partial.join("logs");
        copy_log_slices(&logs, &from, &trial_logs);
        // The trial's record of the settings its processes ran with (the set's copy goes).
        if let Err(e) = self.config.write_resolved(&trial_logs) {
            tracing::warn!(
                "cannot write the configuration into {}: {e}",
                trial_logs.display()
            );
        }
        write_events(&partial, &record);
        let prefix = live.prefix.clone();
        let outcome = outcome.map_err(|e| match e {
            // Point at the trial's own copy of the log: the set's copy goes with the set.
            supervisor::RunError::ChildFailed {
                role,
                status,
                log_tail,
                ..
            } => supervisor::RunError::ChildFailed {
                role,
                status,
                log: trial_logs.join(format!("{role}.log")),
                log_tail,
            },
            other => other,
        });
        match outcome {
            Ok(RunOutcome::Completed) => {}
            Ok(RunOutcome::CompletedWithFailures(_)) => unreachable!("no process may fail"),
            Ok(RunOutcome::Interrupted) => {
                report_partial(&partial);
                self.finish();
                return Ok(None);
            }
            Err(e) => {
                report_partial(&partial);
                // The processes were stopped; the next trial starts fresh ones.
                self.finish();
                return Err(anyhow::Error::from(e)).with_context(|| {
                    format!("trial {} ({condition}, seed {})", plan.index, plan.seed)
                });
            }
        }
        finish_trial(out, plan, &partial, &prefix, wall_s)
            .inspect_err(|_| report_partial(&partial))
            .map(Some)
    }

    fn start(&mut self, out: &Path, plan: &TrialPlan, key: String) -> Result<Live> {
        self.sessions += 1;
        let prefix = shared::ipc::run_prefix(shared::ipc::RunScope::Set, self.sessions, plan.tag)?;
        let logs = out.join(format!(".processes-{prefix}"));
        std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
        // iox2 (iceoryx2's CLI) has no prefix flag: it reads ./config/iceoryx2.toml.
        shared::ipc::write_inspection_config(&logs, &prefix)?;
        let config_file = self
            .config
            .write_resolved(&logs)
            .with_context(|| format!("writing the configuration into {}", logs.display()))?;
        let mut specs = process_specs(self.bins, self.config, &config_file, plan, None);
        if let Some(cores) = self.cores {
            keep_to_cores(&mut specs, self.config, cores);
        }
        let ready = Duration::from_secs_f64(self.config.supervisor.ready_timeout_s);
        tracing::info!(
            "processes of the set under iceoryx2 prefix {prefix} (their logs: {0}; inspect live: cd {0} && iox2 service list)",
            logs.display()
        );
        let run = Run::serve(&specs, &prefix, &logs, ready).with_context(|| {
            format!(
                "starting the processes for trial {} (and the set's next)",
                plan.index
            )
        });
        match run {
            Ok(run) => Ok(Live {
                run,
                prefix,
                logs,
                key,
            }),
            Err(e) => {
                // The processes' logs are in the error; nothing else stays.
                let _ = std::fs::remove_dir_all(&logs);
                Err(e)
            }
        }
    }

    /// Stops the set's processes (they are idle between trials) and removes their logs.
    pub fn finish(&mut self) {
        if let Some(live) = self.live.take() {
            let (result, _) = live.run.finish();
            if let Err(e) = result {
                tracing::warn!("a process of the set did not stop cleanly: {e}");
            }
            let _ = std::fs::remove_dir_all(&live.logs);
        }
    }
}

impl Drop for TrialRunner<'_> {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Judges, summarises and plots a trial whose processes completed, makes its recordings
/// durable meanwhile, and renames its folder: the rename is what makes the trial count (a
/// `--resume` skips it), so it waits for the fsyncs.
fn finish_trial(
    out: &Path,
    plan: &TrialPlan,
    partial: &Path,
    prefix: &str,
    wall_s: f64,
) -> Result<TrialResult> {
    let samples = partial.join("samples.npy");
    // Only a simulator sees the marks on the paper; a real driver leaves no trace.npy.
    let trace = partial.join("trace.npy");
    let mut recordings = vec![samples.as_path()];
    if trace.is_file() {
        recordings.push(trace.as_path());
    }
    let summary = std::thread::scope(|scope| {
        // A set's processes leave their fsyncs to the supervisor (dataset::Durability): the
        // disk works while the trial is judged and plotted. Files a process synced itself
        // (fresh processes, realtime) are synced again here, which finds nothing to write.
        let durable = scope.spawn(|| dataset::make_durable(&recordings));
        let analysed = analyse_trial(plan, partial, prefix, wall_s);
        let durable = durable.join().expect("the fsync thread does not panic");
        let summary = analysed?;
        durable.with_context(|| {
            format!(
                "trial {}: making its recordings durable before it counts",
                plan.index
            )
        })?;
        anyhow::Ok(summary)
    })?;
    let dir = plan.final_dir(out);
    std::fs::rename(partial, &dir)
        .with_context(|| format!("renaming {} to {}", partial.display(), dir.display()))?;
    // Rewritten under the final name (the report names its folder).
    analysis::reporting::report(&dir)?;
    Ok(TrialResult {
        summary,
        dir,
        wall_s,
        reran_after: None,
    })
}

/// Judges, summarises and plots the trial in `partial`; writes its summary, plot and
/// `run.json` there.
fn analyse_trial(
    plan: &TrialPlan,
    partial: &Path,
    prefix: &str,
    wall_s: f64,
) -> Result<TrialSummary> {
    let t0 = Instant::now();
    let clock = plan.clock.to_string();
    let samples: Vec<SampleRecord> = read_npy(partial.join("samples.npy"))?;
    // Without a trace.npy (a hardware driver) the judges see no ink (the recording itself is
    // complete).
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
    // A demonstration writes the letter 4 times; the paper's validation asks an autonomous
    // run for 5 in a row (PAPER-NOTES, "success").
    let letters_required = if plan.model.is_some() {
        VALIDATION_LETTERS
    } else {
        DEMONSTRATION_LETTERS
    };
    let mut summary = TrialSummary::compute(
        &samples,
        &marks,
        &plan.condition,
        plan.seed,
        &clock,
        letters_required,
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
        "analysis_wall_s": t0.elapsed().as_secs_f64(),
        "real_time_factor": plan.duration_s / wall_s,
        "iceoryx2_prefix": prefix,
    });
    std::fs::write(
        partial.join("run.json"),
        serde_json::to_string_pretty(&run_json)?,
    )
    .with_context(|| format!("writing {}", partial.join("run.json").display()))?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_recorder_never_connected_runs_a_trial_again() {
        use std::os::unix::process::ExitStatusExt;
        let failed = |role: &'static str, code: i32| {
            let status = std::process::ExitStatus::from_raw(code << 8);
            anyhow::Error::from(supervisor::RunError::ChildFailed {
                role,
                status: supervisor::spawn::describe_exit(&status),
                log: PathBuf::from("recorder.log"),
                log_tail: String::new(),
            })
            .context("trial 3 (inclination=20,line=B, seed 4)")
        };
        let unconnected = i32::from(shared::process::EXIT_UNCONNECTED);
        assert!(never_connected(&failed("recorder", unconnected)));
        assert!(!never_connected(&failed("recorder", 1)));
        assert!(!never_connected(&failed("sim", unconnected)));
        assert!(!never_connected(&failed(
            "recorder",
            i32::from(shared::process::EXIT_NO_SPACE)
        )));
    }
}
