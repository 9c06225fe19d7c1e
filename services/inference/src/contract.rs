//! The model contract (`onnx/CONTRACT.md`), read from an ONNX file's metadata and graph and
//! checked completely before a run starts: a model that does not say exactly what it is, or
//! says something the runtime cannot honour, never drives the robot.

use std::fmt;
use std::path::{Path, PathBuf};

/// Contract version this runtime implements.
pub const CONTRACT_VERSION: &str = "1";
/// Every model steps at 20 ms (PAPER-NOTES: the model steps every 20 ms).
pub const STEP_PERIOD_S: f64 = shared::params::MODEL_STEP_PERIOD_S;
/// Most priming steps a model may declare (`bilateral.prime_steps`): the first 20 ms tick
/// runs them all before its command, so they are bounded (1 s of steps).
pub const MAX_PRIME_STEPS: u32 = 50;

/// The slave's 9 values, in contract order (the dataset's column names).
pub const SLAVE_LAYOUT: [&str; 9] = [
    "theta_s1",
    "theta_s2",
    "theta_s3",
    "dtheta_s1",
    "dtheta_s2",
    "dtheta_s3",
    "tau_s1",
    "tau_s2",
    "tau_s3",
];
/// The master's 9 values, in contract order.
pub const MASTER_LAYOUT: [&str; 9] = [
    "theta_m1",
    "theta_m2",
    "theta_m3",
    "dtheta_m1",
    "dtheta_m2",
    "dtheta_m3",
    "tau_m1",
    "tau_m2",
    "tau_m3",
];
/// SI units of one robot's 9 values.
pub const ROBOT_UNITS: [&str; 9] = [
    "rad", "rad", "rad", "rad/s", "rad/s", "rad/s", "N*m", "N*m", "N*m",
];

/// What the model maps (PAPER-NOTES, "Models").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    /// Slave state in, slave state out.
    S2s,
    /// Slave state in, master state out.
    S2m,
    /// Slave and (virtual) master state in, both out.
    Sm2sm,
}

impl ModelKind {
    /// The contract's name of the kind.
    pub fn name(self) -> &'static str {
        match self {
            Self::S2s => "s2s",
            Self::S2m => "s2m",
            Self::Sm2sm => "sm2sm",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        match s {
            "s2s" => Some(Self::S2s),
            "s2m" => Some(Self::S2m),
            "sm2sm" => Some(Self::Sm2sm),
            _ => None,
        }
    }

    /// Input value names, in order.
    pub fn input_layout(self) -> Vec<&'static str> {
        match self {
            Self::S2s | Self::S2m => SLAVE_LAYOUT.to_vec(),
            Self::Sm2sm => SLAVE_LAYOUT.iter().chain(&MASTER_LAYOUT).copied().collect(),
        }
    }

    /// Output value names, in order.
    pub fn output_layout(self) -> Vec<&'static str> {
        match self {
            Self::S2s => SLAVE_LAYOUT.to_vec(),
            Self::S2m => MASTER_LAYOUT.to_vec(),
            Self::Sm2sm => SLAVE_LAYOUT.iter().chain(&MASTER_LAYOUT).copied().collect(),
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How the model was trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Training {
    /// Every step's input was the recorded value.
    TeacherForcing,
    /// The model's own output was fed back, the recorded value put back every few steps.
    Autoregressive,
}

impl Training {
    /// The contract's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::TeacherForcing => "teacher-forcing",
            Self::Autoregressive => "autoregressive",
        }
    }
}

/// Min-max normalisation ranges of one side (input or output).
#[derive(Debug, Clone, PartialEq)]
pub struct Ranges {
    /// Per-value minimum over the training set.
    pub min: Vec<f64>,
    /// Per-value maximum over the training set.
    pub max: Vec<f64>,
}

impl Ranges {
    /// `max − min`, with 1 where the range is zero (the contract's rule).
    pub fn span(&self, i: usize) -> f64 {
        let s = self.max[i] - self.min[i];
        if s > 0.0 {
            s
        } else {
            1.0
        }
    }
}

/// A model's complete, checked contract.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelContract {
    /// The file it came from.
    pub path: PathBuf,
    /// What it maps.
    pub kind: ModelKind,
    /// How it was trained.
    pub training: Training,
    /// Steps between recorded values in AR training (0 for teacher forcing).
    pub ar_reset_steps: u32,
    /// Times a trial's first input is fed before the step whose output is the first command
    /// (`bilateral.prime_steps`, optional, 0 when absent; onnx/CONTRACT.md, "Priming").
    pub prime_steps: u32,
    /// The conditions it was trained for, `key=value` pairs (`bilateral.conditions`, optional:
    /// e.g. `letter=A` for a per-letter writing model; empty: every condition of its task).
    pub conditions: Vec<String>,
    /// Task it was trained on.
    pub task: String,
    /// LSTM layers.
    pub layers: usize,
    /// Units per layer.
    pub units: usize,
    /// Step period, s.
    pub step_period_s: f64,
    /// Input normalisation.
    pub input: Ranges,
    /// Output normalisation.
    pub output: Ranges,
    /// Epochs trained (informational).
    pub epochs: Option<u32>,
    /// Training data (informational).
    pub dataset: Option<String>,
}

impl ModelContract {
    /// Number of input values.
    pub fn n_in(&self) -> usize {
        self.input.min.len()
    }

    /// Number of output values.
    pub fn n_out(&self) -> usize {
        self.output.min.len()
    }

    /// Refuses a model whose declared output ranges lie outside what the robot can do: a
    /// position beyond the soft joint limits, a force beyond
    /// [`MAX_FORCE_COMMAND_RATIO`](shared::params::MAX_FORCE_COMMAND_RATIO) × the motor limit.
    /// (Velocities have no limit in `shared::params`: the robot's are not stated.)
    pub fn check_robot(&self, limits: &shared::params::SafetyLimits) -> Result<(), ContractError> {
        let layout = self.kind.output_layout();
        for (i, name) in layout.iter().enumerate() {
            let joint = name
                .chars()
                .last()
                .and_then(|c| c.to_digit(10))
                .map_or(0, |d| d as usize - 1)
                .min(shared::params::JOINTS - 1);
            let (min, max) = (self.output.min[i], self.output.max[i]);
            let refused = |unit: &'static str, limit: String| ContractError::BeyondRobot {
                path: self.path.clone(),
                name,
                min,
                max,
                unit,
                limit,
            };
            if name.starts_with("theta") {
                let (lo, hi) = (limits.joint_min_rad[joint], limits.joint_max_rad[joint]);
                if min < lo || max > hi {
                    return Err(refused("rad", format!("soft joint limits {lo} … {hi} rad")));
                }
            } else if name.starts_with("tau") {
                let most = shared::params::MAX_FORCE_COMMAND_RATIO * limits.max_torque_nm[joint];
                if min < -most || max > most {
                    return Err(refused(
                        "N*m",
                        format!(
                            "±{most} N*m ({} × the motor limit of {} N*m)",
                            shared::params::MAX_FORCE_COMMAND_RATIO,
                            limits.max_torque_nm[joint]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The whole contract as `bilateral-inference --check` prints it: one line per field,
    /// then one per input and output value with its unit and trained range.
    pub fn details(&self) -> String {
        let mut t = String::new();
        let mut line = |k: &str, v: String| t.push_str(&format!("  {k:<14} {v}\n"));
        line("kind", self.kind.to_string());
        line(
            "training",
            format!(
                "{} (AR reset every {} steps)",
                self.training.name(),
                self.ar_reset_steps
            ),
        );
        line("task", self.task.clone());
        line(
            "conditions",
            if self.conditions.is_empty() {
                "every condition of the task".into()
            } else {
                self.conditions.join(",")
            },
        );
        line("network", format!("{} × {} LSTM", self.layers, self.units));
        line("step period", format!("{} s", self.step_period_s));
        line("priming", format!("{} steps", self.prime_steps));
        line(
            "epochs",
            self.epochs.map_or("not stated".into(), |e| e.to_string()),
        );
        line(
            "dataset",
            self.dataset.clone().unwrap_or_else(|| "not stated".into()),
        );
        let values = |t: &mut String, what: &str, layout: Vec<&'static str>, r: &Ranges| {
            for (i, name) in layout.iter().enumerate() {
                let unit = if name.starts_with("theta") {
                    "rad"
                } else if name.starts_with("dtheta") {
                    "rad/s"
                } else {
                    "N*m"
                };
                t.push_str(&format!(
                    "  {what:<6} {name:<10} {unit:<6} trained {:.4} … {:.4}\n",
                    r.min[i], r.max[i]
                ));
            }
        };
        values(&mut t, "input", self.kind.input_layout(), &self.input);
        values(&mut t, "output", self.kind.output_layout(), &self.output);
        t
    }

    /// One line for logs and reports.
    pub fn describe(&self) -> String {
        format!(
            "{} ({}, {} × {} LSTM, trained on {}{}{})",
            self.kind,
            self.training.name(),
            self.layers,
            self.units,
            self.task,
            if self.conditions.is_empty() {
                String::new()
            } else {
                format!(" {}", self.conditions.join(","))
            },
            self.epochs
                .map(|e| format!(", {e} epochs"))
                .unwrap_or_default()
        )
    }
}

/// Why a model file was refused. Every variant names the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum ContractError {
    /// The file could not be loaded by ONNX Runtime at all.
    #[error("{}: not a loadable ONNX model: {reason}", path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// What ONNX Runtime said.
        reason: String,
    },
    /// A required metadata key is absent.
    #[error("{}: metadata key `{key}` is missing (see onnx/CONTRACT.md)", path.display())]
    MissingKey {
        /// The file.
        path: PathBuf,
        /// The key.
        key: &'static str,
    },
    /// A metadata value is malformed or not what this runtime supports.
    #[error("{}: metadata `{key}` = {value:?}: {reason}", path.display())]
    BadValue {
        /// The file.
        path: PathBuf,
        /// The key.
        key: &'static str,
        /// What the file says (shortened).
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A graph input or output is missing, mistyped or has the wrong shape.
    #[error("{}: graph {direction} `{name}`: {reason}", path.display())]
    Graph {
        /// The file.
        path: PathBuf,
        /// "input" or "output".
        direction: &'static str,
        /// Tensor name.
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The model's trained output range reaches beyond what the robot can do.
    #[error("{}: the trained range of {name} is {min} … {max} {unit}, beyond the robot's {limit}: its commands could not be followed", path.display())]
    BeyondRobot {
        /// The file.
        path: PathBuf,
        /// The output value.
        name: &'static str,
        /// Its declared minimum.
        min: f64,
        /// Its declared maximum.
        max: f64,
        /// "rad" or "N*m".
        unit: &'static str,
        /// The robot's limit, in words.
        limit: String,
    },
    /// The model is valid but not the one the run asked for.
    #[error("{}: {field} is {found}, but the run expects {expected}", path.display())]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// Which field.
        field: &'static str,
        /// What the model says.
        found: String,
        /// What the run expects.
        expected: String,
    },
}

/// Metadata as read from the file: a lookup by key.
pub trait MetadataSource {
    /// The value of `key`, if present.
    fn get(&self, key: &str) -> Option<String>;
}

impl<F: Fn(&str) -> Option<String>> MetadataSource for F {
    fn get(&self, key: &str) -> Option<String> {
        self(key)
    }
}

struct Reader<'a> {
    path: &'a Path,
    meta: &'a dyn MetadataSource,
}

impl Reader<'_> {
    fn required(&self, key: &'static str) -> Result<String, ContractError> {
        self.meta.get(key).ok_or_else(|| ContractError::MissingKey {
            path: self.path.to_path_buf(),
            key,
        })
    }

    fn bad(&self, key: &'static str, value: &str, reason: impl Into<String>) -> ContractError {
        let mut v = value.to_string();
        if v.len() > 80 {
            v.truncate(77);
            v.push_str("...");
        }
        ContractError::BadValue {
            path: self.path.to_path_buf(),
            key,
            value: v,
            reason: reason.into(),
        }
    }

    fn number<T: std::str::FromStr>(&self, key: &'static str) -> Result<T, ContractError> {
        let v = self.required(key)?;
        v.trim()
            .parse()
            .map_err(|_| self.bad(key, &v, "not a number"))
    }

    fn list(&self, key: &'static str, expected: &[&str]) -> Result<(), ContractError> {
        let v = self.required(key)?;
        let got: Vec<&str> = v.split(',').map(str::trim).collect();
        if got != expected {
            return Err(self.bad(key, &v, format!("expected \"{}\"", expected.join(","))));
        }
        Ok(())
    }

    fn floats(&self, key: &'static str, n: usize) -> Result<Vec<f64>, ContractError> {
        let v = self.required(key)?;
        let values: Result<Vec<f64>, _> = v.split(',').map(|x| x.trim().parse::<f64>()).collect();
        let values =
            values.map_err(|_| self.bad(key, &v, "not a comma-separated list of numbers"))?;
        if values.len() != n {
            return Err(self.bad(key, &v, format!("{} values, expected {n}", values.len())));
        }
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            return Err(self.bad(key, &v, format!("value {} is not finite", i + 1)));
        }
        Ok(values)
    }

    fn ranges(
        &self,
        min_key: &'static str,
        max_key: &'static str,
        layout: &[&str],
    ) -> Result<Ranges, ContractError> {
        let min = self.floats(min_key, layout.len())?;
        let max = self.floats(max_key, layout.len())?;
        if let Some(i) = (0..layout.len()).find(|&i| max[i] < min[i]) {
            let v = self.required(max_key)?;
            return Err(self.bad(
                max_key,
                &v,
                format!("{} has max {} below min {}", layout[i], max[i], min[i]),
            ));
        }
        Ok(Ranges { min, max })
    }
}

/// Reads and checks the metadata half of the contract.
pub fn parse_metadata(
    path: &Path,
    meta: &dyn MetadataSource,
) -> Result<ModelContract, ContractError> {
    let r = Reader { path, meta };
    let version = r.required("bilateral.contract")?;
    if version.trim() != CONTRACT_VERSION {
        return Err(r.bad(
            "bilateral.contract",
            &version,
            format!("this runtime implements contract version {CONTRACT_VERSION}"),
        ));
    }
    let kind_s = r.required("bilateral.kind")?;
    let kind = ModelKind::parse(kind_s.trim())
        .ok_or_else(|| r.bad("bilateral.kind", &kind_s, "expected s2s, s2m or sm2sm"))?;
    let training_s = r.required("bilateral.training")?;
    let training = match training_s.trim() {
        "teacher-forcing" => Training::TeacherForcing,
        "autoregressive" => Training::Autoregressive,
        _ => {
            return Err(r.bad(
                "bilateral.training",
                &training_s,
                "expected teacher-forcing or autoregressive",
            ))
        }
    };
    if kind == ModelKind::S2m && training == Training::Autoregressive {
        return Err(r.bad(
            "bilateral.training",
            &training_s,
            "an s2m model cannot be trained autoregressively (its output is not its input)",
        ));
    }
    let ar_reset_steps: u32 = r.number("bilateral.ar_reset_steps")?;
    let prime_steps: u32 = match meta.get("bilateral.prime_steps") {
        None => 0,
        Some(_) => r.number("bilateral.prime_steps")?,
    };
    if prime_steps > MAX_PRIME_STEPS {
        return Err(r.bad(
            "bilateral.prime_steps",
            &prime_steps.to_string(),
            format!("at most {MAX_PRIME_STEPS} priming steps"),
        ));
    }
    let conditions: Vec<String> = match meta.get("bilateral.conditions") {
        None => Vec::new(),
        Some(text) => {
            let pairs: Vec<String> = text
                .split(',')
                .map(|p| p.trim().to_string())
                .filter(|p| !p.is_empty())
                .collect();
            if let Some(bad) = pairs.iter().find(|p| {
                p.split_once('=')
                    .is_none_or(|(k, v)| k.trim().is_empty() || v.trim().is_empty())
            }) {
                return Err(r.bad(
                    "bilateral.conditions",
                    text.as_str(),
                    format!("{bad:?} is not key=value (e.g. letter=A)"),
                ));
            }
            pairs
        }
    };
    let task = r.required("bilateral.task")?.trim().to_string();
    if !matches!(task.as_str(), "drawing" | "erasing" | "writing") {
        return Err(r.bad(
            "bilateral.task",
            &task,
            "expected drawing, erasing or writing",
        ));
    }
    let layers: usize = r.number("bilateral.layers")?;
    let units: usize = r.number("bilateral.units")?;
    if layers == 0 || units == 0 {
        return Err(r.bad("bilateral.layers", &layers.to_string(), "must be positive"));
    }
    let step_period_s: f64 = r.number("bilateral.step_period_s")?;
    if (step_period_s - STEP_PERIOD_S).abs() > 1e-9 {
        return Err(r.bad(
            "bilateral.step_period_s",
            &step_period_s.to_string(),
            format!("this runtime steps every {STEP_PERIOD_S} s"),
        ));
    }
    let input_layout = kind.input_layout();
    let output_layout = kind.output_layout();
    r.list("bilateral.input_layout", &input_layout)?;
    r.list("bilateral.output_layout", &output_layout)?;
    let units_of = |layout: &[&str]| -> Vec<&'static str> {
        layout
            .iter()
            .map(|name| {
                if name.starts_with("theta") {
                    "rad"
                } else if name.starts_with("dtheta") {
                    "rad/s"
                } else {
                    "N*m"
                }
            })
            .collect()
    };
    r.list("bilateral.input_units", &units_of(&input_layout))?;
    r.list("bilateral.output_units", &units_of(&output_layout))?;
    let input = r.ranges("bilateral.input_min", "bilateral.input_max", &input_layout)?;
    let output = r.ranges(
        "bilateral.output_min",
        "bilateral.output_max",
        &output_layout,
    )?;
    Ok(ModelContract {
        path: path.to_path_buf(),
        kind,
        training,
        ar_reset_steps,
        prime_steps,
        conditions,
        task,
        layers,
        units,
        step_period_s,
        input,
        output,
        epochs: meta
            .get("bilateral.epochs")
            .and_then(|e| e.trim().parse().ok()),
        dataset: meta.get("bilateral.dataset"),
    })
}

/// One graph tensor as ONNX Runtime describes it: name, whether it is float32, its shape
/// (−1 for a dynamic dimension).
#[derive(Debug, Clone, PartialEq)]
pub struct TensorInfo {
    /// Tensor name.
    pub name: String,
    /// Element type is float32.
    pub is_f32: bool,
    /// Dimensions, −1 where dynamic.
    pub shape: Vec<i64>,
}

/// Checks the graph half of the contract: names, order, dtype and shapes of the six tensors.
pub fn check_graph(
    contract: &ModelContract,
    inputs: &[TensorInfo],
    outputs: &[TensorInfo],
) -> Result<(), ContractError> {
    let (l, h) = (contract.layers as i64, contract.units as i64);
    let check = |direction: &'static str,
                 list: &[TensorInfo],
                 expected: [(&'static str, Vec<i64>); 3]|
     -> Result<(), ContractError> {
        let err = |name: &'static str, reason: String| ContractError::Graph {
            path: contract.path.clone(),
            direction,
            name,
            reason,
        };
        if list.len() != 3 {
            let names: Vec<&str> = list.iter().map(|t| t.name.as_str()).collect();
            return Err(err(
                expected[0].0,
                format!(
                    "the graph has {} {direction}s ({}), the contract 3",
                    list.len(),
                    names.join(", ")
                ),
            ));
        }
        for (i, (name, shape)) in expected.iter().enumerate() {
            let Some(t) = list.iter().find(|t| t.name == *name) else {
                return Err(err(name, "missing".into()));
            };
            if list[i].name != *name {
                return Err(err(
                    name,
                    format!("at position {i} the graph has `{}`", list[i].name),
                ));
            }
            if !t.is_f32 {
                return Err(err(name, "element type is not float32".into()));
            }
            let fits = t.shape.len() == shape.len()
                && t.shape.iter().zip(shape).all(|(a, b)| *a == *b || *a < 0);
            if !fits {
                return Err(err(
                    name,
                    format!("shape {:?}, the contract says {:?}", t.shape, shape),
                ));
            }
        }
        Ok(())
    };
    check(
        "input",
        inputs,
        [
            ("state_in", vec![1, contract.n_in() as i64]),
            ("h_in", vec![l, 1, h]),
            ("c_in", vec![l, 1, h]),
        ],
    )?;
    check(
        "output",
        outputs,
        [
            ("state_out", vec![1, contract.n_out() as i64]),
            ("h_out", vec![l, 1, h]),
            ("c_out", vec![l, 1, h]),
        ],
    )
}

#[cfg(test)]
mod tests;
