//! kill -9 of each process in turn during a realtime autonomous run, through the real
//! processes: the fault is detected within its stated bound, the slave stays safe, the report
//! says what happened and when, and no shared memory is left for the next run.
//!
//! Bounds (docs/operations.md, "Faults"): inference lost → the controller's model command goes stale after
//! 60 cycles (at most 80 ms after the last command); controller lost → the hardware watchdog
//! applies zero torque after 5 ms without a command; hardware lost → the controller holds the
//! slave after 5 missing samples and exits after 200.

use bilateral_tests::{bin, repo_file, text};
use dataset::{read_npy, SampleRecord};
use shared::msg::{ControlMode, FaultFlags};
use shared::params::SafetyLimits;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn pid_of(binary: &str, marker: &str) -> Option<i32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.starts_with(&bin(binary).to_string_lossy().to_string()) && cmd.contains(marker) {
            return Some(pid);
        }
    }
    None
}

struct Killed {
    output: Output,
    trial: PathBuf,
    bilateral_pid: u32,
}

/// Starts a realtime autonomous drawing run of the hold model into `out`, lasting
/// `duration_s`, with `config` (a TOML file) if given, its output piped; returns once every
/// process is up.
fn start_run(out: &Path, duration_s: &str, config: Option<&Path>) -> std::process::Child {
    let model = repo_file("services/inference/tests/fixtures/hold.onnx");
    let mut command = Command::new(bin("bilateral"));
    if let Some(cfg) = config {
        command.arg("--config").arg(cfg);
    }
    let child = command
        .args(["run", "--model"])
        .arg(&model)
        .args(["--task", "drawing", "--clock", "realtime", "--duration-s"])
        .arg(duration_s)
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let marker = out.to_string_lossy().to_string();
    let t0 = Instant::now();
    // The hardware starts last: once it runs, every process is up.
    while pid_of("bilateral-sim", &marker).is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child
}

/// Runs a 3 s realtime autonomous trial with `config`, kills `binary` 1 s in. A loaded machine
/// can preempt the simulator past the controller's stale-sensor limit (6 cycles) before the
/// kill; that safe stop, recorded with its cause and time, leaves nothing for the test to
/// observe, and only that attempt is rerun (3 attempts at most).
fn run_and_kill(dir: &Path, binary: &str, config: &str) -> Killed {
    let mut attempt = 0;
    loop {
        let k = run_and_kill_once(&dir.join(format!("attempt-{attempt}")), binary, config);
        attempt += 1;
        if attempt == 3 || !starved_before_the_kill(&k.trial, binary) {
            return k;
        }
    }
}

fn starved_before_the_kill(trial: &Path, binary: &str) -> bool {
    let Ok(text) = std::fs::read_to_string(trial.join("report.json")) else {
        return false;
    };
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    let role = match binary {
        "bilateral-sim" => "hardware",
        other => other.trim_start_matches("bilateral-"),
    };
    let Some(killed) = r["exits"]
        .as_array()
        .and_then(|x| x.iter().find(|x| x["role"] == role))
        .and_then(|x| x["t_s"].as_f64())
    else {
        return false;
    };
    // 50 ms before the death was seen: a hardware death itself ends in a stale-sensor stop,
    // which the supervisor's exit polling may log a few ms after the controller's.
    first_fault(&r, "controller", "safe stop")
        .is_some_and(|(t, what)| what.contains("stale sensor") && t < killed - 0.05)
}

fn run_and_kill_once(dir: &Path, binary: &str, config: &str) -> Killed {
    std::fs::create_dir_all(dir).unwrap();
    let out = dir.join("run");
    let cfg = dir.join("config.toml");
    std::fs::write(&cfg, config).unwrap();
    let child = start_run(&out, "3", Some(&cfg));
    let bilateral_pid = child.id();
    let marker = out.to_string_lossy().to_string();
    std::thread::sleep(Duration::from_secs(1));
    let pid = pid_of(binary, &marker).unwrap_or_else(|| panic!("{binary} is not running"));
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
    let output = child.wait_with_output().unwrap();
    let trial = if out.join("trial-000").exists() {
        out.join("trial-000")
    } else {
        out.join(".trial-000.partial")
    };
    Killed {
        output,
        trial,
        bilateral_pid,
    }
}

fn report(trial: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(trial.join("report.json")).expect("report.json written");
    serde_json::from_str(&text).unwrap()
}

fn exit_time(report: &serde_json::Value, role: &str) -> f64 {
    report["exits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["role"] == role)
        .unwrap_or_else(|| panic!("no exit of {role} in {report}"))["t_s"]
        .as_f64()
        .unwrap()
}

fn first_fault(report: &serde_json::Value, process: &str, kind: &str) -> Option<(f64, String)> {
    first_fault_after(report, process, kind, f64::NEG_INFINITY)
}

/// The first fault of `process` and `kind` at or after `t_s` (this VM preempts processes for
/// milliseconds at times, so a watchdog may also trip, and recover, before the kill).
fn first_fault_after(
    report: &serde_json::Value,
    process: &str,
    kind: &str,
    t_s: f64,
) -> Option<(f64, String)> {
    report["faults"].as_array()?.iter().find_map(|f| {
        let t = f["t_s"].as_f64().unwrap();
        (f["process"] == process && f["kind"] == kind && t >= t_s)
            .then(|| (t, f["what"].as_str().unwrap().to_string()))
    })
}

fn assert_no_shared_memory_left(bilateral_pid: u32) {
    let left = bilateral_tests::shared_memory_under(&format!("bl{bilateral_pid}t"));
    assert!(left.is_empty(), "stale shared memory left: {left:?}");
}

#[test]
fn inference_killed_the_controller_holds_the_slave_within_the_bound() {
    let dir = tempfile::tempdir().unwrap();
    let k = run_and_kill(
        dir.path(),
        "bilateral-inference",
        // A 200 ms hardware watchdog keeps a preempted controller from making the hardware
        // free-run (which would cost a sample): this test needs the whole recording.
        // The deadline-miss policy counts only: a stall of this loaded VM (≥ 50 ms, 50 missed
        // periods) would otherwise stop the slave first, for its own good reason.
        "[inference]\non_failure = \"continue\"\n[hardware]\nwatchdog_ms = 200.0\n[controller]\nmiss_policy = \"count\"\n",
    );
    // The set ran to its end, one trial in safe stop: exit status 1 ("some trials faulted";
    // 2 is "could not run"), and the console says when and why.
    assert_eq!(k.output.status.code(), Some(1), "{}", text(&k.output));
    let console = text(&k.output);
    assert!(
        console.contains("SAFE STOP at") && console.contains("inference stale"),
        "{console}"
    );
    assert!(
        console.contains("1 of 1 trials ended in safe stop"),
        "{console}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(k.trial.join("summary.json")).unwrap())
            .unwrap();
    assert!(s["safe_stop_s"].as_f64().unwrap() > 0.5, "{s}");
    let r = report(&k.trial);
    let died = exit_time(&r, "inference");
    let (stop, what) = first_fault(&r, "controller", "safe stop").expect("safe stop reported");
    assert!(what.contains("inference stale"), "{what}");
    // ≤ 60 cycles after the last command, which was ≤ 20 cycles before the death; plus the
    // supervisor's 2 ms polling of exits and this VM's wake-up tails.
    let detected = stop - died;
    assert!(
        (-0.025..=0.1).contains(&detected),
        "safe stop {detected:.3} s after the death"
    );
    assert!(
        r["verdict"].as_str().unwrap().contains("inference died"),
        "{r}"
    );
    // The run went on to its end: every sample recorded, the slave held from the stop on.
    let samples: Vec<SampleRecord> = read_npy(k.trial.join("samples.npy")).unwrap();
    assert_eq!(samples.len(), 3001);
    let from = samples
        .iter()
        .position(|s| s.mode == ControlMode::SafeStop as u32)
        .expect("safe stop recorded");
    assert!(FaultFlags::from_bits(samples[from].faults).contains(FaultFlags::INFERENCE_STALE));
    let hold = samples[from].theta_s();
    let max = SafetyLimits::DEFAULT.max_torque_nm;
    for s in &samples[from..] {
        assert_eq!(s.mode, ControlMode::SafeStop as u32, "safe stop is latched");
        for j in 0..3 {
            assert!(
                (s.theta_s()[j] - hold[j]).abs() < 0.005,
                "slave moved in safe stop"
            );
            assert!(
                s.motor_s()[j].abs() <= max[j] + 1e-12,
                "torque beyond the limit"
            );
        }
    }
    assert_no_shared_memory_left(k.bilateral_pid);
}

#[test]
fn controller_killed_the_hardware_applies_zero_torque_within_its_watchdog() {
    let dir = tempfile::tempdir().unwrap();
    let k = run_and_kill(
        dir.path(),
        "bilateral-controller",
        "[controller]\non_failure = \"continue\"\n[recorder]\non_failure = \"continue\"\n",
    );
    // The processes ran to their end, but without a controller there is no state to record:
    // the trial fails loudly on its incomplete recording and stays partial.
    let msg = text(&k.output);
    assert!(!k.output.status.success(), "{msg}");
    assert!(msg.contains("expected 3001"), "{msg}");
    assert!(k.trial.ends_with(".trial-000.partial"));
    let r = report(&k.trial);
    let died = exit_time(&r, "controller");
    // The supervisor notes an exit within its 2 ms poll, so the trip may precede it a little.
    let (tripped, what) =
        first_fault_after(&r, "hardware", "fault", died - 0.01).expect("watchdog reported");
    assert!(what.contains("hardware watchdog"), "{what}");
    let detected = tripped - died;
    assert!(
        (-0.01..=0.05).contains(&detected),
        "zero torque {detected:.3} s after the death (watchdog 5 ms)"
    );
    let verdict = r["verdict"].as_str().unwrap();
    assert!(verdict.contains("controller died"), "{verdict}");
    // The hardware ran its trial to the end on its own clock and finished cleanly.
    let hw = r["exits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["role"] == "hardware")
        .unwrap()
        .clone();
    assert_eq!(hw["success"], true, "{hw}");
    let log = std::fs::read_to_string(k.trial.join("logs/hardware.log")).unwrap();
    assert!(log.contains("applying zero torque"), "{log}");
    assert_no_shared_memory_left(k.bilateral_pid);
}

#[test]
fn hardware_killed_the_controller_holds_then_stops() {
    let dir = tempfile::tempdir().unwrap();
    // 200 ms hardware watchdog: the run must not end on its own (a VM preemption tripping a
    // 5 ms watchdog loses a sample and fails the recording) before the kill; and the
    // deadline-miss policy counts only, or a stall of this loaded VM (≥ 50 missed periods)
    // could stop the slave before the hardware's death does.
    let k = run_and_kill(
        dir.path(),
        "bilateral-sim",
        "[hardware]\nwatchdog_ms = 200.0\n[controller]\nmiss_policy = \"count\"\n",
    );
    let msg = text(&k.output);
    assert!(
        !k.output.status.success(),
        "a lost hardware fails the run: {msg}"
    );
    assert!(msg.contains("hardware failed"), "{msg}");
    let r = report(&k.trial);
    let died = exit_time(&r, "hardware");
    let (stop, what) = first_fault(&r, "controller", "safe stop").expect("safe stop reported");
    assert!(what.contains("stale sensor"), "{what}");
    let detected = stop - died;
    assert!(
        (-0.01..=0.05).contains(&detected),
        "safe stop {detected:.3} s after the hardware died (bound: 6 cycles)"
    );
    assert!(
        r["verdict"].as_str().unwrap().contains("hardware died"),
        "{r}"
    );
    // The recording up to the fault is complete (no cycle missing) and readable. The kill
    // comes 1 s after the hardware process appears; how much of that second it sampled
    // depends on the machine's load (882 samples seen under two training jobs), so only a
    // floor well below it is asserted.
    let samples: Vec<SampleRecord> = read_npy(k.trial.join("samples.npy")).unwrap();
    assert!(samples.len() > 500, "{} samples kept", samples.len());
    assert!(
        samples.windows(2).all(|w| w[1].cycle == w[0].cycle + 1),
        "the recording has a gap before the fault"
    );
    assert_no_shared_memory_left(k.bilateral_pid);
}

#[test]
fn recorder_killed_the_run_stops_in_order_with_a_report() {
    let dir = tempfile::tempdir().unwrap();
    let k = run_and_kill(
        dir.path(),
        "bilateral-recorder",
        "[hardware]\nwatchdog_ms = 200.0\n",
    );
    let msg = text(&k.output);
    assert!(!k.output.status.success());
    assert!(msg.contains("recorder failed"), "{msg}");
    let r = report(&k.trial);
    let exits = r["exits"].as_array().unwrap();
    assert_eq!(exits.len(), 4, "{r}");
    for role in ["inference", "controller", "hardware"] {
        let x = exits.iter().find(|x| x["role"] == role).unwrap();
        assert_eq!(x["stopped_by_supervisor"], true, "{x}");
    }
    // Stopped in the safe order: inference, controller, then the hardware.
    let t = |role| exit_time(&r, role);
    assert!(t("inference") <= t("controller") && t("controller") <= t("hardware"));
    assert!(
        !k.trial.ends_with("trial-000"),
        "a broken trial never looks complete"
    );
    assert_no_shared_memory_left(k.bilateral_pid);
}

/// The processes `pid` started.
fn children_of(pid: u32) -> Vec<i32> {
    bilateral_tests::children_of(pid)
        .into_iter()
        .map(|(p, _)| p)
        .collect()
}

/// kill -9 of the supervisor itself: every child learns of it at once (parent-death signal)
/// and takes its ordered, safe path — none drives the robot on as an orphan to the end of a
/// long trial (before, the four children ran on under PID 1 for the whole `--duration-s`).
#[test]
fn supervisor_killed_every_child_stops_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut child = start_run(&out, "60", None);
    std::thread::sleep(Duration::from_millis(300));
    let children = children_of(child.id());
    assert!(
        children.len() >= 4,
        "recorder, controller, inference and hardware run: {children:?}"
    );
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let killed = Instant::now();
    let alive = |p: &i32| {
        // A zombie re-parented to init is reaped at once; a live orphan keeps running.
        std::fs::read_to_string(format!("/proc/{p}/stat"))
            .map(|s| {
                !s.rsplit_once(')')
                    .is_some_and(|(_, r)| r.trim_start().starts_with('Z'))
            })
            .unwrap_or(false)
    };
    while children.iter().any(alive) {
        assert!(
            killed.elapsed() < Duration::from_secs(2),
            "children still running 2 s after the supervisor died: {:?}",
            children.iter().filter(|p| alive(p)).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    println!(
        "all {} children gone {:.0} ms after the supervisor's death",
        children.len(),
        killed.elapsed().as_secs_f64() * 1e3
    );
}

/// After a run whose `bilateral` died (kill -9, power loss), a plain `bilateral clean` finds
/// its shared memory by the supervisor's pid in the prefix and removes it, and leaves alone
/// the files of a run whose supervisor lives.
#[test]
fn plain_clean_removes_the_shared_memory_of_dead_runs_only() {
    let dead = Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    let _ = { dead }.wait();
    let dead_file = PathBuf::from(format!("/dev/shm/bl{dead_pid}s1g0_test_leftover"));
    let live_file = PathBuf::from(format!("/dev/shm/bl{}t0g0_test_live", std::process::id()));
    std::fs::write(&dead_file, b"x").unwrap();
    std::fs::write(&live_file, b"x").unwrap();
    let o = Command::new(bin("bilateral"))
        .arg("clean")
        .output()
        .unwrap();
    let console = text(&o);
    let live_kept = live_file.exists();
    let _ = std::fs::remove_file(&live_file);
    assert!(o.status.success(), "{console}");
    assert!(
        !dead_file.exists(),
        "the dead run's file is removed: {console}"
    );
    assert!(console.contains(&format!("bl{dead_pid}s1g0_")), "{console}");
    assert!(live_kept, "a live run's file is kept: {console}");
}

/// A 200 ms stall of inference (SIGSTOP, then SIGCONT) in a realtime run is seen and counted
/// by inference itself — about ten 20 ms periods that never ran, a deadline miss with the
/// stall's length — besides the controller's stale-command safe stop.
#[test]
fn an_inference_stall_is_counted_by_inference_itself() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let cfg = dir.path().join("config.toml");
    std::fs::write(&cfg, "[hardware]\nwatchdog_ms = 200.0\n").unwrap();
    let child = start_run(&out, "3", Some(&cfg));
    let marker = out.to_string_lossy().to_string();
    std::thread::sleep(Duration::from_secs(1));
    let pid = pid_of("bilateral-inference", &marker).expect("inference runs");
    let pid = nix::unistd::Pid::from_raw(pid);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGSTOP).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGCONT).unwrap();
    let output = child.wait_with_output().unwrap();
    let trial = if out.join("trial-000").exists() {
        out.join("trial-000")
    } else {
        out.join(".trial-000.partial")
    };
    let timing: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(trial.join("timing-inference.json")).unwrap(),
    )
    .unwrap_or_else(|e| panic!("{e}: {}", text(&output)));
    let skipped = timing["skipped_periods"].as_u64().unwrap();
    assert!((6..=14).contains(&skipped), "{timing}");
    assert!(timing["deadline_misses"].as_u64().unwrap() >= 1, "{timing}");
    let worst = timing["worst_misses"][0]["lateness_ns"].as_u64().unwrap();
    assert!(
        worst > 120_000_000,
        "the stall's length is the worst miss: {timing}"
    );
}
