//! `cargo bench -p bilateral --bench teleop`: lockstep speed of a 3 s drawing trial through the
//! real processes, and the realtime controller's wake-up latency, each beside a baseline
//! measured in the same run:
//! - lockstep: the same sim and controller code closed in one process (no IPC, no process
//!   start) — the ceiling the multi-process run approaches;
//! - realtime: a bare `clock_nanosleep(TIMER_ABSTIME)` 1 kHz loop in this process with the same
//!   scheduling request — what the machine allows.

use controller::core::{BilateralController, ControllerConfig};
use shared::params::CONTROL_PERIOD_NS;
use shared::realtime::{self, RealtimeRequest};
use shared::task::{Condition, ReferenceLine};
use shared::time::{monotonic_ns, sleep_until_ns};
use shared::timing::CycleStats;
use sim::{SimConfig, Simulator};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const TRIALS: usize = 10;

fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("bench path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target dir")
        .to_path_buf()
}

fn in_process_trial(seed: u64) -> f64 {
    let cond = Condition::Drawing {
        inclination_deg: 20.0,
        line: ReferenceLine::B,
    };
    let t0 = Instant::now();
    let mut sim = Simulator::new(SimConfig::new(cond, seed)).expect("sim");
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &sim.sensor());
    loop {
        let s = sim.sensor();
        let out = ctrl.step(&s);
        sim.step(&out.command);
        if s.flags & shared::msg::SensorSample::FLAG_LAST != 0 {
            break;
        }
    }
    t0.elapsed().as_secs_f64()
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let bilateral = bin_dir().join("bilateral");
    assert!(
        bilateral.is_file(),
        "{} missing: run `cargo build --release --bins` first",
        bilateral.display()
    );
    let out = tempfile::tempdir().expect("temp dir");

    // Lockstep through the real processes (process start included), one trial per call.
    let mut multi = Vec::new();
    for i in 0..TRIALS {
        let dir = out.path().join(format!("l{i}"));
        let t0 = Instant::now();
        let o = Command::new(&bilateral)
            .args([
                "teleop",
                "--task",
                "drawing",
                "--condition",
                "inclination=20",
            ])
            .args(["--seed", &i.to_string(), "--out", dir.to_str().unwrap()])
            .output()
            .expect("bilateral");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        multi.push(t0.elapsed().as_secs_f64());
    }
    // The three processes alone (start to exit), and the controller's compute per cycle.
    let (mut procs, mut loop_only) = (Vec::new(), Vec::new());
    for i in 0..TRIALS {
        let read = |f: &str| -> serde_json::Value {
            let p = out.path().join(format!("l{i}/trial-000/{f}"));
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
        };
        procs.push(read("run.json")["processes_wall_s"].as_f64().unwrap());
        loop_only.push(
            read("timing-controller.json")["compute"]["p50_us"]
                .as_f64()
                .unwrap(),
        );
    }
    let mut single: Vec<f64> = (0..TRIALS as u64).map(in_process_trial).collect();
    let (m, s) = (percentile(&mut multi, 0.5), percentile(&mut single, 0.5));
    let p = percentile(&mut procs, 0.5);
    println!("lockstep, 3 s drawing trial ({TRIALS} trials, median)");
    println!("  {:<58} {:>9} {:>12}", "", "wall [s]", "× real time");
    println!(
        "  {:<58} {:>9.3} {:>12.0}",
        "sim + controller + recorder over iceoryx2, start to exit",
        p,
        3.0 / p
    );
    println!(
        "  {:<58} {:>9.3} {:>12.0}",
        "whole `bilateral teleop` command (+ judge, summary, PNG)",
        m,
        3.0 / m
    );
    println!(
        "  {:<58} {:>9.3} {:>12.0}",
        "baseline: same sim + controller in one process, no IPC",
        s,
        3.0 / s
    );
    println!("  ratio (processes / in-process wall): {:.1}", p / s);
    println!(
        "  controller compute per cycle, median of trial medians: {:.1} µs",
        percentile(&mut loop_only, 0.5)
    );

    // Realtime: one 3 s trial, then the bare sleep loop with the same request.
    let dir = out.path().join("rt");
    let o = Command::new(&bilateral)
        .args([
            "teleop", "--task", "drawing", "--clock", "realtime", "--seed", "1",
        ])
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .expect("bilateral");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("trial-000/timing-controller.json")).unwrap(),
    )
    .unwrap();
    let report = realtime::apply(&RealtimeRequest {
        fifo_priority: Some(80),
        cpu: None,
        lock_memory: true,
    });
    let mut stats = CycleStats::new();
    let mut due = monotonic_ns() + CONTROL_PERIOD_NS;
    for k in 0..3000u64 {
        sleep_until_ns(due);
        let woke = monotonic_ns();
        stats.record(k, due, woke, woke, due + CONTROL_PERIOD_NS);
        due += CONTROL_PERIOD_NS;
    }
    let base = stats.summary("baseline", "realtime", 1000.0);
    let w = &t["wake_latency"];
    println!("\nrealtime 1 kHz wake-up latency, 3000 cycles [µs]");
    println!(
        "  {:<44} {:>8} {:>8} {:>8} {:>8} {:>7}",
        "", "p50", "p99", "p99.9", "max", "misses"
    );
    println!(
        "  {:<44} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>7}",
        "controller (with sim + recorder running)",
        w["p50_us"].as_f64().unwrap(),
        w["p99_us"].as_f64().unwrap(),
        w["p999_us"].as_f64().unwrap(),
        w["max_us"].as_f64().unwrap(),
        t["deadline_misses"]
    );
    println!(
        "  {:<44} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>7}",
        "baseline: bare clock_nanosleep loop",
        base.wake_latency.p50_us,
        base.wake_latency.p99_us,
        base.wake_latency.p999_us,
        base.wake_latency.max_us,
        base.deadline_misses
    );
    println!(
        "  p99 ratio controller / baseline: {:.2}",
        w["p99_us"].as_f64().unwrap() / base.wake_latency.p99_us
    );
    for m in report.missing() {
        println!("  note: {m}");
    }
}
