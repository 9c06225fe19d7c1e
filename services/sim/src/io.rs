//! The simulator's iceoryx2 ports: exactly the hardware contract (sensor out, command in),
//! plus the simulator-only world topic. The only file of this crate that knows the transport.

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::Node;
use shared::clock::ClockMode;
use shared::ipc::{self, Delivery, Ipc, IpcError, Pub, Sub, Topic};
use shared::msg::{ControlEvent, MotorCommand, SensorSample, WorldSample};
use shared::topics;

/// Every port of the hardware side.
pub struct Ports {
    /// Keeps the node alive.
    pub node: Node<Ipc>,
    /// Encoder samples to the controller.
    pub sensor: Pub<SensorSample>,
    /// Ground truth to the recorder.
    pub world: Pub<WorldSample>,
    /// Torques from the controller.
    pub command: Sub<MotorCommand>,
    /// Wakes this process when a command was published (realtime mode).
    pub command_ready: Listener<Ipc>,
    /// Watchdog trips for the supervisor.
    pub events: Pub<ControlEvent>,
}

impl Ports {
    /// Opens every port under `prefix`.
    pub fn open(prefix: &str, clock: ClockMode) -> Result<Self, IpcError> {
        let node = ipc::node("hardware", prefix)?;
        let delivery = match clock {
            ClockMode::Lockstep => Delivery::Lossless,
            ClockMode::Realtime => Delivery::NeverBlock,
        };
        Ok(Self {
            sensor: SensorSample::publisher(&node, Delivery::NeverBlock)?,
            world: WorldSample::publisher(&node, delivery)?,
            command: MotorCommand::subscriber(&node)?,
            command_ready: ipc::listener(&node, topics::COMMAND_READY)?,
            events: ControlEvent::publisher(&node, Delivery::NeverBlock)?,
            node,
        })
    }

    /// The newest command waiting, if any.
    #[inline]
    pub fn newest_command(&self) -> Option<MotorCommand> {
        let mut newest = None;
        while let Some(c) = ipc::receive(&self.command) {
            newest = Some(c);
        }
        newest
    }
}
