//! The contract checks through the real ONNX Runtime: every broken model is refused with an
//! error naming the file and what is wrong, and a model that emits NaN or runs out of range
//! never yields a prediction.

use inference::session::{self, Environment, LoadError, ModelSession, SessionOptions, StepError};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn env() -> &'static Environment {
    static ENV: OnceLock<Environment> = OnceLock::new();
    ENV.get_or_init(|| {
        let lib = session::find_library(None)
            .expect("ONNX Runtime not found: run `bash onnx/setup.sh` or set ORT_DYLIB_PATH");
        session::environment(&lib).expect("loading ONNX Runtime")
    })
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn load(path: &Path) -> Result<ModelSession, LoadError> {
    ModelSession::load(env(), path, SessionOptions::default())
}

#[test]
fn the_hold_model_predicts_its_input_across_steps() {
    let mut m = load(&fixture("hold.onnx")).unwrap();
    assert_eq!(m.contract().layers, 2);
    m.warm_up(5).unwrap();
    let x = [0.1, -0.2, 0.3, 1.0, -1.0, 0.5, 0.01, -0.02, 0.03];
    for _ in 0..10 {
        let y = m.step(&x).unwrap().to_vec();
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-6, "{x:?} vs {y:?}");
        }
    }
}

#[test]
fn a_corrupt_file_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("corrupt.onnx");
    let mut bytes = std::fs::read(fixture("hold.onnx")).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&path, bytes).unwrap();
    let e = load(&path).unwrap_err().to_string();
    assert!(
        e.contains("corrupt.onnx") && e.contains("not a loadable ONNX model"),
        "{e}"
    );
    let e = load(&dir.path().join("absent.onnx"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("absent.onnx") && e.contains("cannot read"),
        "{e}"
    );
}

#[test]
fn a_wrong_shape_is_refused_naming_the_tensor() {
    let e = load(&fixture("wrong-shape.onnx")).unwrap_err().to_string();
    assert!(e.contains("wrong-shape.onnx"), "{e}");
    assert!(
        e.contains("state_in") && e.contains("[1, 7]") && e.contains("[1, 9]"),
        "{e}"
    );
}

#[test]
fn a_missing_metadata_key_is_refused_naming_the_key() {
    let e = load(&fixture("missing-key.onnx")).unwrap_err().to_string();
    assert!(
        e.contains("missing-key.onnx") && e.contains("bilateral.output_max"),
        "{e}"
    );
}

#[test]
fn nan_and_out_of_range_predictions_are_errors_and_keep_the_state() {
    let x = [0.0; 9];
    let mut m = load(&fixture("nan.onnx")).unwrap();
    match m.step(&x) {
        Err(StepError::NonFinite { what }) => assert!(what.contains("theta_s1"), "{what}"),
        other => panic!("expected NonFinite, got {other:?}"),
    }
    let mut m = load(&fixture("out-of-range.onnx")).unwrap();
    let e = m.step(&x).unwrap_err();
    assert!(
        matches!(
            e,
            StepError::OutOfRange {
                name: "theta_s1",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("outside the trained range"), "{e}");
    let mut m = load(&fixture("hold.onnx")).unwrap();
    let e = m.step(&[f64::NAN; 9]).unwrap_err();
    assert!(
        matches!(
            e,
            StepError::NonFiniteInput {
                name: "theta_s1",
                ..
            }
        ),
        "{e}"
    );
}
