//! The lockstep handoff between the hardware and the controller: one iceoryx2 blackboard entry
//! per direction instead of a publish-subscribe topic.
//!
//! In lockstep the two processes strictly alternate (a sample, then its command, then the next
//! sample), so at most one message per direction is ever in flight and a latest-value slot
//! loses nothing. A blackboard entry is a value in shared memory behind one generation
//! counter: writing it is a copy and an atomic increment, and a poll that finds nothing new is
//! one atomic load. A publish-subscribe send loans a chunk, hands its offset to every
//! subscriber's queue and reclaims returned chunks; measured between two processes on the
//! 2-vCPU VM, the busy-poll round trip was 1.5 µs against 0.7 µs for the blackboard
//! (`bilateral-bench --only ipc`, p50), paid 3 000 times a 3 s trial. Realtime keeps publish-subscribe: there several
//! readers may listen and a late sample must be overwritten, not awaited.
//!
//! Every written value carries the writer's identity and a sequence number; a reader takes a
//! value only if that stamp differs from the last one it took (or found when it opened). So a
//! reader never takes a value twice, never takes what was left from before it opened (as a
//! subscriber without history never sees what was sent before it), and a restarted writer's
//! first value is new even though its sequence starts again.

use super::{cause, Ipc, IpcError, Topic};
use crate::msg::{MotorCommand, SensorSample};
use crate::topics;
use iceoryx2::port::reader::{BlackboardValue, EntryHandle, Reader};
use iceoryx2::port::writer::{EntryHandleMut, Writer};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::blackboard::{BlackboardCreateError, BlackboardOpenError};
use iceoryx2::service::port_factory::blackboard::PortFactory;

/// The one key of every handoff blackboard.
const KEY: u64 = 0;
/// Processes that may hold a handoff service: the writer and the reader, a restarted one of
/// each before the dead one is cleaned up, and a probe.
const MAX_NODES: usize = 6;
/// Readers of a handoff (the partner, a restarted partner, a probe).
const MAX_READERS: usize = 4;
/// Pause hints after a look that found nothing new, so that the writer's store does not fight
/// a reader re-reading the entry's cache line every few nanoseconds (measured in a drawing set:
/// the sample's write took 0.38 µs a cycle with one, 0.10 µs with 8).
const PAUSES: usize = 8;
/// How often open-or-create retries when another process creates the service meanwhile.
const OPEN_RETRIES: usize = 20;

/// A value with who wrote it and when in that writer's sequence.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
pub struct Stamped<T: ZeroCopySend> {
    /// The writer's identity (process id and start time): differs after a restart.
    pub writer: u64,
    /// This writer's count of values, 1 for its first; 0 marks the initial, never-written
    /// value.
    pub seq: u64,
    /// The message.
    pub value: T,
}

type Factory = PortFactory<Ipc, u64>;

/// A message passed between two processes in strict alternation in lockstep (the hardware's
/// sample and command), with the name of its handoff service.
pub trait Handoff: Topic + Default {
    /// The blackboard service (`shared::topics`).
    const HANDOFF: &'static str;
}

impl Handoff for SensorSample {
    const HANDOFF: &'static str = topics::SENSOR_HANDOFF;
}

impl Handoff for MotorCommand {
    const HANDOFF: &'static str = topics::COMMAND_HANDOFF;
}

/// The handoff service of `T`.
fn service_name<T: Handoff>() -> &'static str {
    T::HANDOFF
}

/// Opens the handoff blackboard of `T`, creating it if no process has yet.
fn open_or_create<T: Handoff>(node: &Node<Ipc>) -> Result<Factory, IpcError> {
    let service = service_name::<T>();
    let err = |source| IpcError::Service { service, source };
    let name = ServiceName::new(service).map_err(|e| err(cause(e)))?;
    let mut last = None;
    for _ in 0..OPEN_RETRIES {
        match node
            .service_builder(&name)
            .blackboard_opener::<u64>()
            .max_readers(MAX_READERS)
            .max_nodes(MAX_NODES)
            .open()
        {
            Ok(f) => return Ok(f),
            Err(BlackboardOpenError::DoesNotExist) => {}
            Err(e) => return Err(err(cause(e))),
        }
        match node
            .service_builder(&name)
            .blackboard_creator::<u64>()
            .max_readers(MAX_READERS)
            .max_nodes(MAX_NODES)
            .add::<Stamped<T>>(KEY, Stamped::default())
            .create()
        {
            Ok(f) => return Ok(f),
            // Created by the partner between the two calls: open it.
            Err(
                e @ (BlackboardCreateError::AlreadyExists
                | BlackboardCreateError::IsBeingCreatedByAnotherInstance),
            ) => last = Some(e),
            Err(e) => return Err(err(cause(e))),
        }
        std::thread::yield_now();
    }
    Err(err(cause(last.expect(
        "the loop ran, and only a concurrent creation retries",
    ))))
}

fn writer_identity() -> u64 {
    let pid = u64::from(std::process::id());
    (pid << 40) ^ crate::time::monotonic_ns()
}

/// The writing end of a handoff.
pub struct HandoffWriter<T: Handoff> {
    entry: EntryHandleMut<Ipc, u64, Stamped<T>>,
    identity: u64,
    seq: std::cell::Cell<u64>,
    _writer: Writer<Ipc, u64>,
    _service: Factory,
}

impl<T: Handoff> HandoffWriter<T> {
    /// The writer of `T`'s handoff (one per service: a second fails until the first is gone).
    pub fn open(node: &Node<Ipc>) -> Result<Self, IpcError> {
        let service = open_or_create::<T>(node)?;
        let port = |source| IpcError::Port {
            port: "blackboard writer",
            service: service_name::<T>(),
            source,
        };
        let writer = service
            .writer_builder()
            .create()
            .map_err(|e| port(cause(e)))?;
        let entry = writer
            .entry::<Stamped<T>>(&KEY)
            .map_err(|e| port(cause(e)))?;
        Ok(Self {
            entry,
            identity: writer_identity(),
            seq: std::cell::Cell::new(0),
            _writer: writer,
            _service: service,
        })
    }

    /// Makes `value` the handoff's value: a copy and an atomic store, no allocation, never
    /// blocks.
    #[inline]
    pub fn write(&self, value: T) {
        let seq = self.seq.get() + 1;
        self.seq.set(seq);
        self.entry.update_with_copy(Stamped {
            writer: self.identity,
            seq,
            value,
        });
    }
}

/// The reading end of a handoff.
pub struct HandoffReader<T: Handoff> {
    entry: EntryHandle<Ipc, u64, Stamped<T>>,
    /// The entry as last looked at (its generation skips the copy while unchanged).
    seen: std::cell::Cell<Option<BlackboardValue<Stamped<T>>>>,
    /// The stamp of the value last taken (or found at opening).
    taken: std::cell::Cell<(u64, u64)>,
    _reader: Reader<Ipc, u64>,
    _service: Factory,
}

impl<T: Handoff> HandoffReader<T> {
    /// A reader of `T`'s handoff; whatever the handoff holds now counts as taken.
    pub fn open(node: &Node<Ipc>) -> Result<Self, IpcError> {
        let service = open_or_create::<T>(node)?;
        let port = |source| IpcError::Port {
            port: "blackboard reader",
            service: service_name::<T>(),
            source,
        };
        let reader = service
            .reader_builder()
            .create()
            .map_err(|e| port(cause(e)))?;
        let entry = reader
            .entry::<Stamped<T>>(&KEY)
            .map_err(|e| port(cause(e)))?;
        let now = entry.get();
        let at_open: Stamped<T> = *now;
        let reader = Self {
            taken: std::cell::Cell::new((at_open.writer, at_open.seq)),
            seen: std::cell::Cell::new(Some(now)),
            entry,
            _reader: reader,
            _service: service,
        };
        Ok(reader)
    }

    /// The value written since the last one taken, if any; no allocation, never blocks.
    #[inline]
    pub fn take(&self) -> Option<T> {
        let seen = self.seen.take();
        if let Some(s) = &seen {
            if self.entry.is_up_to_date(s) {
                self.seen.set(seen);
                for _ in 0..PAUSES {
                    std::hint::spin_loop();
                }
                return None;
            }
        }
        let now = self.entry.get();
        let v: Stamped<T> = *now;
        self.seen.set(Some(now));
        let stamp = (v.writer, v.seq);
        if stamp == self.taken.get() {
            return None;
        }
        self.taken.set(stamp);
        Some(v.value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(cycle: u64) -> SensorSample {
        SensorSample {
            cycle,
            ..SensorSample::default()
        }
    }

    fn prefix(test: &str) -> String {
        format!("bl_handoff_{test}_{}_", std::process::id())
    }

    #[test]
    fn a_value_is_taken_once_and_nothing_from_before_the_reader_opened() {
        let prefix = prefix("once");
        let hw = crate::ipc::node("hardware", &prefix).unwrap();
        let ctrl = crate::ipc::node("controller", &prefix).unwrap();
        let writer = HandoffWriter::<SensorSample>::open(&hw).unwrap();
        writer.write(sample(7));
        // Opened after the write: 7 is what it found, not news (as a subscriber without
        // history never sees what was sent before it).
        let reader = HandoffReader::<SensorSample>::open(&ctrl).unwrap();
        assert_eq!(reader.take(), None);
        for cycle in 0..100 {
            writer.write(sample(cycle));
            assert_eq!(reader.take().map(|s| s.cycle), Some(cycle));
            assert_eq!(reader.take(), None, "cycle {cycle} taken twice");
        }
        // The same value written again is a new message (the stamp, not the content, counts).
        writer.write(sample(99));
        assert_eq!(reader.take().map(|s| s.cycle), Some(99));
        drop((writer, reader, hw, ctrl));
        let _ = crate::ipc::remove_run_files(&prefix);
    }

    #[test]
    fn one_writer_at_a_time_and_a_restarted_writer_is_heard() {
        let prefix = prefix("restart");
        let ctrl = crate::ipc::node("controller", &prefix).unwrap();
        let hw = crate::ipc::node("hardware", &prefix).unwrap();
        // The reader creates the service here, the writer opens it: either order works.
        let reader = HandoffReader::<MotorCommand>::open(&hw).unwrap();
        let first = HandoffWriter::<MotorCommand>::open(&ctrl).unwrap();
        assert!(
            HandoffWriter::<MotorCommand>::open(&ctrl).is_err(),
            "a second writer of the same handoff"
        );
        first.write(MotorCommand {
            cycle: 1,
            ..MotorCommand::default()
        });
        assert_eq!(reader.take().map(|c| c.cycle), Some(1));
        drop(first);
        // A new writer's sequence starts again at 1, as the last one taken: its identity
        // tells them apart.
        let second = HandoffWriter::<MotorCommand>::open(&ctrl).unwrap();
        second.write(MotorCommand {
            cycle: 1,
            ..MotorCommand::default()
        });
        assert_eq!(reader.take().map(|c| c.cycle), Some(1));
        assert_eq!(reader.take(), None);
        drop((second, reader, hw, ctrl));
        let _ = crate::ipc::remove_run_files(&prefix);
    }
}
