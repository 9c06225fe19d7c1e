//! Loss and crashes through the real processes: the recorder refuses a gap, and a hardware
//! process killed mid-set leaves every finished trial complete and the broken one unfinished.

use bilateral_tests::{bin, text};
use dataset::{read_npy, SampleRecord};
use shared::ipc::{self, Delivery, Topic};
use shared::msg::{BilateralState, WorldBatch, WorldSample};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A drawing recorder of `cycles` into `out` under `prefix`, its output captured.
fn spawn_recorder(out: &Path, prefix: &str, cycles: u64, extra: &[&str]) -> Child {
    Command::new(bin("bilateral-recorder"))
        .args(["--out", out.to_str().unwrap(), "--task", "drawing"])
        .args(["--cycles", &cycles.to_string(), "--prefix", prefix])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn the_recorder_fails_loudly_on_a_gap() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("bl_gap_{}_", std::process::id());
    let rec = spawn_recorder(dir.path(), &prefix, 200, &[]);
    // Publish once the recorder is subscribed.
    let node = ipc::node("test_publisher", &prefix).unwrap();
    let state = BilateralState::publisher(&node, Delivery::Lossless).unwrap();
    let world = WorldBatch::publisher(&node, Delivery::Lossless).unwrap();
    let t0 = Instant::now();
    // Both subscriptions must exist, or the first world samples would go nowhere.
    while ipc::subscriber_count::<BilateralState>(&node).unwrap() == 0
        || ipc::subscriber_count::<WorldBatch>(&node).unwrap() == 0
    {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "recorder never subscribed"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    // The world in batches as the simulator sends them: a full one, then a short one ending
    // at the gap (what a simulator sends when its run ends early), then the rest.
    let mut batch = WorldBatch::default();
    for cycle in (0..50).chain(53..100) {
        ipc::send(
            &state,
            BilateralState {
                cycle,
                ..Default::default()
            },
        );
        batch.push(WorldSample {
            cycle,
            ..Default::default()
        });
        if batch.is_full() || cycle == 49 || cycle == 99 {
            ipc::send(&world, batch);
            batch.clear();
        }
    }
    let out = rec.wait_with_output().unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a gap must fail the recording");
    assert!(
        msg.contains("expected cycle 50, got 53 (3 samples lost)"),
        "the error names the gap: {msg}"
    );
    // What arrived before the gap is kept, in a valid file, for inspection.
    let kept: Vec<SampleRecord> = read_npy(dir.path().join("samples.npy")).unwrap();
    assert_eq!(kept.len(), 50);
    // Our own node first: a prefix's files are removed only once no node of it lives.
    drop((state, world, node));
    let _ = ipc::remove_run_files(&prefix);
}

/// The failure iceoryx2 0.10 makes now and then with fresh processes (docs/status.md), made on
/// purpose: a world publisher that exists but never sends, and every state. The recorder must
/// exit with the status that tells the set runner to run the trial again (and only that one),
/// and say which subscriber was left without its publisher.
#[test]
fn a_recorder_never_connected_to_the_world_says_so_with_its_own_exit_status() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("bl_unconnected_{}_", std::process::id());
    let rec = spawn_recorder(dir.path(), &prefix, 400, &["--stall-timeout-s", "0.5"]);
    let node = ipc::node("test_publisher", &prefix).unwrap();
    let state = BilateralState::publisher(&node, Delivery::Lossless).unwrap();
    let _silent_world = WorldBatch::publisher(&node, Delivery::Lossless).unwrap();
    let t0 = Instant::now();
    while ipc::subscriber_count::<BilateralState>(&node).unwrap() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "recorder never subscribed"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    for cycle in 0..400 {
        ipc::send(
            &state,
            BilateralState {
                cycle,
                ..Default::default()
            },
        );
    }
    let out = rec.wait_with_output().unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(i32::from(shared::process::EXIT_UNCONNECTED)),
        "{msg}"
    );
    assert!(
        msg.contains("400 states and 0 world samples")
            && msg.contains("the world subscriber was never connected")
            && msg.contains("reopening the world subscriber (3 of 3"),
        "{msg}"
    );
    drop((state, _silent_world, node));
    let _ = ipc::remove_run_files(&prefix);
}

fn pids_of(name: &str, marker: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(name) && cmd.contains(marker) {
            pids.push(pid);
        }
    }
    pids
}

#[test]
fn a_crash_mid_set_leaves_every_finished_trial_readable() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("set");
    let out_s = out.to_str().unwrap().to_string();
    // This test is about a crash, not about this VM's scheduling: a hardware watchdog of
    // 200 ms keeps a preempted controller (a few ms on a loaded 2-core machine) from making
    // the hardware free-run, which would fail the recording on the gap before the crash.
    let cfg = dir.path().join("config.toml");
    std::fs::write(&cfg, "[hardware]\nwatchdog_ms = 200.0\n").unwrap();
    let mut child = Command::new(bin("bilateral"))
        .arg("--config")
        .arg(&cfg)
        .args([
            "teleop", "--task", "drawing", "--trials", "3", "--clock", "realtime",
        ])
        .args(["--duration-s", "1.5", "--out", &out_s])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until trial 2 runs, then kill its hardware process without warning.
    let t0 = Instant::now();
    loop {
        if let Ok(Some(status)) = child.try_wait() {
            let o = child.wait_with_output().unwrap();
            panic!("the set ended ({status}) before trial 2: {}", text(&o));
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "trial 2 never started"
        );
        if out.join("trial-001").exists() && out.join(".trial-002.partial").exists() {
            let pids = pids_of("bilateral-sim", &out_s);
            if let Some(&pid) = pids.first() {
                std::thread::sleep(Duration::from_millis(300));
                let _ = nix::sys::signal::kill(
                    nix::unistd::Pid::from_raw(pid),
                    nix::sys::signal::Signal::SIGKILL,
                );
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    // The set ran to its end with trial 2 lost: exit status 1, and its line says why.
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("trial-002")
            && text(&o).contains("LOST")
            && text(&o).contains("hardware failed"),
        "the console names the lost trial and the process: {}",
        text(&o)
    );
    for t in ["trial-000", "trial-001"] {
        let s: Vec<SampleRecord> = read_npy(out.join(t).join("samples.npy")).unwrap();
        assert_eq!(s.len(), 1501, "{t} is complete");
        assert!(out.join(t).join("summary.json").exists());
    }
    assert!(
        !out.join("trial-002").exists(),
        "the broken trial does not look finished"
    );
    assert!(
        out.join(".trial-002.partial").exists(),
        "its data is kept for inspection"
    );
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("index.json")).unwrap()).unwrap();
    assert_eq!(index["trials_done"], 3);
    assert_eq!(index["lost"], 1);
    assert!(
        index["trials"][2]["lost"]
            .as_str()
            .is_some_and(|r| r.contains("hardware failed")),
        "{index}"
    );
    assert!(
        pids_of("bilateral-", &out_s).is_empty(),
        "no process of the set is left running"
    );
}
