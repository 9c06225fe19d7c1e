//! `bilateral conformance` against the drivers of this repository: the simulator and the
//! replay driver conform; the deliberately broken test driver fails every check, each with
//! its own reason. And the controller re-run over the replay driver reproduces the recorded
//! state.

use bilateral_tests::{bilateral, bin, text};
use dataset::{read_npy, SampleRecord};
use std::path::Path;

/// The line of check `name` in a conformance report.
fn line<'a>(report: &'a str, name: &str) -> &'a str {
    report
        .lines()
        .find(|l| l.trim_start()[4..].trim_start().starts_with(name))
        .unwrap_or_else(|| panic!("no line for {name}:\n{report}"))
}

fn conformance(driver: &str, extra: &[&str], driver_args: &[&str]) -> (bool, String) {
    let driver = bin(driver);
    let mut args = vec!["conformance", "--driver", driver.to_str().unwrap()];
    args.extend_from_slice(extra);
    args.push("--");
    args.extend_from_slice(driver_args);
    let o = bilateral(&args);
    (o.status.success(), text(&o))
}

const CHECKS: [&str; 7] = [
    "start-up",
    "timing",
    "cycle counters",
    "units and signs",
    "watchdog",
    "torque limits",
    "clean shut-down",
];

#[test]
fn the_simulator_conforms() {
    let (ok, report) = conformance(
        "bilateral-sim",
        &[],
        &["--task", "drawing", "--no-operator"],
    );
    assert!(ok, "{report}");
    for name in CHECKS {
        assert!(line(&report, name).contains("PASS"), "{name}:\n{report}");
    }
    assert!(report.contains("CONFORMS: 7 passed"), "{report}");
}

#[test]
fn the_broken_driver_fails_every_check_with_its_reason() {
    let (ok, report) = conformance("broken-driver", &[], &[]);
    assert!(!ok, "{report}");
    let expect = [
        ("timing", "too many late answers"),
        ("cycle counters", "gap 249 → 251"),
        ("units and signs", "slave joint 1: +0.030 N·m"),
        ("watchdog", "no sample flagged FLAG_WATCHDOG_TRIPPED"),
        ("torque limits", "not clamped"),
        ("clean shut-down", "still running"),
    ];
    for (name, why) in expect {
        let l = line(&report, name);
        assert!(
            l.contains("FAIL") && l.contains(why),
            "{name}: {l}\n{report}"
        );
    }
    assert!(line(&report, "units and signs").contains("inverted sign"));
    // Only the broken joint fails its sign check.
    assert!(!line(&report, "units and signs").contains("master joint"));
    // One fault at a time: a driver broken only in its sign fails only that check.
    let (ok, report) = conformance("broken-driver", &[], &["--break", "sign"]);
    assert!(!ok, "{report}");
    for name in CHECKS {
        let want = if name == "units and signs" {
            "FAIL"
        } else {
            "PASS"
        };
        assert!(line(&report, name).contains(want), "{name}:\n{report}");
    }
}

fn teleop(out: &Path, config: Option<&Path>) -> String {
    let mut args = vec![];
    if let Some(c) = config {
        args.extend(["--config", c.to_str().unwrap()]);
    }
    args.extend([
        "teleop",
        "--task",
        "drawing",
        "--trials",
        "1",
        "--seed",
        "3",
        "--duration-s",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let o = bilateral(&args);
    assert!(o.status.success(), "{}", text(&o));
    text(&o)
}

#[test]
fn the_controller_over_the_replay_driver_reproduces_the_recorded_state() {
    let dir = tempfile::tempdir().unwrap();
    let recorded = dir.path().join("recorded");
    teleop(&recorded, None);
    let samples = recorded.join("trial-000/samples.npy");
    // Re-run the controller on the recorded encoder angles (lockstep, no simulator).
    let config = dir.path().join("replay.toml");
    std::fs::write(
        &config,
        format!(
            "[hardware]\nprogram = {:?}\nargs = [\"--samples\", {:?}]\n[recorder]\nargs = [\"--world\", \"false\"]\n",
            bin("bilateral-replay"),
            samples
        ),
    )
    .unwrap();
    let replayed = dir.path().join("replayed");
    teleop(&replayed, Some(&config));
    let a: Vec<SampleRecord> = read_npy(&samples).unwrap();
    let b: Vec<SampleRecord> = read_npy(replayed.join("trial-000/samples.npy")).unwrap();
    assert_eq!(a.len(), 3001);
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.cycle, y.cycle);
        let pairs = [
            (x.theta_m(), y.theta_m()),
            (x.theta_s(), y.theta_s()),
            (
                [x.dtheta_m1, x.dtheta_m2, x.dtheta_m3],
                [y.dtheta_m1, y.dtheta_m2, y.dtheta_m3],
            ),
            (
                [x.dtheta_s1, x.dtheta_s2, x.dtheta_s3],
                [y.dtheta_s1, y.dtheta_s2, y.dtheta_s3],
            ),
            (x.tau_m(), y.tau_m()),
            (x.tau_s(), y.tau_s()),
            (x.motor_s(), y.motor_s()),
        ];
        for (p, q) in pairs {
            for j in 0..3 {
                worst = worst.max((p[j] - q[j]).abs());
            }
        }
    }
    assert!(worst <= 1e-9, "replayed state differs by {worst:e}");
    let log = std::fs::read_to_string(replayed.join("trial-000/logs/hardware.log")).unwrap();
    assert!(
        log.contains("3001 of 3001 rows played")
            && log.contains("recorded motor torque| 0.000e0 N·m"),
        "{log}"
    );

    // The replay driver also passes the suite (open loop: it does not move under torque).
    let (ok, report) = conformance(
        "bilateral-replay",
        &["--open-loop"],
        &["--samples", samples.to_str().unwrap()],
    );
    assert!(ok, "{report}");
    assert!(
        line(&report, "units and signs").contains("SKIP"),
        "{report}"
    );
    assert!(
        report.contains("CONFORMS: 6 passed, 0 failed, 1 skipped"),
        "{report}"
    );
}
