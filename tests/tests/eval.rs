//! `bilateral eval` through the real processes: each task's protocol (drawing's 36 conditions,
//! erasing's five heights, writing's two heights × two letters), the tables in the paper's
//! layout, the pictures, and resuming a finished sweep without rerunning it (and refusing to
//! resume it as another sweep).

use bilateral_tests::{bilateral, repo_file, text};

#[test]
fn a_drawing_sweep_writes_the_table_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let hold = repo_file("services/inference/tests/fixtures/hold.onnx");
    let args = [
        "eval",
        "--task",
        "drawing",
        "--model",
        hold.to_str().unwrap(),
        "--trials",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = bilateral(&args);
    assert!(o.status.success(), "{}", text(&o));
    // A model that holds the pencil where it starts never draws along any ruler.
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(
        md.contains("| model | line A | line B (learned) | line C | total | paper (real robot) |"),
        "{md}"
    );
    assert!(
        md.contains("| hold | 0/12 | 0/12 | 0/12 | **0.0 %** (0/36) | – |"),
        "{md}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let trials = json["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 36, "12 inclinations × 3 lines");
    assert!(trials
        .iter()
        .any(|t| t["condition"] == "inclination=-30,line=A"));
    assert!(trials
        .iter()
        .any(|t| t["condition"] == "inclination=80,line=C"));
    assert!(out.join("lines.png").is_file());
    // Rerunning resumes from the finished trial folders: no trial runs again.
    let sample = out.join("hold/trial-000/samples.npy");
    let before = std::fs::metadata(&sample).unwrap().modified().unwrap();
    let o = bilateral(&args);
    assert!(o.status.success(), "{}", text(&o));
    let after = std::fs::metadata(&sample).unwrap().modified().unwrap();
    assert_eq!(before, after, "the resumed sweep reran a finished trial");
    assert!(std::fs::read_to_string(out.join("results.md"))
        .unwrap()
        .contains("(0/36)"));
    // Another seed would be other trials under the same folder names: refused, nothing touched.
    let mut other_seed = args.to_vec();
    other_seed.extend(["--seed", "7"]);
    let o = bilateral(&other_seed);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("holds trials run with --seed 1 (now 7)"),
        "{}",
        text(&o)
    );
    let untouched = std::fs::metadata(&sample).unwrap().modified().unwrap();
    assert_eq!(
        before, untouched,
        "a refused sweep touched a finished trial"
    );
}

fn sweep(task: &str, fixture: &str, out: &std::path::Path) -> (String, serde_json::Value) {
    let model = repo_file(&format!("services/inference/tests/fixtures/{fixture}"));
    let o = bilateral(&[
        "eval",
        "--task",
        task,
        "--model",
        model.to_str().unwrap(),
        "--trials",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    let json =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    (md, json)
}

#[test]
fn an_erasing_sweep_counts_the_band_and_the_stops_per_height() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let (md, json) = sweep("erasing", "hold-erasing.onnx", &out);
    // The paper's Table: learned heights starred, the band and the kept-running columns.
    assert!(
        md.contains("| model | LSTM layers | 35 mm* | 45 mm | 55 mm* | 65 mm | 75 mm* | in the band | paper (real robot) | kept running | paper (real robot) | reversals out of the band (after 2 s) | in the band, start-up excused |"),
        "{md}"
    );
    // An eraser held where it starts never reverses: it stopped, so it neither kept running
    // nor stayed in the band.
    assert!(
        md.contains("| hold-erasing | – | 0/1 | 0/1 | 0/1 | 0/1 | 0/1 | **0.0 %** (0/5) | – | 0.0 % (0/5) | – | 0/0 (0) | 0.0 % (0/5) |"),
        "{md}"
    );
    let trials = json["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 5, "five heights");
    assert!(trials.iter().all(|t| t["kept_running"] == false));
    assert_eq!(json["models"][0]["kept_running"], 0);
    assert!(out.join("reversals.png").is_file());
}

#[test]
fn a_writing_sweep_reports_both_letters_at_both_heights() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let (md, json) = sweep("writing", "hold-writing.onnx", &out);
    assert!(
        md.contains("| model | letter A | letter B | total | paper A | paper B | paper total |"),
        "{md}"
    );
    assert!(
        md.contains("| hold-writing | 0/2 | 0/2 | **0.0 %** (0/4) | – | – | – |"),
        "{md}"
    );
    assert!(
        md.contains(
            "| model | training letters | A 55 mm* | B 55 mm* | A 65 mm | B 65 mm | total | ink inside the outline |"
        ),
        "{md}"
    );
    let conditions: Vec<&str> = json["trials"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["condition"].as_str().unwrap())
        .collect();
    for c in [
        "height=55,letter=A",
        "height=55,letter=B",
        "height=65,letter=A",
        "height=65,letter=B",
    ] {
        assert!(conditions.contains(&c), "{c} missing from {conditions:?}");
    }
    assert!(out.join("letters.png").is_file());
    // An autonomous run is judged as the paper validates: five letters in a row, not the four
    // a demonstration writes.
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("hold-writing/trial-000/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["letters_required"], 5, "{summary}");
}

/// A model whose every trial ends in safe stop is a verdict in its table, and the exit status
/// says that faults happened (1), as `teleop` and `run` do; 0 is kept for sweeps without one.
#[test]
fn a_sweep_with_faulted_trials_exits_one() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo_file("services/inference/tests/fixtures/beyond-robot.onnx");
    let out = dir.path().join("sweep");
    let o = bilateral(&[
        "eval",
        "--task",
        "drawing",
        "--model",
        model.to_str().unwrap(),
        "--trials",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let console = text(&o);
    assert_eq!(o.status.code(), Some(1), "{console}");
    assert!(
        console.contains("36 of 36 trials ended in safe stop"),
        "{console}"
    );
    assert!(out.join("results.md").is_file());
}

/// A sweep whose trials are lost (here: a hardware program that exits before it is ready)
/// exits 1 and names each lost trial, its process and its reason on the console, so a sweep
/// in a CI log says what failed without its folder; an empty log is said to be empty.
#[test]
fn a_sweep_with_lost_trials_names_them_and_their_reason() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("config.toml");
    std::fs::write(&cfg, "[hardware]\nprogram = \"/bin/false\"\n").unwrap();
    let model = repo_file("services/inference/tests/fixtures/hold.onnx");
    let out = dir.path().join("sweep");
    let o = bilateral(&[
        "--config",
        cfg.to_str().unwrap(),
        "eval",
        "--task",
        "drawing",
        "--model",
        model.to_str().unwrap(),
        "--trials",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let console = text(&o);
    assert_eq!(o.status.code(), Some(1), "{console}");
    assert!(console.contains("36 were lost"), "{console}");
    let first = console
        .lines()
        .find(|l| l.starts_with("LOST ") && l.contains("trial-000"))
        .unwrap_or_else(|| panic!("trial-000 is not named: {console}"));
    assert!(
        first.contains("hardware exited before it was ready (exit status: 1)"),
        "{first}"
    );
    assert!(console.contains("the log is empty"), "{console}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert!(json["trials"]
        .as_array()
        .unwrap()
        .iter()
        .all(|t| t["run_error"]
            .as_str()
            .is_some_and(|e| e.contains("hardware"))));
}
