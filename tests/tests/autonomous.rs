//! `bilateral run` through the real processes: recorder, inference (ONNX Runtime), controller
//! and sim over iceoryx2, in lockstep. The ONNX Runtime library comes from `bash onnx/setup.sh`
//! (or $ORT_DYLIB_PATH).

use bilateral_tests::{bilateral, repo_file, text};
use dataset::{read_npy, SampleRecord};
use shared::msg::{ControlMode, FaultFlags};

fn run(model: &str, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let model = repo_file(model);
    let mut args = vec![
        "run",
        "--model",
        model.to_str().unwrap(),
        "--task",
        "drawing",
        "--seed",
        "3",
        "--duration-s",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    bilateral(&args)
}

fn max_motion(samples: &[SampleRecord], from: usize) -> f64 {
    let start = samples[from].theta_s();
    samples[from..]
        .iter()
        .flat_map(|r| (0..3).map(move |j| (r.theta_s()[j] - start[j]).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn a_model_that_predicts_rest_holds_the_slave_in_autonomous_mode() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("hold");
    let o = run("services/inference/tests/fixtures/hold.onnx", &out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let samples: Vec<SampleRecord> = read_npy(out.join("trial-000/samples.npy")).unwrap();
    assert_eq!(samples.len(), 1001, "every 1 ms sample recorded");
    assert!(
        samples
            .iter()
            .all(|r| r.mode == ControlMode::Autonomous as u32),
        "the whole run is autonomous, never safe stop"
    );
    // The S2S hold model commands "stay where you are": the slave moves less than 10 mrad.
    let motion = max_motion(&samples, 0);
    assert!(motion < 0.01, "slave moved {motion} rad under a hold model");
    let timing: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("trial-000/timing-inference.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        timing["cycles"], 51,
        "one step per 20 ms over 1 s, cycle 0 included"
    );
    let run_json = std::fs::read_to_string(out.join("trial-000/run.json")).unwrap();
    assert!(
        run_json.contains("s2s (teacher-forcing, 2 × 4 LSTM"),
        "{run_json}"
    );
}

#[test]
fn a_model_that_emits_nan_is_never_sent_and_the_slave_is_held() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nan");
    let o = run(
        "services/inference/tests/fixtures/nan-at-run-time.onnx",
        &out,
        &[],
    );
    let msg = text(&o);
    assert!(!o.status.success(), "a NaN model must fail the run: {msg}");
    assert!(
        msg.contains("inference failed") && msg.contains("non-finite state_out value theta_s1"),
        "{msg}"
    );
    assert!(
        !out.join("trial-000").exists(),
        "a failed trial never looks complete"
    );
    // The recording of the failed trial is kept in its partial folder: the controller was in
    // safe stop from the first model step on, and the slave stayed put.
    let samples: Vec<SampleRecord> = read_npy(out.join(".trial-000.partial/samples.npy")).unwrap();
    assert_eq!(samples.len(), 1001);
    let stop = samples
        .iter()
        .position(|r| r.mode == ControlMode::SafeStop as u32)
        .expect("safe stop entered");
    assert!(
        stop <= 1,
        "safe stop at cycle {stop}, expected right after the first step"
    );
    assert!(FaultFlags::from_bits(samples[stop].faults).contains(FaultFlags::MODEL_INVALID));
    assert!(samples[stop..]
        .iter()
        .all(|r| r.mode == ControlMode::SafeStop as u32));
    let motion = max_motion(&samples, stop);
    assert!(motion < 0.01, "slave moved {motion} rad in safe stop");
}

/// An autonomous recording says what the model did: every 20 ms prediction, the command the
/// controller applied at 1 ms (held, or ramped with `--interpolate`), and a summary about the
/// model rather than the idle master.
#[test]
fn an_autonomous_recording_holds_every_prediction_and_the_applied_command() {
    let dir = tempfile::tempdir().unwrap();
    for interpolate in [false, true] {
        let out = dir.path().join(format!("model-{interpolate}"));
        let extra: &[&str] = if interpolate { &["--interpolate"] } else { &[] };
        let o = run("onnx/models/drawing-sm2sm-ar.onnx", &out, extra);
        assert!(o.status.success(), "{}", text(&o));
        let samples: Vec<SampleRecord> = read_npy(out.join("trial-000/samples.npy")).unwrap();
        assert!(samples
            .iter()
            .all(|r| r.mode == ControlMode::Autonomous as u32));
        // A new prediction every 20 cycles, numbered through.
        let starts: Vec<usize> = (1..samples.len())
            .filter(|&k| samples[k].model_steps != samples[k - 1].model_steps)
            .collect();
        assert!(starts.len() >= 48, "{} predictions in 1 s", starts.len());
        for w in starts.windows(2) {
            assert_eq!(w[1] - w[0], 20, "a prediction every 20 ms");
            assert_eq!(samples[w[1]].model_steps, samples[w[0]].model_steps + 1);
        }
        // Before the first, the slave holds its start pose and no prediction exists.
        let first = starts[0];
        assert!(samples[..first]
            .iter()
            .all(|r| r.model_steps == 0 && r.theta_pred1.is_nan()));
        assert_eq!(samples[0].theta_cmd(), samples[0].theta_s());
        let pred = |r: &SampleRecord| [r.theta_pred1, r.theta_pred2, r.theta_pred3];
        for w in starts.windows(2) {
            let (a, b) = (&samples[w[0]], &samples[w[1] - 1]);
            // One prediction held over its 20 cycles.
            assert_eq!(pred(a), pred(b));
            if interpolate {
                // The command ramps from the previous prediction and reaches this one within
                // one period.
                let gap = |r: &SampleRecord| {
                    (0..3)
                        .map(|j| (r.theta_cmd()[j] - pred(r)[j]).abs())
                        .fold(0.0, f64::max)
                };
                assert!(gap(b) < 1e-12, "reached at the period's end: {}", gap(b));
                assert!(gap(a) > 0.0, "still ramping at the period's start");
            } else {
                assert!(samples[w[0]..w[1]].iter().all(|r| r.theta_cmd() == pred(r)));
            }
        }
        // The model moves the slave's command, not the idle master.
        let m0 = samples[0].theta_m();
        let moved = samples
            .iter()
            .map(|r| (r.theta_cmd()[1] - m0[1]).abs())
            .fold(0.0, f64::max);
        assert!(moved > 0.01, "the model's command moved {moved} rad");
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("trial-000/summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["command_source"], "model");
        assert!(summary["master_lead_s"].is_null(), "{summary}");
        assert_eq!(
            summary["model"]["predictions"],
            samples.last().unwrap().model_steps
        );
        let tracking = summary["sync_rms_rad"][1].as_f64().unwrap();
        assert!(
            tracking < 0.05,
            "the slave tracks the command to {tracking} rad"
        );
        let console = text(&o);
        assert!(
            console.contains("tracking") && !console.contains("master leads"),
            "{console}"
        );
        assert!(out.join("schema.json").exists());
    }
}

/// The hardening issue's case: a model that declares ranges of ±1000 (it would predict 500 rad
/// and 500 N·m inside its own range) is refused before any process starts, naming the value
/// and the robot's limit.
#[test]
fn a_model_whose_ranges_lie_beyond_the_robot_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("huge");
    let o = run(
        "services/inference/tests/fixtures/huge-range.onnx",
        &out,
        &[],
    );
    let msg = text(&o);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(
        msg.contains("model refused")
            && msg.contains("theta_s1")
            && msg.contains("soft joint limits"),
        "{msg}"
    );
    assert!(!out.join("trial-000").exists() && !out.join(".trial-000.partial").exists());
}

/// A model with a plausible declared range whose predictions leave the robot's limits while
/// staying inside the inference process's margin (1.26 rad, 0.9 N·m) is stopped by the
/// controller at its first command: the slave held inside its soft limits, exit status 1 with
/// the cause on the console, and a report that is not clean.
#[test]
fn a_model_commanding_beyond_the_robot_is_stopped_and_never_reported_clean() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("beyond");
    let o = run(
        "services/inference/tests/fixtures/beyond-robot.onnx",
        &out,
        &[],
    );
    let msg = text(&o);
    assert_eq!(o.status.code(), Some(1), "{msg}");
    assert!(
        msg.contains("SAFE STOP at") && msg.contains("invalid model output"),
        "{msg}"
    );
    let samples: Vec<SampleRecord> = read_npy(out.join("trial-000/samples.npy")).unwrap();
    let stop = samples
        .iter()
        .position(|r| r.mode == ControlMode::SafeStop as u32)
        .expect("safe stop entered");
    assert!(
        stop <= 1,
        "safe stop at cycle {stop}: the first command is refused"
    );
    let limits = shared::params::SafetyLimits::DEFAULT;
    for r in &samples {
        for j in 0..3 {
            assert!(
                (limits.joint_min_rad[j]..=limits.joint_max_rad[j]).contains(&r.theta_s()[j]),
                "θs{} = {} beyond its soft limit",
                j + 1,
                r.theta_s()[j]
            );
        }
        assert!(!FaultFlags::from_bits(r.faults).contains(FaultFlags::JOINT_LIMIT));
    }
    assert!(max_motion(&samples, stop) < 0.01, "the slave is held");
    let report = std::fs::read_to_string(out.join("trial-000/report.txt")).unwrap();
    assert!(
        report.contains("NOT CLEAN") && report.contains("invalid model output"),
        "{report}"
    );
}

#[test]
fn a_model_that_always_emits_nan_fails_its_warm_up() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nan");
    let o = run("services/inference/tests/fixtures/nan.onnx", &out, &[]);
    let msg = text(&o);
    assert!(!o.status.success());
    assert!(
        msg.contains("inference exited before it was ready")
            && msg.contains("warming up")
            && msg.contains("non-finite state_out value theta_s1"),
        "{msg}"
    );
    assert!(!out.join("trial-000").exists());
}

#[test]
fn a_broken_or_wrong_model_is_refused_before_any_process_starts() {
    let dir = tempfile::tempdir().unwrap();
    for (model, expect) in [
        (
            "services/inference/tests/fixtures/wrong-shape.onnx",
            "state_in",
        ),
        (
            "services/inference/tests/fixtures/missing-key.onnx",
            "bilateral.output_max",
        ),
    ] {
        let out = dir.path().join("x");
        let o = run(model, &out, &[]);
        let msg = text(&o);
        assert!(!o.status.success());
        assert!(
            msg.contains("model refused") && msg.contains(expect),
            "{msg}"
        );
        assert!(!out.exists(), "nothing written for a refused model");
    }
    let model = repo_file("services/inference/tests/fixtures/hold.onnx");
    let o = bilateral(&[
        "run",
        "--model",
        model.to_str().unwrap(),
        "--task",
        "erasing",
        "--out",
        dir.path().join("y").to_str().unwrap(),
    ]);
    let msg = text(&o);
    assert!(
        !o.status.success()
            && msg.contains("bilateral.task is drawing, but the run expects erasing"),
        "{msg}"
    );
}

/// The shipped SM2SM-AR model draws along the ruler on its own, at every learned inclination.
#[test]
fn the_shipped_sm2sm_ar_model_draws_along_the_ruler() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo_file("onnx/models/drawing-sm2sm-ar.onnx");
    let out = dir.path().join("sm2sm");
    let o = bilateral(&[
        "run",
        "--model",
        model.to_str().unwrap(),
        "--task",
        "drawing",
        "--trials",
        "3",
        "--seed",
        "900",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    for t in 0..3 {
        let s = bilateral_tests::summary(&out.join(format!("trial-{t:03}")));
        assert_eq!(s["success"], true, "trial {t}: {s}");
        assert!(s["line_along_edge_m"].as_f64().unwrap() >= 0.05, "{s}");
    }
    // In realtime: tests/tests/autonomous_realtime.rs, a binary of its own, so that no
    // lockstep test spins on the two cores beside it.
}

/// The shipped proposed letter-B model writes B five times in a row on its own, at the height
/// it never saw (65 mm), within the default length of an autonomous run (the protocol's 20 s).
#[test]
fn the_shipped_letter_b_sm2sm_ar_model_writes_five_bs_in_a_row() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo_file("onnx/models/writing-40letters-B-sm2sm-ar.onnx");
    let out = dir.path().join("b");
    let o = bilateral(&[
        "run",
        "--model",
        model.to_str().unwrap(),
        "--task",
        "writing",
        "--condition",
        "height=65,letter=B",
        "--trials",
        "2",
        "--seed",
        "900",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    for t in 0..2 {
        let s = bilateral_tests::summary(&out.join(format!("trial-{t:03}")));
        assert_eq!(s["success"], true, "trial {t}: {s}");
    }
}

/// `bilateral-inference --check` prints the whole contract a model file carries: every field
/// and every input and output value with its unit and trained range.
#[test]
fn check_prints_the_whole_contract() {
    let model = repo_file("onnx/models/drawing-sm2sm-ar.onnx");
    let o = std::process::Command::new(bilateral_tests::bin("bilateral-inference"))
        .args(["--check", "--model"])
        .arg(&model)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", text(&o));
    for field in [
        "kind",
        "training",
        "task",
        "conditions",
        "network",
        "step period",
        "priming",
        "epochs",
        "dataset",
    ] {
        assert!(
            out.lines().any(|l| l.trim_start().starts_with(field)),
            "{field}: {out}"
        );
    }
    // sm2sm: 18 inputs and 18 outputs, each with its unit and range.
    assert_eq!(
        out.lines()
            .filter(|l| l.trim_start().starts_with("input "))
            .count(),
        18,
        "{out}"
    );
    assert_eq!(
        out.lines()
            .filter(|l| l.trim_start().starts_with("output "))
            .count(),
        18,
        "{out}"
    );
    assert!(out.contains("theta_s1   rad    trained"), "{out}");
}
