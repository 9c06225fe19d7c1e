//! Drains the recorded topics and writes records until the expected cycle count is reached.

use crate::join::{JoinError, Joiner};
use dataset::{DatasetError, DatasetWriter, SampleRecord};
use iceoryx2::prelude::Node;
use shared::ipc::{self, Ipc, IpcError, Sub, Topic};
use shared::msg::{BilateralState, WorldSample};
use shared::process::termination_requested;
use std::time::{Duration, Instant};

/// The recorder's ports.
pub struct Ports {
    /// Keeps the node alive.
    pub node: Node<Ipc>,
    /// Controller state.
    pub state: Sub<BilateralState>,
    /// Simulator ground truth (absent with a real driver).
    pub world: Option<Sub<WorldSample>>,
}

impl Ports {
    /// Subscribes under `prefix`.
    pub fn open(prefix: &str, with_world: bool) -> Result<Self, IpcError> {
        let node = ipc::node("recorder", prefix)?;
        Ok(Self {
            state: BilateralState::subscriber(&node)?,
            world: if with_world {
                Some(WorldSample::subscriber(&node)?)
            } else {
                None
            },
            node,
        })
    }
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A stream lost samples or reordered them.
    #[error("recording broken after {written} records: {source}")]
    Continuity {
        /// Records written before the break.
        written: u64,
        /// What broke.
        source: JoinError,
    },
    /// Nothing arrived for too long.
    #[error("no sample for {idle_s:.1} s after {written} records (state {states}, world {worlds} received): a publisher stopped")]
    Stalled {
        /// Records written.
        written: u64,
        /// State samples received.
        states: u64,
        /// World samples received.
        worlds: u64,
        /// How long it waited, s.
        idle_s: f64,
    },
    /// SIGINT/SIGTERM before the run ended; the file holds what arrived.
    #[error("interrupted after {written} of {expected} records")]
    Interrupted {
        /// Records written.
        written: u64,
        /// Records expected.
        expected: u64,
    },
    /// Writing the dataset failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
}

/// Timeouts of the loop.
#[derive(Debug, Clone, Copy)]
pub struct Timeouts {
    /// Before the first sample.
    pub first: Duration,
    /// Between samples.
    pub between: Duration,
}

/// Records `expected` cycles into `writer`. The file is finished (valid, with every record
/// received) in every outcome but a dataset error; only the caller decides whether the trial
/// counts as complete.
pub fn record(
    ports: &Ports,
    joiner: &mut Joiner,
    mut writer: DatasetWriter<SampleRecord>,
    expected: u64,
    timeouts: Timeouts,
) -> Result<u64, RecordError> {
    let mut written = 0u64;
    let mut last_progress = Instant::now();
    let outcome = loop {
        let mut progress = false;
        let mut broken = None;
        while let Some(s) = ipc::receive(&ports.state) {
            progress = true;
            if let Err(e) = joiner.push_state(s) {
                broken = Some(e);
                break;
            }
        }
        if let Some(world) = &ports.world {
            while let Some(w) = ipc::receive(world) {
                progress = true;
                if let Err(e) = joiner.push_world(w) {
                    broken = Some(e);
                    break;
                }
            }
        }
        while let Some(r) = joiner.pop() {
            if written < expected {
                writer.append(&r)?;
                written += 1;
            }
        }
        if let Some(source) = broken {
            break Err(RecordError::Continuity { written, source });
        }
        if written >= expected {
            break Ok(written);
        }
        if termination_requested() {
            break Err(RecordError::Interrupted { written, expected });
        }
        if progress {
            last_progress = Instant::now();
        } else {
            let limit = if written == 0 && joiner.states_received() == 0 {
                timeouts.first
            } else {
                timeouts.between
            };
            let idle = last_progress.elapsed();
            if idle > limit {
                break Err(RecordError::Stalled {
                    written,
                    states: joiner.states_received(),
                    worlds: joiner.worlds_received(),
                    idle_s: idle.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    writer.finish()?;
    outcome
}
