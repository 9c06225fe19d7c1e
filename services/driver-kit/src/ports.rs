//! The hardware side's iceoryx2 ports — the only file of the kit that knows the transport.

use iceoryx2::prelude::Node;
use shared::ipc::{self, Delivery, Ipc, IpcError, Pub, Sub, Topic, Wake};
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
    /// Wakes this process when a command was published (realtime).
    pub command_ready: Wake,
    /// Watchdog trips for the supervisor.
    pub events: Pub<ControlEvent>,
    /// What iceoryx2 refused on these ports, for the run's summary.
    pub refused: ipc::Refusals,
}

impl Ports {
    /// Opens every port under `prefix` (node name "hardware").
    pub fn open(prefix: &str) -> Result<Self, IpcError> {
        let node = ipc::node("hardware", prefix)?;
        let command_ready = Wake::open(&node, topics::COMMAND_READY)?;
        Ok(Self {
            sensor: SensorSample::publisher(&node, Delivery::NeverBlock)?,
            command: MotorCommand::subscriber(&node)?,
            command_ready,
            events: ControlEvent::publisher(&node, Delivery::NeverBlock)?,
            refused: ipc::Refusals::default(),
            node,
        })
    }

    /// The newest command waiting, if any (older ones are dropped).
    #[inline]
    pub fn newest_command(&self) -> Option<MotorCommand> {
        ipc::newest(&self.command)
    }

    /// The next command in order, if any.
    #[inline]
    pub fn next_command(&self) -> Option<MotorCommand> {
        ipc::receive(&self.command)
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
