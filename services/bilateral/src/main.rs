//! `bilateral`: the one command a user runs. Each subcommand validates its arguments into a
//! request before any process starts, then hands it to the crate that does the job: the trial
//! runner (`trials`: sets and eval sweeps through the real processes), the offline `analysis`
//! (reports), the `driver-conformance` suite, or the exporter ([`export`]).

mod export;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use shared::clock::ClockMode;
use shared::config::SystemConfig;
use shared::task::{Condition, Task};
use std::path::PathBuf;
use std::process::ExitCode;
use trials::binaries::Binaries;
use trials::model::check_model;
use trials::set::{run_set, SetOutcome, SetRequest};

/// Bilateral control-based imitation learning on (simulated) Touch robots.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// System configuration (TOML): hardware program, priorities, CPUs, deadline-miss and
    /// failure policies. Every key is optional; see deploy/bilateral.example.toml.
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

/// Most trials one set or sweep condition may plan (a 100 000-trial drawing set is 83 hours
/// of robot time; a typo like 4294967295 must not try to plan it).
const MAX_TRIALS: usize = 100_000;

/// The flags every set of trials shares (`teleop`, `run`).
#[derive(Debug, clap::Args)]
struct SetArgs {
    /// drawing, erasing or writing (for `run`: the model's task).
    #[arg(long)]
    task: String,
    /// key=value[,key=value]: inclination=DEG,line=A|B|C (drawing); height=MM (erasing);
    /// height=MM,letter=A|B (writing). May be given several times: each condition is then run
    /// --trials times, with seeds --seed … --seed + trials − 1. Without it, trials cycle
    /// through the paper's demonstration conditions.
    #[arg(long)]
    condition: Vec<String>,
    /// Number of trials (per --condition when conditions are given).
    #[arg(long, default_value_t = 1)]
    trials: usize,
    /// Seed of trial 0 (plant variation and operator; trial i uses seed + i).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// lockstep (as fast as possible, reproducible) or realtime (1 ms wall clock).
    #[arg(long, default_value = "lockstep")]
    clock: ClockMode,
    /// Output folder (one trial-NNN/ per trial).
    #[arg(long)]
    out: PathBuf,
    /// Trial length, s (default: the paper's; demonstrations 3 / 10 / 15 s, autonomous runs
    /// as its validation, 3 / 8 / 20 s: five letters in a row need more than 15 s).
    #[arg(long)]
    duration_s: Option<f64>,
    /// Keep the finished trials already in --out and run the missing ones.
    #[arg(long)]
    resume: bool,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Record demonstrations: the simulated operator teleoperates the master under 4ch
    /// bilateral control while the slave does the task.
    Teleop {
        #[command(flatten)]
        set: SetArgs,
    },
    /// Let a trained model drive the slave alone (no operator at the master): the inference
    /// process steps the ONNX policy every 20 ms and the controller runs the slave half of the
    /// 4ch law against its predictions. Writes the same trial folders as `teleop`.
    Run {
        /// The ONNX model (see onnx/CONTRACT.md), e.g. onnx/models/drawing-sm2sm-ar.onnx.
        #[arg(long)]
        model: PathBuf,
        #[command(flatten)]
        set: SetArgs,
        /// Ramp the slave's command between 20 ms predictions instead of holding each.
        #[arg(long)]
        interpolate: bool,
    },
    /// Run the paper's validation sweep of a task for one or more models (lockstep, through
    /// the real processes, several trials at a time) and write the success table in the
    /// paper's layout (results.md, results.json) and the picture of what each model did.
    /// Finished trials are kept: rerunning the same command resumes (into a folder of another
    /// model file, seed, trial count or configuration it refuses, naming what differs).
    Eval {
        /// drawing, erasing or writing.
        #[arg(long)]
        task: String,
        /// The models (ONNX); default: every onnx/models/<task>-*.onnx beside the checkout.
        #[arg(long = "model")]
        models: Vec<PathBuf>,
        /// Trials per validation condition (the paper: 3).
        #[arg(long, default_value_t = 3)]
        trials: usize,
        /// Seed of each model's first trial (every model meets the same plants).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Trials run at once (default: half the cores, at least 1 — in lockstep the simulator
        /// and the controller of a trial each keep a core busy; more jobs than that slow the
        /// sweep down).
        #[arg(long)]
        jobs: Option<usize>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// The latency benchmarks (IPC against sockets and pipes, wake-up against cyclictest,
    /// inference against tract and nalgebra, end to end, throughput): runs `bilateral-bench`
    /// with these arguments (`bilateral bench -- --help`).
    Bench {
        /// Arguments for bilateral-bench (e.g. --quick, --out DIR, --only ipc,wake).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Print the deadline-miss report of a run (a trial folder, or every trial of a set):
    /// per process the cycles, misses and latency percentiles, the worst cycles, faults and
    /// exits. Rewrites report.json, report.txt and jitter.png in the folder.
    Report {
        /// A trial folder (trial-NNN) or a set folder holding trials.
        run_dir: PathBuf,
    },
    /// Export recorded sets (demonstrations from `teleop`, or autonomous runs from `run`) to
    /// LeRobot's dataset format (v3.0) or to HDF5 in the robomimic or ACT layout: one episode
    /// per trial, observation = the slave's response, action = the master's response (the
    /// model's command for autonomous runs), the set's schema.json alongside. Needs the
    /// checkout's .venv (bash onnx/setup.sh); see dataset/python/README.md.
    Export {
        /// lerobot, robomimic or act.
        #[arg(long, value_enum)]
        format: export::ExportFormat,
        /// Output folder (new or empty; see --force).
        #[arg(long)]
        out: PathBuf,
        /// Frames per second; must divide 1000 (50 = the model's rate). Default: every 1 ms
        /// record.
        #[arg(long)]
        rate_hz: Option<u32>,
        /// Replace --out if it holds a previous export (never any other folder).
        #[arg(long)]
        force: bool,
        /// Set folders.
        #[arg(required = true)]
        sets: Vec<PathBuf>,
    },
    /// Remove shared-memory files left by runs whose processes died (kill -9, power loss).
    Clean {
        /// iceoryx2 prefix to clean (default: the deployment's, and every run whose
        /// `bilateral` is no longer alive: `bl<pid>…_` in /dev/shm with no such pid).
        #[arg(long)]
        prefix: Option<String>,
    },
    /// Check a hardware driver against the hardware contract: timing, cycle counters, units
    /// and signs, watchdog, torque limits, clean shut-down (docs/hardware.md). Starts `--driver` with `--clock realtime --config C --max-torque-nm L` (C: the default
    /// configuration with `[hardware] watchdog_ms = W`)
    /// and the arguments after `--`, plays the controller's side, prints PASS/FAIL per check;
    /// exit status 0 only if the driver conforms.
    Conformance {
        /// The driver executable (e.g. target/release/bilateral-sim).
        #[arg(long)]
        driver: PathBuf,
        /// The watchdog time the driver is started with, ms.
        #[arg(long, default_value_t = 5.0)]
        watchdog_ms: f64,
        /// The torque limit the driver is started with, N·m (use a low one at first power-on).
        #[arg(long, default_value_t = 0.45)]
        max_torque_nm: f64,
        /// The sign probe's torque, N·m.
        #[arg(long, default_value_t = 0.03)]
        probe_torque_nm: f64,
        /// The driver plays recorded data: skip the motion checks, check limits by the flag.
        #[arg(long)]
        open_loop: bool,
        /// Folder for the driver's log (default: under the temp dir).
        #[arg(long)]
        log_dir: Option<PathBuf>,
        /// The driver's own arguments.
        #[arg(last = true)]
        driver_args: Vec<std::ffi::OsString>,
    },
}

fn main() -> ExitCode {
    shared::process::init_logging();
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// The shipped models of `task`: onnx/models/<task>-*.onnx found from the executable up.
fn default_models(task: Task) -> Result<Vec<PathBuf>> {
    let exe = std::env::current_exe()?;
    for dir in exe.ancestors().skip(1) {
        let models = dir.join("onnx/models");
        if let Ok(entries) = std::fs::read_dir(&models) {
            let prefix = format!("{task}-");
            let mut found: Vec<PathBuf> = entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.extension().is_some_and(|e| e == "onnx")
                        && p.file_name()
                            .is_some_and(|n| n.to_string_lossy().starts_with(&prefix))
                })
                .collect();
            found.sort();
            if !found.is_empty() {
                return Ok(found);
            }
        }
    }
    anyhow::bail!("no onnx/models/{task}-*.onnx found: pass --model")
}

impl SetArgs {
    /// Validates the flags into a request (no process starts before this succeeds); an
    /// `autonomous` run (a model drives the slave) lasts as the paper's validation trials do.
    fn request(self, config: SystemConfig, autonomous: bool) -> Result<SetRequest> {
        let task: Task = self.task.parse()?;
        let conditions = self
            .condition
            .iter()
            .map(|c| Condition::parse(task, c))
            .collect::<Result<Vec<_>, _>>()?;
        let duration_s = self.duration_s.unwrap_or_else(|| {
            if autonomous {
                task.validation_duration_s()
            } else {
                task.demonstration_duration_s()
            }
        });
        if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 3600.0) {
            anyhow::bail!("--duration-s {duration_s} must be in (0, 3600] s");
        }
        let per = MAX_TRIALS / conditions.len().max(1);
        if !(1..=per).contains(&self.trials) {
            anyhow::bail!(
                "--trials {} must be 1 … {per} with {} condition(s) (at most {MAX_TRIALS} trials a set: its index is kept in memory)",
                self.trials,
                conditions.len().max(1)
            );
        }
        Ok(SetRequest {
            task,
            conditions,
            trials: self.trials,
            seed: self.seed,
            clock: self.clock,
            out: self.out,
            duration_s,
            resume: self.resume,
            model: None,
            config,
        })
    }
}

/// Exit status of a set that ran to its end with at least one trial in safe stop (2 is
/// "could not run": bad input, a process that failed, an interrupt).
const EXIT_SOME_TRIALS_FAULTED: u8 = 1;

/// Prints the set's line and picks the exit status: 0 when every trial ran without a safe
/// stop (the judges' verdicts are in the table, not the status), 1 when some trial faulted
/// or was lost.
fn report(req: &SetRequest, outcome: SetOutcome) -> ExitCode {
    let SetOutcome {
        done,
        successes: ok,
        safe_stops,
        lost,
    } = outcome;
    let what = if req.model.is_some() {
        "autonomous trials"
    } else {
        "trials"
    };
    println!(
        "{done} {what} of {}: {ok} successful ({:.1} %), in {}",
        req.task,
        100.0 * ok as f64 / done.max(1) as f64,
        req.out.display()
    );
    if lost > 0 {
        println!(
            "{lost} of {done} trials were LOST (a process failed; counted as failures, evidence in {}/.trial-NNN.partial, --resume reruns them)",
            req.out.display()
        );
    }
    if safe_stops > 0 {
        println!("{safe_stops} of {done} trials ended in safe stop");
    }
    if safe_stops > 0 || lost > 0 {
        println!("exit status {EXIT_SOME_TRIALS_FAULTED}");
        ExitCode::from(EXIT_SOME_TRIALS_FAULTED)
    } else {
        ExitCode::SUCCESS
    }
}

fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    let config = match &cli.config {
        Some(path) => SystemConfig::load(path)?,
        None => SystemConfig::default(),
    };
    shared::process::install_termination_handler().context("installing signal handlers")?;
    match cli.command {
        Command::Teleop { set } => {
            let req = set.request(config, false)?;
            Ok(report(&req, run_set(&req)?))
        }
        Command::Run {
            model,
            set,
            interpolate,
        } => {
            let mut req = set.request(config, true)?;
            let bins = Binaries::beside_current_exe()?;
            let model = check_model(&bins, &model, req.task, interpolate)?;
            if !model.conditions.is_empty() {
                let planned = trials::set::plans(&req);
                if let Some(p) = planned.iter().find(|p| !model.trained_for(&p.condition)) {
                    anyhow::bail!(
                        "model {} was trained for {} only; trial {} would run {} (pass --condition with {})",
                        model.path.display(),
                        model.conditions.join(","),
                        p.index,
                        p.condition,
                        model.conditions.join(",")
                    );
                }
            }
            println!("model {}: {}", model.path.display(), model.contract);
            req.model = Some(model);
            Ok(report(&req, run_set(&req)?))
        }
        Command::Eval {
            task,
            models,
            trials,
            seed,
            jobs,
            out,
        } => {
            let task: Task = task.parse()?;
            if !(1..=MAX_TRIALS).contains(&trials) {
                anyhow::bail!("--trials {trials} must be 1 … {MAX_TRIALS} per condition");
            }
            let bins = Binaries::beside_current_exe()?;
            let models = if models.is_empty() {
                default_models(task)?
            } else {
                models
            };
            let models = models
                .iter()
                .map(|m| check_model(&bins, m, task, false))
                .collect::<Result<Vec<_>>>()?;
            let jobs = jobs.unwrap_or_else(|| {
                std::thread::available_parallelism().map_or(1, |n| (n.get() / 2).max(1))
            });
            let req = trials::eval::EvalRequest {
                task,
                models,
                trials_per_condition: trials,
                seed,
                jobs,
                out,
                config,
            };
            let results = trials::eval::eval(&req)?;
            print!(
                "{}",
                std::fs::read_to_string(req.out.join("results.md")).unwrap_or_default()
            );
            println!(
                "\nwritten: {0}/results.md, {0}/results.json, {0}/{1}",
                req.out.display(),
                analysis::eval::plot::picture_name(task)
            );
            // A model's faults are verdicts in its table; the status says whether any
            // happened, as teleop and run do.
            let lost = results.iter().filter(|t| t.run_error.is_some()).count();
            let stopped = results.iter().filter(|t| t.safe_stop).count();
            if lost + stopped > 0 {
                // A lost trial's reason belongs on the console too: a sweep in a CI log must
                // say which process failed and why without its folder.
                for t in results.iter().filter(|t| t.run_error.is_some()).take(10) {
                    println!(
                        "LOST {} ({}, seed {}): {}",
                        t.dir.display(),
                        t.condition,
                        t.seed,
                        t.run_error.as_deref().unwrap_or_default()
                    );
                }
                println!(
                    "{stopped} of {} trials ended in safe stop and {lost} were lost (reasons in results.json); exit status {EXIT_SOME_TRIALS_FAULTED}",
                    results.len()
                );
                return Ok(ExitCode::from(EXIT_SOME_TRIALS_FAULTED));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Export {
            format,
            out,
            rate_hz,
            force,
            sets,
        } => {
            let status = export::export(&export::ExportRequest {
                format,
                out,
                rate_hz,
                force,
                sets,
            })?;
            Ok(match status.code() {
                Some(0) => ExitCode::SUCCESS,
                Some(c) => ExitCode::from(c.clamp(1, 255) as u8),
                None => ExitCode::from(2),
            })
        }
        Command::Bench { args } => {
            let exe = std::env::current_exe()?;
            let bench = exe.with_file_name("bilateral-bench");
            let status = std::process::Command::new(&bench)
                .args(&args)
                .status()
                .with_context(|| {
                    format!("running {} (cargo build --release --bins)", bench.display())
                })?;
            Ok(if status.success() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::Report { run_dir } => {
            let dirs = analysis::reporting::run_dirs(&run_dir)?;
            for dir in &dirs {
                print!("{}", analysis::reporting::report(dir)?);
                if dirs.len() > 1 {
                    println!();
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Clean { prefix } => {
            let prefixes = match prefix {
                Some(p) => vec![p],
                None => std::iter::once(shared::ipc::DEFAULT_PREFIX.to_string())
                    .chain(shared::ipc::dead_run_prefixes())
                    .collect(),
            };
            for prefix in prefixes {
                let (ok, failed) = shared::ipc::cleanup_dead_nodes(&prefix)?;
                let files = shared::ipc::remove_run_files(&prefix)?;
                println!("removed {ok} dead nodes ({failed} could not be removed) and {files} files under {prefix}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Conformance {
            driver,
            watchdog_ms,
            max_torque_nm,
            probe_torque_nm,
            open_loop,
            log_dir,
            driver_args,
        } => {
            let mut opts = driver_conformance::ConformanceOptions::new(driver);
            opts.watchdog_ms = watchdog_ms;
            opts.limit_nm = max_torque_nm;
            opts.probe_nm = probe_torque_nm;
            opts.open_loop = open_loop;
            opts.log_dir = log_dir;
            opts.driver_args = driver_args;
            let report = driver_conformance::run(&opts)?;
            print!("{report}");
            Ok(if report.passed() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
    }
}
