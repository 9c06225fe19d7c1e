//! `bilateral conformance --driver PATH [-- ARGS]`: runs any hardware driver against the
//! hardware contract (docs/architecture.md, "The hardware boundary", and docs/hardware.md).
//!
//! The suite starts the driver under a private iceoryx2 prefix with `--clock realtime
//! --watchdog-ms W --max-torque-nm L` before the driver's own arguments, waits for READY,
//! and plays the controller's side itself for ≈ 2.5 s: every 1 ms it takes the newest
//! sample and answers it with gravity compensation (Table I) plus the script's probe torque
//! ([`record::script`]): small bang-bang pulses on every joint (signs and units), joint-1
//! pulses at and beyond the limit, 60 ms without any command (the watchdog), recovery; then
//! SIGTERM. [`checks`] turns the recording into named PASS/FAIL lines.
//!
//! On real hardware the pulses move each joint by a few degrees and return it: run it with
//! the arms free, nothing held, and a low `--max-torque-nm` first (see the checklist in docs/hardware.md).

pub mod checks;
pub mod record;

use checks::{Bounds, Check, Outcome};
use record::{Received, Recording, Segment, Sent, Silence, Tag};
use shared::ipc::{self, Delivery, IpcError, Notify, Pub, Sub, Topic};
use shared::msg::{ControlEvent, MotorCommand, SensorSample};
use shared::params::{PlantParams, CONTROL_PERIOD_NS};
use shared::process::READY_LINE;
use shared::time::{monotonic_ns, sleep_until_ns};
use shared::topics;
use std::ffi::OsString;
use std::fmt;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// What to run the suite against, and with which bounds.
#[derive(Debug, Clone)]
pub struct ConformanceOptions {
    /// The driver executable.
    pub driver: PathBuf,
    /// Its own arguments (after the suite's `--clock realtime --config --max-torque-nm`).
    pub driver_args: Vec<OsString>,
    /// The watchdog time the driver is started with (`[hardware] watchdog_ms` of the
    /// configuration it is handed), ms.
    pub watchdog_ms: f64,
    /// The torque limit the driver is started with, N·m (every joint).
    pub limit_nm: f64,
    /// The sign probe's torque, N·m.
    pub probe_nm: f64,
    /// The driver plays recorded data (torques do not move it): motion checks are skipped,
    /// limits are checked by the saturation flag alone.
    pub open_loop: bool,
    /// Where the driver's stderr goes (default: a folder under the temp dir).
    pub log_dir: Option<PathBuf>,
    /// How long to wait for READY.
    pub ready_timeout: Duration,
}

impl ConformanceOptions {
    /// The defaults for `driver`: 5 ms watchdog, 0.45 N·m limit, 0.03 N·m probe.
    pub fn new(driver: PathBuf) -> Self {
        Self {
            driver,
            driver_args: Vec::new(),
            watchdog_ms: 5.0,
            limit_nm: 0.45,
            probe_nm: 0.03,
            open_loop: false,
            log_dir: None,
            ready_timeout: Duration::from_secs(10),
        }
    }
}

/// The suite could not run at all (the driver's failures are [`Check`]s, not errors).
#[derive(Debug, thiserror::Error)]
pub enum ConformanceError {
    /// The suite's own ports.
    #[error("opening the suite's ports: {0}")]
    Ipc(#[from] IpcError),
    /// The log folder or the driver could not be started.
    #[error("starting {}: {source}", what.display())]
    Start {
        /// The driver or the log.
        what: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// The verdict of one run of the suite.
#[derive(Debug, Clone)]
pub struct ConformanceReport {
    /// The driver.
    pub driver: PathBuf,
    /// The private prefix it ran under.
    pub prefix: String,
    /// Its stderr log.
    pub log: PathBuf,
    /// Every check, in order.
    pub checks: Vec<Check>,
}

impl ConformanceReport {
    /// Whether no check failed.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.outcome != Outcome::Fail)
    }
}

impl fmt::Display for ConformanceReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "conformance of {} (prefix {}, log {})",
            self.driver.display(),
            self.prefix,
            self.log.display()
        )?;
        for c in &self.checks {
            writeln!(f, "{c}")?;
        }
        let count = |o| self.checks.iter().filter(|c| c.outcome == o).count();
        let (p, x, s) = (
            count(Outcome::Pass),
            count(Outcome::Fail),
            count(Outcome::Skip),
        );
        let verdict = if self.passed() {
            "CONFORMS"
        } else {
            "DOES NOT CONFORM"
        };
        writeln!(f, "{verdict}: {p} passed, {x} failed, {s} skipped")
    }
}

/// The controller's side of the contract, played by the suite.
struct Harness {
    sensor: Sub<SensorSample>,
    command: Pub<MotorCommand>,
    command_ready: Notify,
    events: Sub<ControlEvent>,
}

/// Silent phase length.
const SILENCE_NS: u64 = 60_000_000;
/// Bound on the exit after SIGTERM.
const EXIT_BOUND: Duration = Duration::from_secs(1);

fn tail(path: &std::path::Path) -> String {
    supervisor::spawn::log_tail(path, 8)
}

/// Runs the suite once.
pub fn run(opts: &ConformanceOptions) -> Result<ConformanceReport, ConformanceError> {
    let prefix = format!(
        "bl_conf_{}_{}_",
        std::process::id(),
        monotonic_ns() % 1_000_000_000
    );
    let log_dir = opts.log_dir.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!(
            "bilateral-conformance-{}",
            prefix.trim_end_matches('_')
        ))
    });
    let start_err = |what: PathBuf| move |source| ConformanceError::Start { what, source };
    std::fs::create_dir_all(&log_dir).map_err(start_err(log_dir.clone()))?;
    let log = log_dir.join("driver.log");
    let log_file = std::fs::File::create(&log).map_err(start_err(log.clone()))?;
    // The driver gets its settings as every hardware process does: the system configuration,
    // here the defaults with the suite's watchdog.
    let mut config = shared::config::SystemConfig::default();
    config.hardware.watchdog_ms = opts.watchdog_ms;
    let config_file = config
        .write_resolved(&log_dir)
        .map_err(start_err(log_dir.join(shared::config::RESOLVED_FILE_NAME)))?;
    let mut report = ConformanceReport {
        driver: opts.driver.clone(),
        prefix: prefix.clone(),
        log: log.clone(),
        checks: Vec::new(),
    };

    // Subscribers first: the topics keep no history.
    let node = ipc::node("conformance", &prefix)?;
    let harness = Harness {
        sensor: SensorSample::subscriber(&node)?,
        command: MotorCommand::publisher(&node, Delivery::NeverBlock)?,
        command_ready: ipc::notifier(&node, topics::COMMAND_READY)?,
        events: ControlEvent::subscriber(&node)?,
    };
    let mut rec = Recording {
        spawned_ns: monotonic_ns(),
        script: record::script(opts.probe_nm, opts.limit_nm),
        ..Recording::default()
    };
    let mut child = Command::new(&opts.driver)
        .arg("--clock")
        .arg("realtime")
        .arg("--config")
        .arg(&config_file)
        .arg("--max-torque-nm")
        .arg(opts.limit_nm.to_string())
        .args(&opts.driver_args)
        .env(ipc::PREFIX_ENV, &prefix)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(log_file)
        .spawn()
        .map_err(start_err(opts.driver.clone()))?;
    let ready = ready_channel(&mut child);

    let started = start_up(&harness, &mut child, &ready, &mut rec, opts, &log);
    report.checks.push(started.clone());
    let mut died = None;
    if started.outcome == Outcome::Pass {
        died = play(&harness, &mut child, &mut rec, opts);
        let b = Bounds {
            watchdog_ns: (opts.watchdog_ms * 1e6) as u64,
            ..Bounds::default()
        };
        report.checks.extend([
            checks::timing(&rec, &b),
            checks::cycle_counters(&rec),
            checks::units_and_signs(&rec, &b, opts.open_loop),
            checks::watchdog(&rec, &b),
            checks::limits(&rec, &b, opts.open_loop),
        ]);
    } else {
        for name in [
            "timing",
            "cycle counters",
            "units and signs",
            "watchdog",
            "torque limits",
        ] {
            report
                .checks
                .push(Check::new(name, Outcome::Fail, "not run: start-up failed"));
        }
    }
    drop(harness);
    report
        .checks
        .push(shut_down(&mut child, died, node, &prefix, &log));
    Ok(report)
}

/// A thread forwards the time of the driver's READY line (and keeps its stdout drained).
fn ready_channel(child: &mut Child) -> mpsc::Receiver<u64> {
    let (tx, rx) = mpsc::channel();
    if let Some(stdout) = child.stdout.take() {
        std::thread::spawn(move || {
            let mut sent = false;
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if !sent && line.trim() == READY_LINE {
                    sent = true;
                    let _ = tx.send(monotonic_ns());
                }
            }
        });
    }
    rx
}

/// READY within the timeout, then sample 0 within 1 s.
fn start_up(
    h: &Harness,
    child: &mut Child,
    ready: &mpsc::Receiver<u64>,
    rec: &mut Recording,
    opts: &ConformanceOptions,
    log: &std::path::Path,
) -> Check {
    let name = "start-up";
    let t0 = rec.spawned_ns;
    let ms = |ns: u64| ns as f64 / 1e6;
    loop {
        match ready.recv_timeout(Duration::from_micros(200)) {
            Ok(t) => {
                rec.ready_ns = Some(t);
                break;
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                std::thread::sleep(Duration::from_millis(5))
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if let Ok(Some(status)) = child.try_wait() {
            return Check::new(
                name,
                Outcome::Fail,
                format!(
                    "the driver exited before READY ({status}); its log ends:\n{}",
                    tail(log)
                ),
            );
        }
        if monotonic_ns() - t0 > opts.ready_timeout.as_nanos() as u64 {
            return Check::new(
                name,
                Outcome::Fail,
                format!(
                    "no {READY_LINE} on stdout within {:.0} s; its log ends:\n{}",
                    opts.ready_timeout.as_secs_f64(),
                    tail(log)
                ),
            );
        }
    }
    let ready_ns = rec.ready_ns.unwrap_or(t0);
    while monotonic_ns() - ready_ns < 1_000_000_000 {
        if let Some(s) = ipc::receive(&h.sensor) {
            let now = monotonic_ns();
            rec.samples.push(Received {
                sample: s,
                received_ns: now,
                after_stall: false,
            });
            return Check::new(
                name,
                Outcome::Pass,
                format!(
                    "READY {:.0} ms after start; first sample (cycle {}) {:.2} ms after READY",
                    ms(ready_ns - t0),
                    s.cycle,
                    ms(now.saturating_sub(ready_ns))
                ),
            );
        }
        std::thread::sleep(Duration::from_micros(50));
    }
    Check::new(
        name,
        Outcome::Fail,
        format!(
            "READY, but no sample on {} within 1 s (wrong prefix? it must come from ${})",
            topics::SENSOR,
            ipc::PREFIX_ENV
        ),
    )
}

/// Plays the script at 1 ms ticks. Returns the driver's exit status if it died meanwhile.
fn play(
    h: &Harness,
    child: &mut Child,
    rec: &mut Recording,
    _opts: &ConformanceOptions,
) -> Option<ExitStatus> {
    let plant = PlantParams::TABLE_I;
    let mut script = std::mem::take(&mut rec.script);
    let mut cursor = 0usize;
    let mut newest = rec.samples.last().map(|r| r.sample);
    let mut silence_from: Option<u64> = None;
    let mut last_command_ns = monotonic_ns();
    let mut due = monotonic_ns();
    let mut last_drain = due;
    let mut tick = 0u64;
    let died = 'ticks: loop {
        tick += 1;
        due += CONTROL_PERIOD_NS;
        let now = monotonic_ns();
        if now > due + CONTROL_PERIOD_NS {
            due = now;
        }
        sleep_until_ns(due);
        let now = monotonic_ns();
        let stall = now - last_drain > 3_500_000;
        last_drain = now;
        let mut first = true;
        while let Some(s) = ipc::receive(&h.sensor) {
            // Stamped after the receive returned: a sample published while this loop was
            // preempted is newer than `now`, and must not look stamped in the future.
            rec.samples.push(Received {
                sample: s,
                received_ns: monotonic_ns(),
                after_stall: stall && first,
            });
            first = false;
            newest = Some(s);
        }
        while let Some(e) = ipc::receive(&h.events) {
            rec.events.push(e);
        }
        if tick.is_multiple_of(20) {
            if let Ok(Some(status)) = child.try_wait() {
                break 'ticks Some(status);
            }
        }
        let Some(s) = newest else { continue };
        // Advance the script to the segment this sample's cycle is in.
        loop {
            let seg = &mut script[cursor];
            if seg.tag == Tag::Silent {
                let from = *silence_from.get_or_insert(now);
                if now < from + SILENCE_NS {
                    continue 'ticks;
                }
                rec.silence = Some(Silence {
                    last_command_ns,
                    resumed_ns: now,
                });
            } else {
                let start = *seg.start_cycle.get_or_insert(s.cycle);
                if s.cycle < start + seg.cycles {
                    break;
                }
            }
            cursor += 1;
            if cursor == script.len() {
                break 'ticks None;
            }
            script[cursor].start_cycle = Some(s.cycle);
        }
        let seg: Segment = script[cursor];
        let mut master = plant.gravity_torque(&s.master_theta_rad);
        let mut slave = plant.gravity_torque(&s.slave_theta_rad);
        if seg.robot == 0 {
            master[seg.joint] += seg.offset_nm;
        } else {
            slave[seg.joint] += seg.offset_nm;
        }
        let command = MotorCommand {
            cycle: s.cycle,
            sensor_timestamp_ns: s.timestamp_ns,
            master_torque_nm: master,
            slave_torque_nm: slave,
            flags: 0,
            tick_ns_low32: 0,
        };
        ipc::send(&h.command, command);
        let _ = h.command_ready.notify();
        last_command_ns = monotonic_ns();
        if rec.commands.last().is_none_or(|c| c.cycle != s.cycle) {
            rec.commands.push(Sent {
                cycle: s.cycle,
                sent_ns: last_command_ns,
            });
        }
    };
    rec.script = script;
    died
}

/// SIGTERM → exit 0 within [`EXIT_BOUND`], and no shared memory left under the prefix once
/// the suite's own node is gone.
fn shut_down(
    child: &mut Child,
    died: Option<ExitStatus>,
    node: impl Sized,
    prefix: &str,
    log: &std::path::Path,
) -> Check {
    let name = "clean shut-down";
    let mut fails = Vec::new();
    let mut detail = String::new();
    if let Some(status) = died {
        fails.push(format!(
            "the driver exited during the suite ({status}); its log ends:\n{}",
            tail(log)
        ));
    } else if let Ok(Some(status)) = child.try_wait() {
        fails.push(format!("the driver had already exited ({status})"));
    } else {
        let pid = nix::unistd::Pid::from_raw(child.id() as i32);
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
        let t0 = std::time::Instant::now();
        let status = loop {
            if let Ok(Some(status)) = child.try_wait() {
                break Some(status);
            }
            if t0.elapsed() > EXIT_BOUND {
                break None;
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        match status {
            Some(s) if s.success() => {
                detail = format!(
                    "SIGTERM → exit 0 in {:.0} ms (bound {:.0} ms)",
                    t0.elapsed().as_secs_f64() * 1e3,
                    EXIT_BOUND.as_secs_f64() * 1e3
                );
            }
            Some(s) => fails.push(format!("SIGTERM → {s}, expected exit status 0")),
            None => {
                let _ = child.kill();
                let _ = child.wait();
                fails.push(format!(
                    "still running {:.0} ms after SIGTERM (killed)",
                    EXIT_BOUND.as_secs_f64() * 1e3
                ));
            }
        }
    }
    drop(node);
    // iceoryx2 keeps one `…global_mgmt` file per prefix after its last node closed cleanly
    // (ours too); anything else, or a dead node, is the driver's.
    let files: Vec<String> = shm_files(prefix)
        .into_iter()
        .filter(|n| !n.ends_with(".global_mgmt"))
        .collect();
    let dead = ipc::cleanup_dead_nodes(prefix).map(|(ok, failed)| ok + failed);
    if !files.is_empty() || dead.as_ref().is_ok_and(|d| *d > 0) {
        let _ = ipc::remove_run_files(prefix);
        fails.push(format!(
            "{} shared-memory files ({}) and {} dead nodes left under {prefix} (removed now)",
            files.len(),
            files.join(", "),
            dead.unwrap_or(0)
        ));
    } else {
        detail.push_str(", no shared memory or dead node left");
        let _ = ipc::remove_run_files(prefix);
    }
    if fails.is_empty() {
        Check::new(name, Outcome::Pass, detail)
    } else {
        Check::new(name, Outcome::Fail, fails.join("; "))
    }
}

fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}
