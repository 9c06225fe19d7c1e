//! `bilateral teleop` through the real processes (recorder, controller, sim over iceoryx2).

use bilateral_tests::{bilateral, summary, text};
use dataset::{read_npy, SampleRecord, TraceRecord};

#[test]
fn lockstep_runs_are_reproducible_to_the_bit() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    for out in [&a, &b] {
        let o = bilateral(&[
            "teleop",
            "--task",
            "erasing",
            "--trials",
            "1",
            "--seed",
            "11",
            "--duration-s",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
    }
    for file in ["samples.npy", "trace.npy"] {
        let x = std::fs::read(a.join("trial-000").join(file)).unwrap();
        let y = std::fs::read(b.join("trial-000").join(file)).unwrap();
        assert!(x.len() > 1000, "{file} is too small");
        assert!(x == y, "{file} differs between two runs with the same seed");
    }
    // A different seed gives a different demonstration.
    let c = dir.path().join("c");
    let o = bilateral(&[
        "teleop",
        "--task",
        "erasing",
        "--trials",
        "1",
        "--seed",
        "12",
        "--duration-s",
        "2",
        "--out",
        c.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert_ne!(
        std::fs::read(a.join("trial-000/samples.npy")).unwrap(),
        std::fs::read(c.join("trial-000/samples.npy")).unwrap()
    );
}

#[test]
fn every_sample_is_recorded_and_forces_mirror() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = bilateral(&[
        "teleop",
        "--task",
        "drawing",
        "--trials",
        "1",
        "--seed",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let t = out.join("trial-000");
    let samples: Vec<SampleRecord> = read_npy(t.join("samples.npy")).unwrap();
    let marks: Vec<TraceRecord> = read_npy(t.join("trace.npy")).unwrap();
    assert_eq!(samples.len(), 3001, "3 s at 1 kHz, cycles 0..=3000");
    for (k, r) in samples.iter().enumerate() {
        assert_eq!(r.cycle, k as u64, "no gap, no reordering");
    }
    assert!(!marks.is_empty(), "the pencil drew");
    // trace.npy joins samples.npy on `cycle`: each mark is that row's tip and paper force.
    for m in &marks {
        let r = &samples[m.cycle as usize];
        assert_eq!(r.cycle, m.cycle);
        assert_eq!(
            (m.x_m, m.y_m, m.normal_force_n),
            (r.tip_s_x, r.tip_s_y, r.f_paper),
            "mark of cycle {} against its samples row",
            m.cycle
        );
    }
    // In teleoperation the slave's recorded command is the master's response, and no model
    // prediction exists.
    for r in &samples {
        assert_eq!((r.theta_cmd(), r.tau_cmd()), (r.theta_m(), r.tau_m()));
        assert!(r.theta_pred1.is_nan() && r.tau_pred3.is_nan() && r.model_steps == 0);
    }
    let schema: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("schema.json")).unwrap()).unwrap();
    assert_eq!(
        schema,
        dataset::schema::schema(),
        "the set carries its schema"
    );
    // In contact, the master feels what the slave feels: τm ≈ −τs on the pressing joint.
    let contact: Vec<&SampleRecord> = samples.iter().filter(|r| r.f_paper > 0.3).collect();
    assert!(
        contact.len() > 1000,
        "pencil on the paper for over a second"
    );
    let (mut num, mut den) = (0.0, 0.0);
    for r in &contact {
        num += (r.tau_m2 + r.tau_s2).powi(2);
        den += r.tau_s2.powi(2);
    }
    let rel = (num / den).sqrt();
    assert!(rel < 0.2, "|τm+τs| / |τs| = {rel:.3} in contact");
    let s = summary(&t);
    for key in [
        "task",
        "condition",
        "seed",
        "clock",
        "cycles",
        "sync_rms_rad",
        "force_sum_rms_nm",
        "success",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}: {s}");
    }
    assert!(t.join("plot.png").metadata().unwrap().len() > 20_000);
}

#[test]
fn bad_input_is_a_clear_error_and_leaves_nothing_that_looks_complete() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let o = bilateral(&[
        "teleop",
        "--task",
        "painting",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("unknown task \"painting\""),
        "{}",
        text(&o)
    );

    let o = bilateral(&[
        "teleop",
        "--task",
        "erasing",
        "--condition",
        "height=250",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("outside the slave's workspace"),
        "{}",
        text(&o)
    );

    let o = bilateral(&[
        "teleop",
        "--task",
        "drawing",
        "--condition",
        "inclination=120",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("inclination=\"120\" is invalid"),
        "{}",
        text(&o)
    );

    let o = bilateral(&[
        "teleop",
        "--task",
        "writing",
        "--condition",
        "height=55,letter=Q",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("expected A or B"), "{}", text(&o));

    // A key given twice is refused (it used to take the last value silently).
    let o = bilateral(&[
        "teleop",
        "--task",
        "drawing",
        "--condition",
        "inclination=0,inclination=40",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("given twice"), "{}", text(&o));

    // A trial count no set can hold is refused before anything is planned (it used to abort
    // on a 481 GB allocation).
    let o = bilateral(&[
        "teleop",
        "--task",
        "drawing",
        "--trials",
        "4294967295",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("--trials 4294967295 must be 1"),
        "{}",
        text(&o)
    );
    assert!(!out.exists(), "nothing was written for rejected arguments");

    // An output folder that cannot exist (a path below a regular file).
    let file = dir.path().join("plain-file");
    std::fs::write(&file, b"x").unwrap();
    let bad = file.join("runs");
    let o = bilateral(&[
        "teleop",
        "--task",
        "drawing",
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("cannot create the output folder"),
        "{}",
        text(&o)
    );

    // An existing set is never overwritten.
    let o = bilateral(&[
        "teleop",
        "--task",
        "drawing",
        "--trials",
        "1",
        "--duration-s",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = bilateral(&[
        "teleop",
        "--task",
        "drawing",
        "--trials",
        "1",
        "--duration-s",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("--resume"), "{}", text(&o));
}

/// What the demonstrations carry of the person (the operator issue; the paper's own
/// observations): in drawing the master leads the slave and, across what holds the slave
/// (paper and ruler), fluctuates clearly more than it; in erasing the master leads by tens of
/// ms. On seeds the operator was never tuned on, through the real processes, from the set's
/// `demonstrations.json`.
#[test]
fn demonstrations_carry_the_lead_and_the_master_fluctuation() {
    let dir = tempfile::tempdir().unwrap();
    let groups = |task: &str, trials: &str, seed: &str| -> serde_json::Value {
        let out = dir.path().join(task);
        let o = bilateral(&[
            "teleop",
            "--task",
            task,
            "--trials",
            trials,
            "--seed",
            seed,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        assert!(text(&o).contains("master lead"), "{}", text(&o));
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("demonstrations.json")).unwrap(),
        )
        .unwrap();
        let all = v["groups"]
            .as_array()
            .unwrap()
            .iter()
            .find(|g| g["condition"] == "all")
            .unwrap()
            .clone();
        let index: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("index.json")).unwrap())
                .unwrap();
        let (done, ok) = (
            index["trials_done"].as_u64().unwrap(),
            index["successes"].as_u64().unwrap(),
        );
        assert!(
            ok * 10 >= done * 9,
            "{task}: {ok} of {done} demonstrations succeeded"
        );
        all
    };
    let drawing = groups("drawing", "6", "7001");
    let lead = drawing["median_master_lead_s"].as_f64().unwrap();
    assert!(lead > 0.005, "drawing: the master leads by {lead} s");
    let ratio = drawing["median_restrained_fluctuation_ratio"]
        .as_f64()
        .unwrap();
    assert!(
        ratio >= 1.5,
        "drawing: master / slave fluctuation across the restraint {ratio}"
    );
    let erasing = groups("erasing", "3", "7001");
    let lead = erasing["median_master_lead_s"].as_f64().unwrap();
    assert!(
        (0.02..0.2).contains(&lead),
        "erasing: the master leads by {lead} s"
    );
}

/// Two runs started into one folder: the second is refused at once, naming the first, and the
/// first's set is whole (before the run-folder lock, both wrote trials into the same folder and
/// one exited 0 with the other's files mixed into its trials).
#[test]
fn a_second_run_into_the_same_folder_is_refused_naming_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let first = std::process::Command::new(bilateral_tests::bin("bilateral"))
        .args([
            "teleop", "--task", "drawing", "--trials", "12", "--seed", "3",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The lock file names its holder once the first run has taken it.
    let lock = out.join(".bilateral.lock");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&lock).map_or(true, |s| s.is_empty()) {
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(30),
            "the first run never took the folder's lock"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let second = bilateral(&[
        "teleop",
        "--task",
        "drawing",
        "--trials",
        "6",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let first = first.wait_with_output().unwrap();
    assert!(first.status.success(), "{}", text(&first));
    assert!(!second.status.success(), "the second run was let in");
    let why = text(&second);
    assert!(why.contains("in use by another run"), "{why}");
    assert!(why.contains(&format!("pid {}", first_pid(&lock))), "{why}");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("index.json")).unwrap()).unwrap();
    assert_eq!(index["trials_done"], 12, "{index}");
}

/// The pid the lock file names.
fn first_pid(lock: &std::path::Path) -> u32 {
    let s = std::fs::read_to_string(lock).unwrap();
    s.trim_start_matches("pid ")
        .split(',')
        .next()
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("lock file {s:?}"))
}

#[test]
fn a_perturbed_demonstration_moves_the_slave_not_the_master_alike_in_every_process_layout() {
    // `[controller] teleop_slave_perturbation_nm`: a random torque on the slave's reference
    // (shared::control::perturbation). The person holds the master, so the slave runs further
    // from it than in a plain demonstration; the torque is drawn from the trial's seed, which
    // a served set (one set of processes) and fresh processes per trial hand over differently:
    // both must record the same trial.
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let perturbed = "[controller]\nteleop_slave_perturbation_nm = 0.004\n";
    let served = write("served.toml", perturbed);
    let fresh = write(
        "fresh.toml",
        &format!("{perturbed}[supervisor]\nprocesses_per_trial = true\n"),
    );
    let run = |config: Option<&std::path::Path>, name: &str| {
        let out = dir.path().join(name);
        let mut args = Vec::new();
        if let Some(c) = config {
            args.extend(["--config", c.to_str().unwrap()]);
        }
        args.extend([
            "teleop",
            "--task",
            "writing",
            "--condition",
            "height=55,letter=B",
            "--trials",
            "2",
            "--seed",
            "21",
            "--duration-s",
            "4",
            "--out",
        ]);
        let out_text = out.to_str().unwrap().to_string();
        args.push(&out_text);
        let o = bilateral(&args);
        assert!(o.status.success(), "{}", text(&o));
        out
    };
    let plain = run(None, "plain");
    let a = run(Some(&served), "served");
    let b = run(Some(&fresh), "fresh");
    for trial in ["trial-000", "trial-001"] {
        let records = |set: &std::path::Path| -> Vec<SampleRecord> {
            read_npy(set.join(trial).join("samples.npy")).unwrap()
        };
        let (p, q) = (records(&plain), records(&a));
        // How far each arm's tip ran from where it ran in the plain trial of the same seed.
        let departure = |tip: fn(&SampleRecord) -> [f64; 3]| {
            let sq: f64 = p
                .iter()
                .zip(&q)
                .map(|(x, y)| {
                    let (x, y) = (tip(x), tip(y));
                    (0..3).map(|i| (x[i] - y[i]).powi(2)).sum::<f64>()
                })
                .sum();
            (sq / p.len() as f64).sqrt()
        };
        let slave = departure(|r| [r.tip_s_x, r.tip_s_y, r.tip_s_z]);
        let master = departure(|r| [r.tip_m_x, r.tip_m_y, r.tip_m_z]);
        // Measured: the slave 2.8–3.3 mm rms, the master (in the person's hand) 0.3 mm.
        assert!(
            slave > 1e-3,
            "{trial}: the slave ran {slave:.2e} m rms from the plain trial"
        );
        assert!(
            master < slave / 3.0,
            "{trial}: the master ran {master:.2e} m rms from the plain trial, the slave {slave:.2e}"
        );
        let bytes =
            |set: &std::path::Path| std::fs::read(set.join(trial).join("samples.npy")).unwrap();
        assert!(
            bytes(&a) == bytes(&b),
            "{trial}: a served set and fresh processes recorded different trials"
        );
    }
    // A size that is no perturbation is refused, naming the key.
    let bad = write(
        "bad.toml",
        "[controller]\nteleop_slave_perturbation_nm = 1.0\n",
    );
    let o = bilateral(&[
        "--config",
        bad.to_str().unwrap(),
        "teleop",
        "--task",
        "writing",
        "--trials",
        "1",
        "--out",
        dir.path().join("bad").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("controller.teleop_slave_perturbation_nm"),
        "{}",
        text(&o)
    );
}
