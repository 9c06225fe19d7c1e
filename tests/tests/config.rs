//! One source for every setting: the supervisor hands the resolved system configuration whole
//! to each process (`--config logs/system.toml`), each process runs with its own section, and
//! a process refuses a bad file naming the file and the key. Through the real processes.

use bilateral_tests::{bilateral, bin, repo_file, text};
use shared::config::SystemConfig;
use std::process::Command;

const SETTINGS: &str = "[controller]\nmiss_run_limit = 7\nmax_command_age_cycles = 55\n\
                        [hardware]\nwatchdog_ms = 4.5\n[inference]\nrange_margin = 0.25\n";

#[test]
fn every_process_runs_with_its_section_of_the_one_file() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo_file("services/inference/tests/fixtures/hold.onnx");
    // The set's processes serve every trial (the default), or start afresh for each.
    for (name, extra) in [
        ("served", ""),
        ("per-trial", "[supervisor]\nprocesses_per_trial = true\n"),
    ] {
        let file = dir.path().join(format!("{name}.toml"));
        std::fs::write(&file, format!("{SETTINGS}{extra}")).unwrap();
        let given = SystemConfig::load(&file).unwrap();
        let out = dir.path().join(name);
        let o = bilateral(&[
            "--config",
            file.to_str().unwrap(),
            "run",
            "--model",
            model.to_str().unwrap(),
            "--task",
            "drawing",
            "--trials",
            "2",
            "--duration-s",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{name}: {}", text(&o));
        for trial in ["trial-000", "trial-001"] {
            let logs = out.join(trial).join("logs");
            // The record of what the processes were handed is the configuration given.
            let handed = SystemConfig::load(&logs.join("system.toml")).unwrap();
            assert_eq!(handed, given, "{name} {trial}");
            let log = |role: &str| std::fs::read_to_string(logs.join(format!("{role}.log")));
            let controller = log("controller").unwrap();
            assert!(
                controller.contains("after 7 consecutive misses")
                    && controller.contains("older than 55 cycles"),
                "{name} {trial}: {controller}"
            );
            let hardware = log("hardware").unwrap();
            assert!(
                hardware.contains("watchdog 4.5 ms"),
                "{name} {trial}: {hardware}"
            );
            let inference = log("inference").unwrap();
            assert!(
                inference.contains("range margin 0.25"),
                "{name} {trial}: {inference}"
            );
        }
    }
}

#[test]
fn a_process_refuses_a_bad_file_naming_it_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo_file("services/inference/tests/fixtures/hold.onnx");
    for (program, args, toml, key) in [
        (
            "bilateral-controller",
            vec![],
            "[controller]\nmiss_run_limit = 0\n",
            "controller.miss_run_limit = 0",
        ),
        (
            "bilateral-sim",
            vec!["--task", "drawing"],
            "[hardware]\nwatchdog_ms = 0.0\n",
            "hardware.watchdog_ms = 0",
        ),
        (
            "bilateral-inference",
            vec!["--model", model.to_str().unwrap()],
            "[inference]\nrange_margin = 5.0\n",
            "inference.range_margin = 5",
        ),
        (
            "bilateral-controller",
            vec![],
            "[controller]\nmiss_polcy = \"count\"\n",
            "miss_polcy",
        ),
    ] {
        let file = dir.path().join("bad.toml");
        std::fs::write(&file, toml).unwrap();
        let o = Command::new(bin(program))
            .args(&args)
            .arg("--config")
            .arg(&file)
            .env(
                "BILATERAL_IOX_PREFIX",
                format!("blcfgtest{}_", std::process::id()),
            )
            .output()
            .unwrap();
        let t = text(&o);
        assert!(!o.status.success(), "{program} ran with {toml:?}: {t}");
        assert!(
            t.contains(key) && t.contains("bad.toml"),
            "{program} with {toml:?}: {t}"
        );
    }
}
