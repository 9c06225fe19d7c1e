//! Deadline misses through the real processes in realtime: a controller slowed by the
//! test-only injection flag shows exactly those misses, with their lateness, in the report; and
//! the safe-stop policy stops a controller that keeps missing.

use bilateral_tests::{bilateral, text};
use dataset::{read_npy, SampleRecord};
use shared::msg::{ControlMode, FaultFlags};

fn teleop(dir: &std::path::Path, config: &str) -> (std::process::Output, std::path::PathBuf) {
    let _slot = bilateral_tests::realtime_slot();
    let cfg = dir.join("config.toml");
    std::fs::write(&cfg, config).unwrap();
    let out = dir.join("run");
    let o = bilateral(&[
        "--config",
        cfg.to_str().unwrap(),
        "teleop",
        "--task",
        "drawing",
        "--clock",
        "realtime",
        "--duration-s",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    (o, out.join("trial-000"))
}

/// [`teleop`], rerun (3 attempts at most) while the run ended in a stale-sensor safe stop
/// before cycle `before`: a loaded machine can preempt the simulator past the controller's
/// stale-sensor limit (6 cycles), and that safe stop, recorded with its cause and cycle, takes
/// the run out of what the test measures. Any other ending is returned as it is. Returns the
/// output, the trial folder (the partial one if the recorder failed) and its report.json.
fn teleop_unless_starved(
    dir: &std::path::Path,
    config: &str,
    before: u64,
) -> (std::process::Output, std::path::PathBuf, serde_json::Value) {
    let mut attempt = 0;
    loop {
        let attempt_dir = dir.join(format!("attempt-{attempt}"));
        std::fs::create_dir_all(&attempt_dir).unwrap();
        let (o, trial) = teleop(&attempt_dir, config);
        let trial = if trial.exists() {
            trial
        } else {
            trial.with_file_name(".trial-000.partial")
        };
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(trial.join("report.json")).unwrap())
                .unwrap();
        let starved = r["faults"].as_array().unwrap().iter().any(|f| {
            f["kind"] == "safe stop"
                && f["what"].as_str().unwrap().contains("stale sensor")
                && f["cycle"].as_u64().unwrap() < before
        });
        attempt += 1;
        if !starved || attempt == 3 {
            return (o, trial, r);
        }
    }
}

#[test]
fn injected_overruns_appear_in_the_report_with_their_lateness() {
    let dir = tempfile::tempdir().unwrap();
    // Every 250th cycle busy-waits 3 ms: it finishes ≥ 2 ms after its 1 ms deadline. The
    // hardware watchdog is raised to 200 ms so neither that nor this VM's own preemption makes
    // the hardware free-run and lose a sample (the recording must stay complete).
    let (o, trial, r) = teleop_unless_starved(
        dir.path(),
        "[controller]\nmiss_policy = \"count\"\nargs = [\"--inject-delay-us\", \"3000\", \"--inject-every\", \"250\"]\n[hardware]\nwatchdog_ms = 200.0\n",
        u64::MAX,
    );
    assert!(o.status.success(), "{}", text(&o));
    let controller = &r["processes"][0];
    assert_eq!(controller["process"], "controller");
    let cycles = controller["cycles"].as_u64().unwrap();
    let injected: Vec<u64> = (1..cycles).filter(|t| t % 250 == 0).collect();
    assert!(injected.len() >= 7, "{cycles} cycles");
    let misses = r["misses"].as_array().unwrap();
    let controller_misses: Vec<(u64, f64)> = misses
        .iter()
        .filter(|m| m["process"] == "controller")
        .map(|m| {
            (
                m["cycle"].as_u64().unwrap(),
                m["lateness_us"].as_f64().unwrap(),
            )
        })
        .collect();
    for tick in &injected {
        let Some(&(_, late)) = controller_misses.iter().find(|(c, _)| c == tick) else {
            // The loop injects at the ticks it runs; a preemption that overran the period
            // before one skips that tick (its periods counted as missed), and then no delay
            // was injected there. Any other absence is a lost report.
            let passed_over = controller_misses
                .iter()
                .any(|&(c, late_us)| c < *tick && c + (late_us / 1000.0).ceil() as u64 >= *tick);
            assert!(
                passed_over,
                "the injected overrun at cycle {tick} is not reported: {controller_misses:?}"
            );
            continue;
        };
        assert!(
            (1900.0..20_000.0).contains(&late),
            "cycle {tick}: {late} µs late, expected ≥ 2000 µs"
        );
    }
    // The counts agree between the process's own histogram and the supervisor's events, and
    // include every injected overrun (this VM adds its own misses on top).
    let counted = controller["deadline_misses"].as_u64().unwrap();
    let events = misses
        .iter()
        .filter(|m| m["process"] == "controller")
        .count() as u64
        + r["misses_not_listed"].as_u64().unwrap();
    assert_eq!(counted, events, "histogram and events disagree");
    assert!(counted >= injected.len() as u64);
    let verdict = r["verdict"].as_str().unwrap();
    assert!(
        verdict.starts_with("NOT CLEAN") && verdict.contains("controller missed"),
        "{verdict}"
    );
    // `bilateral report` prints it again, and the PNG exists.
    let o = bilateral(&["report", trial.to_str().unwrap()]);
    assert!(o.status.success());
    assert!(
        text(&o).contains("worst controller cycles:"),
        "{}",
        text(&o)
    );
    assert!(std::fs::metadata(trial.join("jitter.png")).unwrap().len() > 10_000);
}

#[test]
fn the_safe_stop_policy_stops_a_controller_that_keeps_missing() {
    let dir = tempfile::tempdir().unwrap();
    // Every cycle takes 1.2 ms: 3 misses in a row latch the safe stop (before a late
    // controller can also run out of fresh samples, which would stop it for another reason). A controller that late
    // also skips sensor samples, so the recording has gaps; the recorder may fail on them and
    // the run goes on (on_failure = "continue") to show what the policy did.
    let (_, trial) = teleop(
        dir.path(),
        "[controller]\nmiss_policy = \"safe-stop\"\nmiss_run_limit = 3\nargs = [\"--inject-delay-us\", \"1200\", \"--inject-every\", \"1\"]\n[recorder]\non_failure = \"continue\"\n[hardware]\nwatchdog_ms = 200.0\n",
    );
    let trial = if trial.exists() {
        trial
    } else {
        trial.with_file_name(".trial-000.partial")
    };
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(trial.join("report.json")).unwrap()).unwrap();
    let stop = r["faults"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["kind"] == "safe stop")
        .unwrap_or_else(|| panic!("no safe stop in {r}"));
    assert!(
        stop["what"]
            .as_str()
            .unwrap()
            .contains("deadline-miss policy"),
        "{stop}"
    );
    // 3 late cycles in a row, from the first: the stop comes within the first cycles.
    assert!(stop["cycle"].as_u64().unwrap() < 100, "{stop}");
    let samples: Vec<SampleRecord> = read_npy(trial.join("samples.npy")).unwrap_or_default();
    if let Some(first) = samples
        .iter()
        .position(|s| s.mode == ControlMode::SafeStop as u32)
    {
        assert!(FaultFlags::from_bits(samples[first].faults).contains(FaultFlags::DEADLINE_POLICY));
    }
}

/// A long stall — a cycle that takes 250 ms, as a SIGSTOP or a long preemption would — is
/// 250 missed deadlines, not one: the periods it overran count, the default policy (safe stop
/// after 50 in a row) fires on it, and the report times the stall and the stop on one clock.
#[test]
fn one_long_stall_counts_every_period_it_skipped_and_fires_the_policy() {
    let dir = tempfile::tempdir().unwrap();
    // The hardware watchdog above the stall keeps the hardware from free-running (which
    // would lose samples); the recorder may still see a gap and is allowed to fail.
    let (_, trial, r) = teleop_unless_starved(
        dir.path(),
        "[controller]\nargs = [\"--inject-delay-us\", \"250000\", \"--inject-every\", \"1500\"]\n[recorder]\non_failure = \"continue\"\n[hardware]\nwatchdog_ms = 1000.0\n",
        1500,
    );
    let timing: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(trial.join("timing-controller.json")).unwrap(),
    )
    .unwrap();
    // Every 1500th tick stalls; a loaded machine can stretch the 2 s trial past tick 3000 and
    // a second stall, and adds periods of its own. Each stall must count the ≈ 249 periods it
    // overran, and nothing may be counted twice: a late cycle skips at most ⌈lateness / 1 ms⌉.
    let period_ns = 1_000_000.0;
    let worst = timing["worst_misses"].as_array().unwrap();
    let lateness: Vec<f64> = worst
        .iter()
        .map(|m| m["lateness_ns"].as_f64().unwrap())
        .collect();
    let stalls: Vec<f64> = lateness.iter().copied().filter(|l| *l > 200e6).collect();
    let others_worst = lateness
        .iter()
        .copied()
        .filter(|l| *l <= 200e6)
        .fold(0.0, f64::max);
    let misses = timing["deadline_misses"].as_u64().unwrap() as f64;
    let skipped = timing["skipped_periods"].as_u64().unwrap() as f64;
    let at_least: f64 = stalls.iter().map(|l| (l / period_ns).floor() - 1.0).sum();
    let at_most = stalls.iter().map(|l| (l / period_ns).ceil()).sum::<f64>()
        + (misses - stalls.len() as f64) * (others_worst / period_ns).ceil();
    assert!(
        !stalls.is_empty() && (at_least..=at_most).contains(&skipped),
        "{} stalls, {skipped} skipped periods, expected {at_least} … {at_most}: {timing}",
        stalls.len()
    );
    let stop = r["faults"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["kind"] == "safe stop")
        .unwrap_or_else(|| panic!("no safe stop in {r}"));
    assert!(
        stop["what"]
            .as_str()
            .unwrap()
            .contains("deadline-miss policy"),
        "{stop}"
    );
    // The stalled cycle was due ≈ 250 ms before the stop that ended it, on the same clock.
    let controller = r["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["process"] == "controller")
        .unwrap();
    let worst = &controller["worst"][0];
    assert!(
        worst["lateness_us"].as_f64().unwrap() > 200_000.0,
        "{worst}"
    );
    let gap = stop["t_s"].as_f64().unwrap() - worst["t_s"].as_f64().unwrap();
    assert!(
        (0.2..0.4).contains(&gap),
        "stall at {worst}, stop at {stop}: {gap:.3} s apart"
    );
}
