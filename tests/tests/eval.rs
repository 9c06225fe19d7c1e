//! `bilateral eval` through the real processes: the drawing protocol's 36 conditions, the table
//! in the paper's layout, and resuming a finished sweep without rerunning it.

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
}
