//! One ONNX Runtime session of a contract-checked model: normalise, step, check, de-normalise.
//! The LSTM state lives here between steps; buffers are sized at load time.

use crate::contract::{check_graph, parse_metadata, ContractError, ModelContract, TensorInfo};
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::{TensorRef, ValueType};
use std::path::{Path, PathBuf};

/// The ONNX Runtime environment of this process (loads the shared library once).
pub type Environment = ort::environment::Environment;

/// How far outside the trained range (in units of the range) a prediction may go before it is
/// refused. 0.5 lets a model extrapolate somewhat (new inclinations) but not run away.
pub const DEFAULT_RANGE_MARGIN: f64 = shared::settings::RANGE_MARGIN;

/// Why the ONNX Runtime library or a model could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The shared library is missing or not ONNX Runtime.
    #[error("cannot load the ONNX Runtime library {}: {reason} (`bash onnx/setup.sh` installs it; set ORT_DYLIB_PATH or --ort-library)", path.display())]
    Library {
        /// The library path tried.
        path: PathBuf,
        /// What the loader said.
        reason: String,
    },
    /// The model file does not exist or cannot be read.
    #[error("cannot read the model {}: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The model breaks its contract.
    #[error(transparent)]
    Contract(#[from] ContractError),
    /// ONNX Runtime refused a session option.
    #[error("ONNX Runtime session set-up for {}: {reason}", path.display())]
    Session {
        /// The file.
        path: PathBuf,
        /// What ONNX Runtime said.
        reason: String,
    },
}

/// Why one step produced no usable prediction.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// An input value was not finite (the state itself is broken).
    #[error("input {name} is {value} (not finite)")]
    NonFiniteInput {
        /// Value name.
        name: &'static str,
        /// The value.
        value: f64,
    },
    /// A predicted value or the LSTM state was not finite.
    #[error("the model produced a non-finite {what}")]
    NonFinite {
        /// "state_out value theta_m1", "h_out", …
        what: String,
    },
    /// A predicted value is further outside the trained range than allowed.
    #[error("predicted {name} = {value:.4} is outside the trained range [{min:.4}, {max:.4}] by more than {margin} of the range")]
    OutOfRange {
        /// Value name.
        name: &'static str,
        /// The de-normalised prediction.
        value: f64,
        /// Trained minimum.
        min: f64,
        /// Trained maximum.
        max: f64,
        /// Allowed margin, fraction of the range.
        margin: f64,
    },
    /// ONNX Runtime failed.
    #[error("ONNX Runtime step failed: {0}")]
    Runtime(String),
}

/// Session settings that matter for latency (measured in the inference benchmark).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionOptions {
    /// Intra-op threads (1: a 50-unit LSTM step is too small to split).
    pub intra_threads: usize,
    /// Let intra-op threads spin between steps (burns a core; only useful with > 1 thread).
    pub spinning: bool,
    /// Allowed excursion beyond the trained range, fraction of the range.
    pub range_margin: f64,
}

impl Default for SessionOptions {
    fn default() -> Self {
        Self {
            intra_threads: shared::settings::INTRA_THREADS,
            spinning: false,
            range_margin: DEFAULT_RANGE_MARGIN,
        }
    }
}

/// Loads the ONNX Runtime shared library and creates the process's environment.
pub fn environment(library: &Path) -> Result<Environment, LoadError> {
    let err = |reason: String| LoadError::Library {
        path: library.to_path_buf(),
        reason,
    };
    if !library.is_file() {
        return Err(err("no such file".into()));
    }
    ort::init_from(library)
        .map_err(|e| err(e.to_string()))?
        .with_name("bilateral-inference")
        .build()
        .map_err(|e| err(e.to_string()))
}

/// Where the ONNX Runtime library is: `explicit`, else `$ORT_DYLIB_PATH`, else the wheel that
/// `onnx/setup.sh` installs into the repository's `.venv` (searched from the executable up).
pub fn find_library(explicit: Option<&Path>) -> Option<PathBuf> {
    if let Some(p) = explicit {
        return Some(p.to_path_buf());
    }
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        return Some(PathBuf::from(p));
    }
    let exe = std::env::current_exe().ok()?;
    for dir in exe.ancestors().skip(1) {
        let lib = dir.join(".venv").join("lib");
        let Ok(entries) = std::fs::read_dir(&lib) else {
            continue;
        };
        for e in entries.flatten() {
            let capi = e.path().join("site-packages/onnxruntime/capi");
            if let Ok(files) = std::fs::read_dir(&capi) {
                for f in files.flatten() {
                    let name = f.file_name().to_string_lossy().to_string();
                    if name.starts_with("libonnxruntime.so.") {
                        return Some(f.path());
                    }
                }
            }
        }
    }
    None
}

fn tensor_info(name: &str, dtype: &ValueType) -> TensorInfo {
    match dtype {
        ValueType::Tensor { ty, shape, .. } => TensorInfo {
            name: name.to_string(),
            is_f32: *ty == ort::value::TensorElementType::Float32,
            shape: shape.to_vec(),
        },
        _ => TensorInfo {
            name: name.to_string(),
            is_f32: false,
            shape: Vec::new(),
        },
    }
}

/// A loaded model, its contract checked, its LSTM state kept between steps.
pub struct ModelSession {
    session: Session,
    contract: ModelContract,
    input_names: Vec<&'static str>,
    output_names: Vec<&'static str>,
    state_in: Vec<f32>,
    h: Vec<f32>,
    c: Vec<f32>,
    prediction: Vec<f64>,
    range_margin: f64,
}

impl std::fmt::Debug for ModelSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModelSession")
            .field("contract", &self.contract)
            .finish_non_exhaustive()
    }
}

impl ModelSession {
    /// Loads `path` and checks its whole contract (metadata and graph).
    pub fn load(
        env: &Environment,
        path: &Path,
        options: SessionOptions,
    ) -> Result<Self, LoadError> {
        let bytes = std::fs::read(path).map_err(|e| LoadError::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let session_err = |e: ort::Error| LoadError::Session {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let mut builder = Session::builder(env)
            .map_err(session_err)?
            .with_optimization_level(GraphOptimizationLevel::All)
            .map_err(|e| session_err(e.into()))?
            .with_intra_threads(options.intra_threads)
            .map_err(|e| session_err(e.into()))?
            .with_inter_threads(1)
            .map_err(|e| session_err(e.into()))?
            .with_intra_op_spinning(options.spinning)
            .map_err(|e| session_err(e.into()))?;
        let session =
            builder
                .commit_from_memory(&bytes)
                .map_err(|e| ContractError::Unreadable {
                    path: path.to_path_buf(),
                    reason: e.to_string(),
                })?;
        let metadata = session.metadata().map_err(|e| ContractError::Unreadable {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let lookup = |k: &str| metadata.custom(k);
        let contract = parse_metadata(path, &lookup)?;
        drop(metadata);
        let inputs: Vec<TensorInfo> = session
            .inputs()
            .iter()
            .map(|o| tensor_info(o.name(), o.dtype()))
            .collect();
        let outputs: Vec<TensorInfo> = session
            .outputs()
            .iter()
            .map(|o| tensor_info(o.name(), o.dtype()))
            .collect();
        check_graph(&contract, &inputs, &outputs)?;
        let state = contract.layers * contract.units;
        Ok(Self {
            input_names: contract.kind.input_layout(),
            output_names: contract.kind.output_layout(),
            state_in: vec![0.0; contract.n_in()],
            h: vec![0.0; state],
            c: vec![0.0; state],
            prediction: vec![0.0; contract.n_out()],
            range_margin: options.range_margin,
            session,
            contract,
        })
    }

    /// The checked contract.
    pub fn contract(&self) -> &ModelContract {
        &self.contract
    }

    /// Zeroes the LSTM state (start of a trial).
    pub fn reset(&mut self) {
        self.h.fill(0.0);
        self.c.fill(0.0);
    }

    /// Runs `steps` throw-away steps on mid-range inputs, then resets: ONNX Runtime allocates
    /// its arena and picks kernels on the first runs, which must not happen on a deadline.
    pub fn warm_up(&mut self, steps: usize) -> Result<(), StepError> {
        let mid: Vec<f64> = (0..self.contract.n_in())
            .map(|i| 0.5 * (self.contract.input.min[i] + self.contract.input.max[i]))
            .collect();
        for _ in 0..steps {
            self.step(&mid)?;
        }
        self.reset();
        Ok(())
    }

    /// One 20 ms step: `input` in physical units (contract input layout), the prediction in
    /// physical units (output layout). A failed step leaves the LSTM state as it was.
    pub fn step(&mut self, input: &[f64]) -> Result<&[f64], StepError> {
        let c = &self.contract;
        for (i, x) in input.iter().enumerate().take(c.n_in()) {
            if !x.is_finite() {
                return Err(StepError::NonFiniteInput {
                    name: self.input_names[i],
                    value: *x,
                });
            }
            self.state_in[i] = ((x - c.input.min[i]) / c.input.span(i)) as f32;
        }
        let (l, u) = (c.layers, c.units);
        let rt = |e: ort::Error| StepError::Runtime(e.to_string());
        let state_in =
            TensorRef::from_array_view(([1usize, c.n_in()], &self.state_in[..])).map_err(rt)?;
        let h_in = TensorRef::from_array_view(([l, 1usize, u], &self.h[..])).map_err(rt)?;
        let c_in = TensorRef::from_array_view(([l, 1usize, u], &self.c[..])).map_err(rt)?;
        let outputs = self
            .session
            .run(ort::inputs![state_in, h_in, c_in])
            .map_err(rt)?;
        let (_, out) = outputs[0].try_extract_tensor::<f32>().map_err(rt)?;
        let (_, h_out) = outputs[1].try_extract_tensor::<f32>().map_err(rt)?;
        let (_, c_out) = outputs[2].try_extract_tensor::<f32>().map_err(rt)?;
        if out.len() != self.prediction.len()
            || h_out.len() != self.h.len()
            || c_out.len() != self.c.len()
        {
            return Err(StepError::Runtime(format!(
                "output sizes {}/{}/{} differ from the contract's {}/{}/{}",
                out.len(),
                h_out.len(),
                c_out.len(),
                self.prediction.len(),
                self.h.len(),
                self.c.len()
            )));
        }
        if let Some(i) = out.iter().position(|v| !v.is_finite()) {
            return Err(StepError::NonFinite {
                what: format!("state_out value {}", self.output_names[i]),
            });
        }
        if h_out.iter().chain(c_out.iter()).any(|v| !v.is_finite()) {
            return Err(StepError::NonFinite {
                what: "LSTM state (h_out/c_out)".into(),
            });
        }
        let margin = self.range_margin;
        for (i, v) in out.iter().enumerate() {
            let x = f64::from(*v);
            if x < -margin || x > 1.0 + margin {
                let value = x * c.output.span(i) + c.output.min[i];
                return Err(StepError::OutOfRange {
                    name: self.output_names[i],
                    value,
                    min: c.output.min[i],
                    max: c.output.max[i],
                    margin,
                });
            }
            self.prediction[i] = x * c.output.span(i) + c.output.min[i];
        }
        self.h.copy_from_slice(h_out);
        self.c.copy_from_slice(c_out);
        Ok(&self.prediction)
    }
}
