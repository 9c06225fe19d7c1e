//! Section 3: one LSTM step (the model contract's single 20 ms step on normalised tensors)
//! through ONNX Runtime (what `bilateral-inference` runs), tract and the nalgebra step of
//! [`crate::lstm`], checked equal on the same inputs first; and ONNX Runtime's thread settings.

use crate::lstm::Lstm;
use crate::stats::{Lat, Pct};
use anyhow::Context;
use inference::session::Environment;
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::TensorRef;
use std::path::Path;
use std::time::Instant;
use tract_onnx::prelude::*;

type Tract = TypedRunnableModel<TypedModel>;

/// One engine behind the same step: `(state_in, h, c)` → `state_out`, h and c updated.
pub trait Engine {
    /// One step.
    fn step(
        &mut self,
        x: &[f32],
        h: &mut [f32],
        c: &mut [f32],
        out: &mut [f32],
    ) -> anyhow::Result<()>;
}

/// An ONNX Runtime session with the inference process's options.
pub struct Ort {
    session: Session,
    shape: (usize, usize),
}

impl Ort {
    /// Loads `path` with `threads` intra-op threads and spinning on or off.
    pub fn load(
        env: &Environment,
        path: &Path,
        shape: (usize, usize),
        threads: usize,
        spinning: bool,
    ) -> anyhow::Result<Self> {
        let e = |e: ort::Error| anyhow::anyhow!("ONNX Runtime: {e}");
        let session = Session::builder(env)
            .map_err(e)?
            .with_optimization_level(GraphOptimizationLevel::All)
            .map_err(|x| e(x.into()))?
            .with_intra_threads(threads)
            .map_err(|x| e(x.into()))?
            .with_inter_threads(1)
            .map_err(|x| e(x.into()))?
            .with_intra_op_spinning(spinning)
            .map_err(|x| e(x.into()))?
            .commit_from_file(path)
            .map_err(e)?;
        Ok(Self { session, shape })
    }
}

impl Engine for Ort {
    fn step(
        &mut self,
        x: &[f32],
        h: &mut [f32],
        c: &mut [f32],
        out: &mut [f32],
    ) -> anyhow::Result<()> {
        let (l, u) = self.shape;
        let e = |e: ort::Error| anyhow::anyhow!("ONNX Runtime: {e}");
        let xs = TensorRef::from_array_view(([1usize, x.len()], x)).map_err(e)?;
        let hs = TensorRef::from_array_view(([l, 1usize, u], &*h)).map_err(e)?;
        let cs = TensorRef::from_array_view(([l, 1usize, u], &*c)).map_err(e)?;
        let o = self.session.run(ort::inputs![xs, hs, cs]).map_err(e)?;
        out.copy_from_slice(o[0].try_extract_tensor::<f32>().map_err(e)?.1);
        let h2 = o[1].try_extract_tensor::<f32>().map_err(e)?.1.to_vec();
        let c2 = o[2].try_extract_tensor::<f32>().map_err(e)?.1.to_vec();
        h.copy_from_slice(&h2);
        c.copy_from_slice(&c2);
        Ok(())
    }
}

/// tract, optimised for the file's fixed shapes.
pub struct TractEngine {
    model: Tract,
    shape: (usize, usize),
}

impl TractEngine {
    /// Loads and optimises `path`.
    pub fn load(path: &Path, shape: (usize, usize)) -> anyhow::Result<Self> {
        let model = tract_onnx::onnx()
            .model_for_path(path)?
            .into_optimized()?
            .into_runnable()?;
        Ok(Self { model, shape })
    }
}

impl Engine for TractEngine {
    fn step(
        &mut self,
        x: &[f32],
        h: &mut [f32],
        c: &mut [f32],
        out: &mut [f32],
    ) -> anyhow::Result<()> {
        let (l, u) = self.shape;
        let xs = Tensor::from_shape(&[1, x.len()], x)?;
        let hs = Tensor::from_shape(&[l, 1, u], h)?;
        let cs = Tensor::from_shape(&[l, 1, u], c)?;
        let o = self
            .model
            .run(tvec![xs.into_tvalue(), hs.into_tvalue(), cs.into_tvalue()])?;
        out.copy_from_slice(o[0].as_slice::<f32>()?);
        h.copy_from_slice(o[1].as_slice::<f32>()?);
        c.copy_from_slice(o[2].as_slice::<f32>()?);
        Ok(())
    }
}

impl Engine for Lstm {
    fn step(
        &mut self,
        x: &[f32],
        h: &mut [f32],
        c: &mut [f32],
        out: &mut [f32],
    ) -> anyhow::Result<()> {
        self.set_state(h, c);
        let y = Lstm::step(self, x);
        out.copy_from_slice(y);
        self.state(h, c);
        Ok(())
    }
}

/// Deterministic inputs in [0, 1] (normalised range), one vector per step.
fn inputs(n_in: usize, steps: usize) -> Vec<Vec<f32>> {
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..steps)
        .map(|_| {
            (0..n_in)
                .map(|_| {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (s >> 40) as f32 / (1u64 << 24) as f32
                })
                .collect()
        })
        .collect()
}

/// Runs `steps` chained steps from a zero state; returns every output, h and c concatenated.
fn trace(e: &mut dyn Engine, n_in: usize, n_out: usize, state: usize) -> anyhow::Result<Vec<f32>> {
    let (mut h, mut c, mut out) = (vec![0.0; state], vec![0.0; state], vec![0.0; n_out]);
    let mut all = Vec::new();
    for x in inputs(n_in, 20) {
        e.step(&x, &mut h, &mut c, &mut out)?;
        all.extend_from_slice(&out);
        all.extend_from_slice(&h);
        all.extend_from_slice(&c);
    }
    Ok(all)
}

/// Largest absolute difference between two engines over 20 chained steps.
pub fn max_diff(
    a: &mut dyn Engine,
    b: &mut dyn Engine,
    n_in: usize,
    n_out: usize,
    state: usize,
) -> anyhow::Result<f32> {
    let (ta, tb) = (trace(a, n_in, n_out, state)?, trace(b, n_in, n_out, state)?);
    Ok(ta
        .iter()
        .zip(&tb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max))
}

/// Per-step latency over `steps` chained steps after 50 warm-up steps.
pub fn time(
    e: &mut dyn Engine,
    n_in: usize,
    n_out: usize,
    state: usize,
    steps: usize,
) -> anyhow::Result<Pct> {
    let (mut h, mut c, mut out) = (vec![0.0; state], vec![0.0; state], vec![0.0; n_out]);
    let xs = inputs(n_in, 64);
    for x in xs.iter().take(50) {
        e.step(x, &mut h, &mut c, &mut out)?;
    }
    let mut lat = Lat::new();
    for k in 0..steps {
        let x = &xs[k % xs.len()];
        let t = Instant::now();
        e.step(x, &mut h, &mut c, &mut out).context("step")?;
        lat.record(t.elapsed().as_nanos() as u64);
    }
    Ok(lat.pct())
}
