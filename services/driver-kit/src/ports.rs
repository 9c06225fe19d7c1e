//! The hardware side's iceoryx2 ports — the only file of the kit that knows the transport.

use iceoryx2::prelude::Node;
use shared::clock::ClockMode;
use shared::ipc::{
    self, Delivery, HandoffReader, HandoffWriter, Ipc, IpcError, Pub, Sub, Topic, Wake,
};
use shared::msg::{ControlEvent, EventKind, MotorCommand, ProcessKind, SensorSample};
use shared::topics;
use std::time::Duration;

/// Every port of the hardware contract, created before the loop starts.
pub struct Ports {
    /// Keeps the node (and so the ports) alive; devices open their extra ports on it.
    pub node: Node<Ipc>,
    /// Encoder samples to the controller (never blocks: newest wins).
    pub sensor: Pub<SensorSample>,
    /// Torques from the controller.
    pub command: Sub<MotorCommand>,
    /// Lockstep: the sample and the command pass through these instead
    /// ([`ipc::handoff`](shared::ipc::handoff): the two sides alternate strictly).
    pub handoff: Option<(HandoffWriter<SensorSample>, HandoffReader<MotorCommand>)>,
    /// Wakes this process when a command was published (realtime).
    pub command_ready: Wake,
    /// Watchdog trips for the supervisor.
    pub events: Pub<ControlEvent>,
    /// What iceoryx2 refused on these ports, for the run's summary.
    pub refused: ipc::Refusals,
}

impl Ports {
    /// Opens every port under `prefix` (node name "hardware") for a controller on `clock`.
    pub fn open(prefix: &str, clock: ClockMode) -> Result<Self, IpcError> {
        let node = ipc::node("hardware", prefix)?;
        let command_ready = Wake::open(&node, topics::COMMAND_READY)?;
        Ok(Self {
            handoff: match clock {
                ClockMode::Lockstep => {
                    Some((HandoffWriter::open(&node)?, HandoffReader::open(&node)?))
                }
                ClockMode::Realtime => None,
            },
            sensor: SensorSample::publisher(&node, Delivery::NeverBlock)?,
            command: MotorCommand::subscriber(&node)?,
            command_ready,
            events: ControlEvent::publisher(&node, Delivery::NeverBlock)?,
            refused: ipc::Refusals::default(),
            node,
        })
    }

    /// Passes `sample` to the controller: the lockstep handoff, else the sensor topic (a
    /// refusal is counted).
    #[inline]
    pub fn send_sensor(&self, sample: SensorSample) {
        match &self.handoff {
            Some((sensor, _)) => sensor.write(sample),
            None => {
                self.refused.send(&self.sensor, sample);
            }
        }
    }

    /// The newest command waiting, if any (older ones are dropped).
    #[inline]
    pub fn newest_command(&self) -> Option<MotorCommand> {
        ipc::newest(&self.command)
    }

    /// The next command in order, if any (lockstep: the one written since the last taken).
    #[inline]
    pub fn next_command(&self) -> Option<MotorCommand> {
        match &self.handoff {
            Some((_, command)) => command.take(),
            None => ipc::receive(&self.command),
        }
    }

    /// Sleeps until a command is published or `timeout` passes (to the µs, see
    /// [`Wake`]), then drains the event.
    #[inline]
    pub fn wait_command_ready(&self, timeout: Duration) {
        self.command_ready.wait(timeout);
    }

    /// Reports a hardware event (`Fault` with its bits).
    #[inline]
    pub fn event(&self, kind: EventKind, cycle: u64, code: u32) {
        let e = ControlEvent::now(kind, ProcessKind::Hardware, cycle, code, 0.0);
        self.refused.send(&self.events, e);
    }
}
