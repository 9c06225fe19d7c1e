//! Lockstep sets through one set of processes (issue 18), through the real processes: what a
//! set writes is byte for byte what processes started afresh for every trial write; kill -9 of
//! any process mid-set loses that trial alone (with its reason and evidence) and the set goes on
//! with fresh processes; `--resume` reruns the lost trial and it records what a clean run does.

use bilateral_tests::{bin, children_of, repo_file, text};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const PER_TRIAL: &str = "[supervisor]\nprocesses_per_trial = true\n";

fn bilateral(config: Option<&Path>, args: &[&str]) -> Command {
    let mut c = Command::new(bin("bilateral"));
    if let Some(cfg) = config {
        c.arg("--config").arg(cfg);
    }
    c.args(args);
    c
}

fn run_ok(mut c: Command) -> Output {
    let o = c.output().expect("running bilateral");
    assert!(o.status.success(), "{}", text(&o));
    o
}

fn json(path: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&t).unwrap()
}

fn prefix_of(trial: &Path) -> String {
    json(&trial.join("run.json"))["iceoryx2_prefix"]
        .as_str()
        .unwrap()
        .to_string()
}

fn assert_same_files(a: &Path, b: &Path, trials: usize) {
    for i in 0..trials {
        for file in ["samples.npy", "trace.npy"] {
            let (x, y) = (
                a.join(format!("trial-{i:03}/{file}")),
                b.join(format!("trial-{i:03}/{file}")),
            );
            let (bx, by) = (std::fs::read(&x).unwrap(), std::fs::read(&y).unwrap());
            assert!(
                bx == by,
                "{} and {} differ ({} and {} bytes)",
                x.display(),
                y.display(),
                bx.len(),
                by.len()
            );
        }
    }
}

/// Demonstrations (simulator with the person, controller, recorder) and autonomous runs of a
/// trained LSTM (inference too, whose state must start afresh every trial): each trial of a
/// set served by one set of processes is byte-identical to the same trial run by processes
/// of its own, and the set's trials did share their processes.
#[test]
fn a_set_through_one_set_of_processes_records_what_fresh_processes_record() {
    let dir = tempfile::tempdir().unwrap();
    let per_trial = dir.path().join("per-trial.toml");
    std::fs::write(&per_trial, PER_TRIAL).unwrap();
    let model = repo_file("onnx/models/drawing-sm2sm-ar.onnx");
    let model = model.to_str().unwrap();
    let cases: [(&str, Vec<&str>); 2] = [
        (
            "teleop",
            vec![
                "teleop", "--task", "drawing", "--trials", "4", "--seed", "5",
            ],
        ),
        (
            "run",
            vec![
                "run",
                "--model",
                model,
                "--task",
                "drawing",
                "--trials",
                "3",
                "--seed",
                "7",
                "--condition",
                "inclination=30,line=A",
            ],
        ),
    ];
    for (name, args) in cases {
        let trials = if name == "teleop" { 4 } else { 3 };
        let set = dir.path().join(format!("{name}-set"));
        let fresh = dir.path().join(format!("{name}-fresh"));
        let mut a = args.clone();
        a.extend(["--out", set.to_str().unwrap()]);
        run_ok(bilateral(None, &a));
        let mut b = args.clone();
        b.extend(["--out", fresh.to_str().unwrap()]);
        run_ok(bilateral(Some(&per_trial), &b));
        assert_same_files(&set, &fresh, trials);
        let set_prefixes: Vec<String> = (0..trials)
            .map(|i| prefix_of(&set.join(format!("trial-{i:03}"))))
            .collect();
        assert!(
            set_prefixes.iter().all(|p| *p == set_prefixes[0]),
            "{name}: one set of processes serves the set: {set_prefixes:?}"
        );
        let fresh_prefixes: Vec<String> = (0..trials)
            .map(|i| prefix_of(&fresh.join(format!("trial-{i:03}"))))
            .collect();
        assert!(
            fresh_prefixes.windows(2).all(|w| w[0] != w[1]),
            "{name}: processes_per_trial starts fresh ones: {fresh_prefixes:?}"
        );
        // Each trial's logs are its own: one controller summary line per trial.
        for i in 0..trials {
            let log =
                std::fs::read_to_string(set.join(format!("trial-{i:03}/logs/controller.log")))
                    .unwrap();
            assert_eq!(
                log.matches("Finished after 3001 cycles").count(),
                1,
                "{log}"
            );
        }
        // Nothing of the set's processes is left behind in the folder.
        let hidden: Vec<_> = std::fs::read_dir(&set)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .filter(|n| n.starts_with(".processes-"))
            .collect();
        assert!(hidden.is_empty(), "{hidden:?}");
    }
}

/// An autonomous lockstep set of three 40 s trials into `out` (long enough that a kill lands
/// inside a trial), `extra` appended to the arguments.
fn autonomous_set(out: &Path, extra: &[&str]) -> Command {
    let model = repo_file("services/inference/tests/fixtures/hold.onnx");
    let mut c = bilateral(
        None,
        &[
            "run",
            "--model",
            model.to_str().unwrap(),
            "--task",
            "drawing",
            "--condition",
            "inclination=20,line=B",
            "--trials",
            "3",
            "--seed",
            "11",
            "--duration-s",
            "40",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    c.args(extra);
    c
}

/// kill -9 of each process in turn while trial 1 of a set runs: that trial is lost with its
/// reason (the process and its signal), its partial folder keeps the report and the logs, the
/// other trials complete through fresh processes, the exit status says a trial was lost — and
/// `--resume` reruns the lost trial, which then records what an undisturbed set records.
#[test]
fn a_killed_process_loses_its_trial_alone_and_resume_reruns_it() {
    let dir = tempfile::tempdir().unwrap();
    let clean = dir.path().join("clean");
    run_ok(autonomous_set(&clean, &[]));
    for (role, binary) in [
        ("hardware", "bilateral-sim"),
        ("controller", "bilateral-controller"),
        ("recorder", "bilateral-recorder"),
        ("inference", "bilateral-inference"),
    ] {
        let out = dir.path().join(role);
        let mut c = autonomous_set(&out, &[]);
        let child = c
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = Instant::now();
        // Trial 1 has started once its folder exists.
        while !out.join(".trial-001.partial").exists() {
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "{role}: trial 1 never started"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
        std::thread::sleep(Duration::from_millis(30));
        let target = bin(binary);
        let (pid, _) = children_of(child.id())
            .into_iter()
            .find(|(_, exe)| exe.as_ref() == Some(&target))
            .unwrap_or_else(|| panic!("{binary} is not running"));
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(pid),
            nix::sys::signal::Signal::SIGKILL,
        )
        .unwrap();
        let output = child.wait_with_output().unwrap();
        let console = text(&output);
        assert_eq!(output.status.code(), Some(1), "{role}: {console}");
        let index = json(&out.join("index.json"));
        let trials = index["trials"].as_array().unwrap();
        assert_eq!(trials.len(), 3, "{role}: every trial was run: {index}");
        assert_eq!(index["lost"], 1, "{role}: {index}");
        let lost: Vec<&serde_json::Value> =
            trials.iter().filter(|t| t.get("lost").is_some()).collect();
        assert_eq!(lost[0]["trial"], "trial-001", "{role}: {index}");
        let reason = lost[0]["lost"].as_str().unwrap();
        assert!(
            reason.contains(&format!("{role} failed")) && reason.contains("SIGKILL"),
            "{role}: the reason names the process and its signal: {reason}"
        );
        assert!(
            console.contains("trial-001") && console.contains("LOST"),
            "{console}"
        );
        // The evidence stays: the partial folder's report names the death.
        let partial = out.join(".trial-001.partial");
        let report = json(&partial.join("report.json"));
        assert!(
            report["verdict"]
                .as_str()
                .unwrap()
                .contains(&format!("{role} died")),
            "{role}: {report}"
        );
        assert!(partial.join(format!("logs/{role}.log")).is_file());
        // The others complete, trial 2 through fresh processes.
        assert!(out.join("trial-000/summary.json").is_file());
        assert!(out.join("trial-002/summary.json").is_file());
        assert_ne!(
            prefix_of(&out.join("trial-000")),
            prefix_of(&out.join("trial-002")),
            "{role}: the processes were restarted after the lost trial"
        );
        assert_same_files(&clean, &out, 1);
        // --resume reruns the lost trial alone; it records what the undisturbed set did.
        let resumed = run_ok(autonomous_set(&out, &["--resume"]));
        let resumed = text(&resumed);
        assert_eq!(
            resumed.matches("kept from the earlier run").count(),
            2,
            "{resumed}"
        );
        let index = json(&out.join("index.json"));
        assert_eq!(index["lost"], 0, "{role}: {index}");
        assert_same_files(&clean, &out, 3);
        // The lost attempt's evidence is kept beside the rerun, not deleted.
        assert!(
            out.join(".trial-001.partial-1/report.json").is_file(),
            "{role}: the earlier attempt is kept"
        );
    }
}

/// Ctrl-C (SIGINT to `bilateral`) in the middle of a set: the set's processes stop in order
/// and leave no shared memory, the finished trials stay complete and the interrupted one
/// partial, the exit status is 2 — and `--resume` finishes the set as an undisturbed run would.
#[test]
fn an_interrupted_set_stops_its_processes_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let clean = dir.path().join("clean");
    run_ok(autonomous_set(&clean, &[]));
    let out = dir.path().join("interrupted");
    let child = autonomous_set(&out, &[])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let t0 = Instant::now();
    while !out.join(".trial-001.partial").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "trial 1 never started"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(30));
    let children: Vec<i32> = children_of(pid).into_iter().map(|(p, _)| p).collect();
    assert!(children.len() >= 4, "the set's processes run: {children:?}");
    // While it runs, the trial's run.json already names the prefix its processes live under.
    let live_prefix = prefix_of(&out.join(".trial-001.partial"));
    assert!(
        live_prefix.starts_with(&format!("bl{pid}s")),
        "{live_prefix}"
    );
    assert!(
        !bilateral_tests::shared_memory_under(&live_prefix).is_empty(),
        "no shared memory under {live_prefix}"
    );
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .unwrap();
    let output = child.wait_with_output().unwrap();
    let console = text(&output);
    assert_eq!(output.status.code(), Some(2), "{console}");
    assert!(
        console.contains("interrupted during trial-001"),
        "{console}"
    );
    for p in children {
        assert!(
            !Path::new(&format!("/proc/{p}")).exists()
                || std::fs::read_to_string(format!("/proc/{p}/stat"))
                    .is_ok_and(|s| s.contains(") Z ")),
            "process {p} of the set outlived it"
        );
    }
    let left = bilateral_tests::shared_memory_under(&format!("bl{pid}"));
    assert!(left.is_empty(), "shared memory left: {left:?}");
    assert!(out.join("trial-000/summary.json").is_file());
    assert!(out.join(".trial-001.partial").is_dir() && !out.join("trial-001").exists());
    let resumed = text(&run_ok(autonomous_set(&out, &["--resume"])));
    assert_eq!(
        resumed.matches("kept from the earlier run").count(),
        1,
        "{resumed}"
    );
    assert_same_files(&clean, &out, 3);
}
