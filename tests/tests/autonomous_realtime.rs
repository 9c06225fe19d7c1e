//! The shipped SM2SM-AR model in realtime: the same processes as tests/tests/autonomous.rs on
//! the wall clock. A binary of its own because cargo runs a binary's tests side by side, and
//! lockstep trials beside it (their processes spin) starve a realtime trial on two cores.

use bilateral_tests::{bilateral, repo_file, text};

/// The shipped SM2SM-AR model draws along the ruler on its own in realtime.
#[test]
fn the_shipped_sm2sm_ar_model_draws_along_the_ruler_in_realtime() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo_file("onnx/models/drawing-sm2sm-ar.onnx");
    // Through the same processes on the wall clock. A 200 ms hardware
    // watchdog: this VM preempts processes for several ms at times, and a tripped 5 ms watchdog
    // lets the hardware free-run, which loses a sample and fails the recording — a property of
    // the machine tested elsewhere (tests/tests/kill.rs), not of the model.
    //
    // A preemption of more than 5 ms can still make the controller miss 5 samples in a row, and
    // then it latches its safe stop, as it must: such an attempt is retried (up to 3), but only
    // if its report shows that safe stop; any other failure fails the test at once.
    let cfg = dir.path().join("config.toml");
    std::fs::write(&cfg, "[hardware]\nwatchdog_ms = 200.0\n").unwrap();
    let mut last = String::new();
    for attempt in 0..3 {
        let rt = dir.path().join(format!("rt{attempt}"));
        let o = bilateral(&[
            "--config",
            cfg.to_str().unwrap(),
            "run",
            "--model",
            model.to_str().unwrap(),
            "--task",
            "drawing",
            "--condition",
            "inclination=20",
            "--clock",
            "realtime",
            "--seed",
            "901",
            "--out",
            rt.to_str().unwrap(),
        ]);
        let trial = rt.join("trial-000");
        let s = bilateral_tests::summary(&trial);
        if o.status.success() {
            assert_eq!(s["success"], true, "a clean realtime run must draw: {s}");
            assert!(s["safe_stop_s"].is_null(), "{s}");
            return;
        }
        // The only failure this test forgives is a safe stop the machine's timing caused, and
        // the record must say which.
        let reason = s["safe_stop_reason"].as_str().unwrap_or("");
        let timing = [
            "deadline-miss policy",
            "stale sensor",
            "hardware watchdog",
            "inference stale",
        ];
        assert!(
            o.status.code() == Some(1) && timing.iter().any(|t| reason.contains(t)),
            "realtime failed without a timing fault (reason {reason:?}): {s}\n{}",
            text(&o)
        );
        let report = std::fs::read_to_string(trial.join("report.txt")).unwrap();
        assert!(report.contains("safe stop at"), "{report}");
        last = report;
    }
    panic!("three realtime attempts ended in a safe stop; the last report:\n{last}");
}
