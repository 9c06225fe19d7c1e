//! Drains the recorded topics and writes records until the expected cycle count is reached.

use crate::join::{JoinError, Joiner};
use dataset::{DatasetError, DatasetWriter, SampleRecord};
use iceoryx2::prelude::Node;
use shared::clock::ClockMode;
use shared::ipc::{self, Ipc, IpcError, Sub, Topic, Wake};
use shared::msg::{BilateralState, WorldBatch};
use shared::process::termination_requested;
use shared::topics;
use std::time::{Duration, Instant};

/// Realtime: drain every 2 ms (the buffers hold 8 s; the machine idles between cycles).
const DRAIN_PERIOD: Duration = Duration::from_millis(2);
/// Lockstep: the longest sleep between the controller's notifications (a stall is still
/// noticed within [`Timeouts::between`], a signal at once: it interrupts the wait).
const NOTIFIED_WAIT: Duration = Duration::from_millis(100);
/// Lockstep, every state in: the world samples still due follow within microseconds.
const LAST_NAP: Duration = Duration::from_micros(100);

/// The recorder's ports.
pub struct Ports {
    /// Keeps the node alive.
    pub node: Node<Ipc>,
    /// Controller state.
    pub state: Sub<BilateralState>,
    /// Simulator ground truth, in batches (absent with a real driver).
    pub world: Option<Sub<WorldBatch>>,
    /// Lockstep: the controller's notification that a batch of states waits
    /// ([`topics::RECORDED_READY`]). Draining on a clock instead would make the recorder
    /// wake every few hundred cycles and take a core from the two processes that spin for
    /// each other; measured on 2 cores, its drains then sat on the controller's core for
    /// 0.2–0.3 ms every 2 ms of a 3 s drawing trial.
    pub recorded_ready: Option<Wake>,
}

impl Ports {
    /// Subscribes under `prefix`, for a controller on `clock`.
    pub fn open(prefix: &str, with_world: bool, clock: ClockMode) -> Result<Self, IpcError> {
        let node = ipc::node("recorder", prefix)?;
        Ok(Self {
            state: BilateralState::subscriber(&node)?,
            world: if with_world {
                Some(WorldBatch::subscriber(&node)?)
            } else {
                None
            },
            recorded_ready: match clock {
                ClockMode::Lockstep => Some(Wake::open(&node, topics::RECORDED_READY)?),
                ClockMode::Realtime => None,
            },
            node,
        })
    }

    /// Replaces the world subscriber by one that receives the batches the simulator's
    /// publisher keeps ([`Topic::late_subscriber`]): a new port is a change in the service's
    /// subscriber list, which makes both sides connect afresh.
    fn reopen_world(&mut self) -> Result<(), IpcError> {
        if self.world.is_some() {
            // The old port goes first: the service allows only so many subscribers.
            self.world = None;
            self.world = Some(WorldBatch::late_subscriber(&self.node)?);
        }
        Ok(())
    }

    /// Waits before the next drain: realtime, [`DRAIN_PERIOD`]; lockstep, until the
    /// controller says a batch waits (or, once every state is in, briefly for the last world
    /// samples).
    fn pause(&self, states_in: bool) {
        match &self.recorded_ready {
            None => std::thread::sleep(DRAIN_PERIOD),
            Some(_) if states_in => std::thread::sleep(LAST_NAP),
            Some(ready) => {
                ready.wait(NOTIFIED_WAIT);
            }
        }
    }
}

/// iceoryx2's connection failures in this process, as a stall's cause: a subscriber that
/// could not connect to a new publisher receives nothing from it, and iceoryx2 does not retry.
fn unmade_connections() -> Option<String> {
    let n = ipc::connection_failures();
    (n > 0).then(|| {
        format!("{n} connection(s) to a new publisher or subscriber could not be made, and iceoryx2 does not retry them")
    })
}

/// The stream whose subscriber was never connected, when a stall has one stream empty and
/// the other two batches or more in: the simulator publishes its world right after each sample
/// the states answer, so neither publisher stopped (seen in 1–3 % of fresh per-trial processes
/// on a quiet 2-core host while the publishers' sends reported delivery; docs/status.md).
fn never_connected(with_world: bool, states: u64, worlds: u64) -> Option<&'static str> {
    let plenty = 2 * shared::msg::WORLD_BATCH as u64;
    if !with_world {
        None
    } else if states >= plenty && worlds == 0 {
        Some("world")
    } else if worlds >= plenty && states == 0 {
        Some("state")
    } else {
        None
    }
}

/// The world subscriber is reopened when this many batches' worth of controller states have
/// arrived and not one world sample: the simulator publishes each batch as its last sample is
/// sent, so by then the world should have come ([`Topic::late_subscriber`]).
const WORLD_REOPEN_BATCHES: u64 = 2;

/// How often the recorder reopens a world subscriber that received nothing, at
/// [`WORLD_REOPEN_BATCHES`], twice and three times as many batches of states: the publisher
/// keeps [`Topic::HISTORY`] batches, more than the last one leaves behind.
const WORLD_REOPENS: u64 = 3;

/// Whether the world subscriber should be reopened now, after `reopened` reopens: states have
/// come for the next threshold's batches and the world not at all (a subscriber iceoryx2 never
/// connected to the simulator's publisher; docs/status.md).
fn world_reopen_due(with_world: bool, states: u64, worlds: u64, reopened: u64) -> bool {
    let due_at = (reopened + 1) * WORLD_REOPEN_BATCHES * shared::msg::WORLD_BATCH as u64;
    with_world && worlds == 0 && reopened < WORLD_REOPENS && states >= due_at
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
    #[error("no sample for {idle_s:.1} s after {written} records (state {states}, world {worlds} received): {}", match receive_error {
        Some(e) => format!("iceoryx2 failed to deliver ({e})"),
        None => "a publisher stopped".to_string(),
    })]
    Stalled {
        /// Records written.
        written: u64,
        /// State samples received.
        states: u64,
        /// World samples received.
        worlds: u64,
        /// How long it waited, s.
        idle_s: f64,
        /// The first failure iceoryx2 reported while receiving, if any: then the data may
        /// have been sent but never reached this process.
        receive_error: Option<String>,
    },
    /// One recorded stream came in full and the other not at all: iceoryx2 never connected
    /// that subscriber to its publisher ([`shared::process::UNCONNECTED_REASON`]); the file
    /// holds no record. The trial itself ran; fresh processes record it.
    #[error("{states} states and {worlds} world samples received, then nothing for {idle_s:.1} s: the {stream} subscriber was never connected to its publisher ({})", shared::process::UNCONNECTED_REASON)]
    Unconnected {
        /// "state" or "world".
        stream: &'static str,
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

/// The sample a receive gave, if any; the first failure is kept in `first_error` (it says
/// why a stream went silent when the recording stalls).
fn take<T>(received: Result<Option<T>, IpcError>, first_error: &mut Option<String>) -> Option<T> {
    match received {
        Ok(sample) => sample,
        Err(e) => {
            first_error.get_or_insert_with(|| e.to_string());
            None
        }
    }
}

/// Records `expected` cycles into `writer`. The file is finished (valid, with every record
/// received) in every outcome but a dataset error; only the caller decides whether the trial
/// counts as complete.
pub fn record(
    ports: &mut Ports,
    joiner: &mut Joiner,
    mut writer: DatasetWriter<SampleRecord>,
    expected: u64,
    timeouts: Timeouts,
) -> Result<u64, RecordError> {
    let mut written = 0u64;
    let mut last_progress = Instant::now();
    // Kept, not logged at once: a failing receive repeats every poll.
    let mut receive_error: Option<String> = None;
    let mut world_reopens = 0u64;
    let outcome = loop {
        let mut progress = false;
        let mut broken = None;
        while let Some(s) = take(ipc::try_receive(&ports.state), &mut receive_error) {
            progress = true;
            if let Err(e) = joiner.push_state(s) {
                broken = Some(e);
                break;
            }
        }
        if let Some(world) = &ports.world {
            // Drained even when the state stream broke: what both streams hold up to the break
            // is still written.
            'batches: while let Some(batch) = take(ipc::try_receive(world), &mut receive_error) {
                progress = true;
                let Some(samples) = batch.samples() else {
                    broken.get_or_insert(JoinError::BadBatch { len: batch.len });
                    break;
                };
                for w in samples {
                    if let Err(e) = joiner.push_world(*w) {
                        broken.get_or_insert(e);
                        break 'batches;
                    }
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
        if world_reopen_due(
            ports.world.is_some(),
            joiner.states_received(),
            joiner.worlds_received(),
            world_reopens,
        ) {
            world_reopens += 1;
            tracing::warn!(
                "recorder: {} states but no world sample: reopening the world subscriber ({world_reopens} of {WORLD_REOPENS}; {} connection failure(s) counted)",
                joiner.states_received(),
                ipc::connection_failures()
            );
            if let Err(e) = ports.reopen_world() {
                receive_error.get_or_insert_with(|| e.to_string());
            }
            progress = true;
        }
        if written >= expected {
            break Ok(written);
        }
        if termination_requested() {
            break Err(RecordError::Interrupted { written, expected });
        }
        if progress {
            last_progress = Instant::now();
            if ports.recorded_ready.is_some() {
                // Lockstep: what is left comes in a batch; wait for it.
                ports.pause(joiner.states_received() >= expected);
            }
        } else {
            let limit = if joiner.states_received() == 0 && joiner.worlds_received() == 0 {
                timeouts.first
            } else {
                timeouts.between
            };
            let idle = last_progress.elapsed();
            let (states, worlds) = (joiner.states_received(), joiner.worlds_received());
            if idle > limit {
                let idle_s = idle.as_secs_f64();
                let unconnected = receive_error
                    .is_none()
                    .then(|| never_connected(ports.world.is_some(), states, worlds))
                    .flatten();
                break Err(match unconnected {
                    Some(stream) => RecordError::Unconnected {
                        stream,
                        states,
                        worlds,
                        idle_s,
                    },
                    None => RecordError::Stalled {
                        written,
                        states,
                        worlds,
                        idle_s,
                        receive_error: receive_error.clone().or_else(unmade_connections),
                    },
                });
            }
            ports.pause(joiner.states_received() >= expected);
        }
    };
    writer.finish()?;
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;

    fn failure(what: &str) -> IpcError {
        IpcError::Receive {
            service: "bilateral/sim/world",
            source: Box::new(std::io::Error::other(what.to_string())),
        }
    }

    #[test]
    fn a_stall_says_whether_the_transport_failed_or_a_publisher_stopped() {
        let mut first = None;
        assert_eq!(take(Ok(Some(3)), &mut first), Some(3));
        assert_eq!(
            take::<u8>(Err(failure("cannot map the data segment")), &mut first),
            None
        );
        assert_eq!(take::<u8>(Err(failure("a later one")), &mut first), None);
        assert_eq!(take::<u8>(Ok(None), &mut first), None);
        let stalled = |receive_error| RecordError::Stalled {
            written: 0,
            states: 501,
            worlds: 0,
            idle_s: 3.0,
            receive_error,
        };
        let text = stalled(first).to_string();
        assert!(
            text.contains("iceoryx2 failed to deliver")
                && text.contains("bilateral/sim/world")
                && text.contains("cannot map the data segment")
                && !text.contains("a later one"),
            "{text}"
        );
        assert!(stalled(None).to_string().ends_with("a publisher stopped"));
        assert_eq!(never_connected(true, 3001, 0), Some("world"));
        assert_eq!(never_connected(true, 0, 3001), Some("state"));
        assert_eq!(never_connected(true, 3001, 64), None);
        assert_eq!(never_connected(false, 3001, 0), None);
        assert_eq!(never_connected(true, 10, 0), None);
        let unconnected = RecordError::Unconnected {
            stream: "world",
            states: 3001,
            worlds: 0,
            idle_s: 3.0,
        }
        .to_string();
        assert!(
            unconnected.contains("the world subscriber was never connected")
                && unconnected.contains("iceoryx2#129"),
            "{unconnected}"
        );
    }

    #[test]
    fn world_reopens_only_while_nothing_came_and_within_the_publishers_history() {
        let batch = shared::msg::WORLD_BATCH as u64;
        assert!(!world_reopen_due(true, 2 * batch - 1, 0, 0));
        assert!(world_reopen_due(true, 2 * batch, 0, 0));
        assert!(!world_reopen_due(true, 2 * batch, 0, 1));
        assert!(world_reopen_due(true, 4 * batch, 0, 1));
        assert!(!world_reopen_due(true, 100 * batch, 0, WORLD_REOPENS));
        assert!(!world_reopen_due(true, 4 * batch, 1, 0));
        assert!(!world_reopen_due(false, 4 * batch, 0, 0));
        // The last reopen comes while the publisher still keeps every batch sent so far.
        let last = WORLD_REOPENS * WORLD_REOPEN_BATCHES + 1;
        assert!(last < WorldBatch::HISTORY as u64);
    }

    /// The failure seen with fresh per-trial processes (docs/status.md), made on purpose: the
    /// recorder's world subscriber is connected to nothing (it lives under another prefix),
    /// so every state arrives and no world batch. Through real iceoryx2 the recorder must
    /// notice, reopen the subscriber under its own node, receive the batches it missed from the
    /// publisher's history, and write every record with its world.
    #[test]
    fn a_world_subscriber_that_never_connected_is_reopened_and_nothing_is_lost() {
        use shared::msg::WorldSample;
        use shared::task::{Condition, ReferenceLine};
        const CYCLES: u64 = 3001;
        let pid = std::process::id();
        let prefix = format!("bl_reopen_{pid}_");
        let elsewhere = format!("bl_reopen_other_{pid}_");
        let node = ipc::node("recorder", &prefix).unwrap();
        let other = ipc::node("recorder", &elsewhere).unwrap();
        let mut ports = Ports {
            state: BilateralState::subscriber(&node).unwrap(),
            world: Some(WorldBatch::subscriber(&other).unwrap()),
            recorded_ready: None,
            node,
        };
        let (done, recorded) = std::sync::mpsc::channel::<()>();
        let simulator = {
            let prefix = prefix.clone();
            std::thread::spawn(move || {
                let node = ipc::node("test_sim", &prefix).unwrap();
                let state = BilateralState::publisher(&node, ipc::Delivery::Lossless).unwrap();
                let world = WorldBatch::publisher(&node, ipc::Delivery::Lossless).unwrap();
                let mut batch = WorldBatch::default();
                for cycle in 0..CYCLES {
                    // As the simulator and controller do: the world of a cycle goes out
                    // (in its batch) before the state the controller makes of it.
                    batch.push(WorldSample {
                        cycle,
                        paper_normal_force_n: cycle as f64,
                        ..Default::default()
                    });
                    if batch.is_full() || cycle == CYCLES - 1 {
                        ipc::send(&world, batch);
                        batch.clear();
                    }
                    ipc::send(
                        &state,
                        BilateralState {
                            cycle,
                            ..Default::default()
                        },
                    );
                    // A simulator goes on sending while the recorder reopens (64 ms a batch
                    // in realtime); here it waits, 8 batches in, so that a starved test
                    // thread cannot fall further behind than the publisher's history.
                    if cycle == 8 * shared::msg::WORLD_BATCH as u64 - 1 {
                        let t0 = std::time::Instant::now();
                        while ipc::subscriber_count::<WorldBatch>(&node).unwrap() == 0 {
                            assert!(t0.elapsed() < Duration::from_secs(20), "never reopened");
                            std::thread::sleep(Duration::from_millis(1));
                        }
                    }
                }
                // Kept open until the recorder is done: a publisher's history goes with it.
                let _ = recorded.recv_timeout(Duration::from_secs(20));
            })
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("samples.npy");
        let condition = Condition::Drawing {
            inclination_deg: 20.0,
            line: ReferenceLine::B,
        };
        let mut joiner = crate::join::Joiner::new(condition, true);
        let writer = DatasetWriter::<SampleRecord>::create(&path).unwrap();
        let timeouts = Timeouts {
            first: Duration::from_secs(10),
            between: Duration::from_secs(3),
        };
        let written = record(&mut ports, &mut joiner, writer, CYCLES, timeouts);
        let _ = done.send(());
        simulator.join().unwrap();
        let written = written.unwrap();
        assert_eq!(written, CYCLES);
        let records: Vec<SampleRecord> = dataset::read_npy(&path).unwrap();
        assert_eq!(records.len() as u64, CYCLES);
        // Each record carries its own cycle's world, from the history's first batch on.
        assert!(records
            .iter()
            .all(|r| r.f_paper == r.cycle as f64 && r.cycle as f64 * 1e-3 == r.time_s));
        assert_eq!(joiner.worlds_received(), CYCLES);
        drop((ports, other));
        let _ = ipc::remove_run_files(&prefix);
        let _ = ipc::remove_run_files(&elsewhere);
    }
}
