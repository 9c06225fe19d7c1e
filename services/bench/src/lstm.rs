//! A hand-written LSTM step in nalgebra reading the weights straight from the ONNX file's
//! initializers (the ONNX `LSTM` nodes in graph order and the final `Gemm`), the baseline that
//! shows what ONNX Runtime's per-call overhead costs at this size. Gate order is ONNX's
//! (input, output, forget, cell); allocation-free after `load`.

use anyhow::{bail, Context};
use nalgebra::{DMatrix, DVector};
use std::collections::HashMap;
use std::path::Path;
use tract_onnx::pb::TensorProto;
use tract_onnx::prelude::*;

struct Layer {
    w: DMatrix<f32>,
    r: DMatrix<f32>,
    b: DVector<f32>,
}

/// The network and its state between steps.
pub struct Lstm {
    layers: Vec<Layer>,
    head_w: DMatrix<f32>,
    head_b: DVector<f32>,
    h: Vec<DVector<f32>>,
    c: Vec<DVector<f32>>,
    x: DVector<f32>,
    gates: DVector<f32>,
    out: DVector<f32>,
    units: usize,
}

fn floats(t: &TensorProto) -> Vec<f32> {
    if !t.raw_data.is_empty() {
        t.raw_data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    } else {
        t.float_data.clone()
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl Lstm {
    /// Reads the LSTM and head weights of `path`.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let proto = tract_onnx::onnx()
            .proto_model_for_path(path)
            .with_context(|| format!("reading {}", path.display()))?;
        let graph = proto.graph.context("no graph")?;
        let init: HashMap<&str, &TensorProto> = graph
            .initializer
            .iter()
            .map(|t| (t.name.as_str(), t))
            .collect();
        let get = |name: &str| -> anyhow::Result<(Vec<usize>, Vec<f32>)> {
            let t = init
                .get(name)
                .with_context(|| format!("initializer {name} missing"))?;
            Ok((t.dims.iter().map(|d| *d as usize).collect(), floats(t)))
        };
        let mut layers = Vec::new();
        let mut head = None;
        for n in &graph.node {
            match n.op_type.as_str() {
                "LSTM" => {
                    let (wd, w) = get(&n.input[1])?;
                    let (rd, r) = get(&n.input[2])?;
                    let (_, b) = get(&n.input[3])?;
                    let (g, inp, u) = (wd[1], wd[2], rd[2]);
                    let bias: Vec<f32> = (0..g).map(|i| b[i] + b[g + i]).collect();
                    layers.push(Layer {
                        w: DMatrix::from_row_slice(g, inp, &w),
                        r: DMatrix::from_row_slice(g, u, &r),
                        b: DVector::from_vec(bias),
                    });
                }
                "Gemm" => head = Some((get(&n.input[1])?, get(&n.input[2])?)),
                _ => {}
            }
        }
        let Some(((hd, hw), (_, hb))) = head else {
            bail!("{}: no Gemm head", path.display());
        };
        if layers.is_empty() {
            bail!("{}: no LSTM node", path.display());
        }
        let units = layers[0].r.ncols();
        let n_in = layers[0].w.ncols();
        Ok(Self {
            h: vec![DVector::zeros(units); layers.len()],
            c: vec![DVector::zeros(units); layers.len()],
            x: DVector::zeros(n_in),
            gates: DVector::zeros(4 * units),
            out: DVector::zeros(hd[0]),
            head_w: DMatrix::from_row_slice(hd[0], hd[1], &hw),
            head_b: DVector::from_vec(hb),
            layers,
            units,
        })
    }

    /// Inputs per step.
    pub fn n_in(&self) -> usize {
        self.x.len()
    }

    /// Outputs per step.
    pub fn n_out(&self) -> usize {
        self.out.len()
    }

    /// (layers, units).
    pub fn shape(&self) -> (usize, usize) {
        (self.layers.len(), self.units)
    }

    /// Sets h and c from `[layers, 1, units]` slices.
    pub fn set_state(&mut self, h: &[f32], c: &[f32]) {
        for l in 0..self.layers.len() {
            let s = l * self.units..(l + 1) * self.units;
            self.h[l].copy_from_slice(&h[s.clone()]);
            self.c[l].copy_from_slice(&c[s]);
        }
    }

    /// Writes h and c into `[layers, 1, units]` slices.
    pub fn state(&self, h: &mut [f32], c: &mut [f32]) {
        for l in 0..self.layers.len() {
            let s = l * self.units..(l + 1) * self.units;
            h[s.clone()].copy_from_slice(self.h[l].as_slice());
            c[s].copy_from_slice(self.c[l].as_slice());
        }
    }

    /// One step from normalised `input`; returns the normalised output.
    pub fn step(&mut self, input: &[f32]) -> &[f32] {
        let u = self.units;
        self.x.copy_from_slice(input);
        for l in 0..self.layers.len() {
            let layer = &self.layers[l];
            self.gates.copy_from(&layer.b);
            let (before, rest) = self.h.split_at_mut(l);
            let h = &mut rest[0];
            if l == 0 {
                self.gates.gemv(1.0, &layer.w, &self.x, 1.0);
            } else {
                self.gates.gemv(1.0, &layer.w, &before[l - 1], 1.0);
            }
            self.gates.gemv(1.0, &layer.r, &*h, 1.0);
            let c = &mut self.c[l];
            for j in 0..u {
                let i = sigmoid(self.gates[j]);
                let o = sigmoid(self.gates[u + j]);
                let f = sigmoid(self.gates[2 * u + j]);
                let g = self.gates[3 * u + j].tanh();
                c[j] = f * c[j] + i * g;
                h[j] = o * c[j].tanh();
            }
        }
        self.out.copy_from(&self.head_b);
        let last = &self.h[self.layers.len() - 1];
        self.out.gemv(1.0, &self.head_w, last, 1.0);
        self.out.as_slice()
    }
}
