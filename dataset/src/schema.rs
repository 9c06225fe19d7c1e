//! `schema.json`: the machine-readable description of a set's files (every field's type, unit,
//! role and meaning, the rates), written beside every set so that no reader — an exporter,
//! LeRobot, a lab's own scripts — needs the README to know which column is the follower's
//! state and which the leader's action.

use crate::{Column, NpyRecord, Role, SampleRecord, TraceRecord};
use serde_json::{json, Value};
use shared::params::{CONTROL_PERIOD_S, MODEL_STEP_PERIOD_S};
use std::path::Path;

/// Name and version of the layout `schema.json` describes. The version counts the record
/// layouts: 2 appended the slave command and the model prediction to `samples.npy`.
pub const SCHEMA: &str = "bilateral.dataset/2";

/// The file name, at the top of a set folder.
pub const SCHEMA_FILE: &str = "schema.json";

fn columns(cols: &[Column], base: usize) -> Vec<Value> {
    cols.iter()
        .enumerate()
        .map(|(i, c)| {
            json!({
                "name": c.name,
                "dtype": c.dtype.descr(),
                "unit": c.unit,
                "role": c.role.name(),
                "description": c.description.trim(),
                "since_version": if i < base { 1 } else { 2 },
            })
        })
        .collect()
}

/// The schema of `samples.npy` and `trace.npy` as JSON.
pub fn schema() -> Value {
    let roles: serde_json::Map<String, Value> = Role::ALL
        .iter()
        .map(|r| (r.name().to_string(), Value::from(r.meaning())))
        .collect();
    json!({
        "schema": SCHEMA,
        "control_rate_hz": (1.0 / CONTROL_PERIOD_S).round(),
        "model_rate_hz": (1.0 / MODEL_STEP_PERIOD_S).round(),
        "robots": {
            "master": "the leader: the arm the person holds in teleoperation (idle in autonomous runs)",
            "slave": "the follower: the arm with the tool that does the task",
            "joints": "1 = base yaw, 2 = shoulder, 3 = elbow (absolute, from the vertical)"
        },
        "roles": roles,
        "files": {
            "samples.npy": {
                "rows": "one per 1 ms control cycle, gap-free",
                "fields": columns(SampleRecord::COLUMNS, SampleRecord::BASE_FIELDS),
            },
            "trace.npy": {
                "rows": "one per cycle the tool marked (or erased) the paper; joins samples.npy on cycle",
                "fields": columns(TraceRecord::COLUMNS, TraceRecord::BASE_FIELDS),
            },
        },
    })
}

/// Writes `schema.json` into `set_dir` (atomically: a temporary file renamed).
pub fn write_schema(set_dir: &Path) -> std::io::Result<()> {
    let tmp = set_dir.join(".schema.json.tmp");
    let text = serde_json::to_string_pretty(&schema()).expect("the schema is plain JSON");
    std::fs::write(&tmp, text + "\n")?;
    std::fs::rename(&tmp, set_dir.join(SCHEMA_FILE))
}
