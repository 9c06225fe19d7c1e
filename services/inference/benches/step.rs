//! Per-step latency of every shipped model through ONNX Runtime (the path the inference
//! process runs: normalise, run, check, de-normalise), against the contract fixture `hold`
//! (the same six tensors with no LSTM: ONNX Runtime's and our per-call overhead) measured in
//! the same run. `cargo bench -p bilateral-inference --bench step`
//! (needs ORT: `bash onnx/setup.sh` or ORT_DYLIB_PATH).

use hdrhistogram::Histogram;
use inference::session::{self, ModelSession, SessionOptions};
use std::path::{Path, PathBuf};
use std::time::Instant;

const STEPS: usize = 2000;

fn measure(env: &session::Environment, path: &Path, options: SessionOptions) -> Option<[f64; 4]> {
    let mut m = ModelSession::load(env, path, options).ok()?;
    m.warm_up(50).ok()?;
    let c = m.contract().clone();
    let mut h = Histogram::<u64>::new(3).unwrap();
    let mid: Vec<f64> = (0..c.n_in())
        .map(|i| 0.5 * (c.input.min[i] + c.input.max[i]))
        .collect();
    for _ in 0..STEPS {
        let t = Instant::now();
        let _ = m.step(&mid);
        h.record(t.elapsed().as_nanos() as u64).unwrap();
    }
    let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
    Some([us(0.5), us(0.99), us(0.999), h.max() as f64 / 1e3])
}

fn main() {
    let lib = session::find_library(None).expect("ONNX Runtime not found: bash onnx/setup.sh");
    let env = session::environment(&lib).expect("loading ONNX Runtime");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut models: Vec<PathBuf> = std::fs::read_dir(root.join("onnx/models"))
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    models.retain(|p| p.extension().is_some_and(|e| e == "onnx"));
    models.sort();
    let baseline = root.join("services/inference/tests/fixtures/hold.onnx");
    println!("ONNX Runtime step latency, {STEPS} steps each, 1 intra-op thread, no spinning [µs]");
    println!(
        "{:<44} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "model", "p50", "p99", "p99.9", "max", "× base"
    );
    let base = measure(&env, &baseline, SessionOptions::default()).expect("baseline");
    let row = |name: &str, r: [f64; 4]| {
        println!(
            "{name:<44} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1}",
            r[0],
            r[1],
            r[2],
            r[3],
            r[0] / base[0]
        )
    };
    row("baseline: contract fixture, no LSTM", base);
    for m in &models {
        let name = m.file_name().unwrap().to_string_lossy();
        match measure(&env, m, SessionOptions::default()) {
            Some(r) => row(&name, r),
            None => println!("{name:<44} (refused by its contract)"),
        }
    }
    if let Some(m) = models
        .iter()
        .find(|m| m.to_string_lossy().contains("sm2sm-ar"))
    {
        println!();
        println!(
            "thread settings, {}:",
            m.file_name().unwrap().to_string_lossy()
        );
        for (threads, spin) in [(1, false), (2, false), (2, true)] {
            let o = SessionOptions {
                intra_threads: threads,
                spinning: spin,
                ..SessionOptions::default()
            };
            if let Some(r) = measure(&env, m, o) {
                row(&format!("  intra_threads={threads} spinning={spin}"), r);
            }
        }
    }
}
