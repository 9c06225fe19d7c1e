//! The controller's iceoryx2 ports — the only file of this crate that knows the transport.

use iceoryx2::prelude::Node;
use shared::clock::ClockMode;
use shared::ipc::{
    self, Delivery, HandoffReader, HandoffWriter, Ipc, IpcError, Notify, Pub, Sub, Topic,
};
use shared::msg::{BilateralState, ControlEvent, ModelCommand, MotorCommand, SensorSample};
use shared::topics;

/// Every port the controller uses, created before the loop starts.
pub struct Ports {
    /// Keeps the node (and so the ports) alive.
    pub node: Node<Ipc>,
    /// Encoder samples from the hardware.
    pub sensor: Sub<SensorSample>,
    /// Torques to the hardware.
    pub command: Pub<MotorCommand>,
    /// Lockstep: the sample and the command pass through these instead
    /// ([`ipc::handoff`](shared::ipc::handoff): the two sides alternate strictly).
    pub handoff: Option<(HandoffReader<SensorSample>, HandoffWriter<MotorCommand>)>,
    /// Wakes an event-waiting hardware process after each command.
    pub command_ready: Notify,
    /// Full state for the recorder and the inference process.
    pub state: Pub<BilateralState>,
    /// Lockstep: wakes the recorder every [`topics::RECORDED_NOTIFY_CYCLES`] states and after
    /// the last (realtime recorders drain on their own clock: `None`).
    pub recorded_ready: Option<Notify>,
    /// Faults and deadline misses for the supervisor.
    pub events: Pub<ControlEvent>,
    /// Model commands from the inference process (autonomous mode only).
    pub model_command: Option<Sub<ModelCommand>>,
    /// What iceoryx2 refused on these ports (sends, notifications), for the end-of-run log.
    pub refused: ipc::Refusals,
}

impl Ports {
    /// Opens every port under `prefix`. In lockstep the state publisher waits for a slow
    /// recorder (nothing is lost); in realtime it never waits (the recorder sees a gap).
    pub fn open(prefix: &str, clock: ClockMode, autonomous: bool) -> Result<Self, IpcError> {
        let node = ipc::node("controller", prefix)?;
        let delivery = match clock {
            ClockMode::Lockstep => Delivery::Lossless,
            ClockMode::Realtime => Delivery::NeverBlock,
        };
        Ok(Self {
            handoff: match clock {
                ClockMode::Lockstep => {
                    Some((HandoffReader::open(&node)?, HandoffWriter::open(&node)?))
                }
                ClockMode::Realtime => None,
            },
            sensor: SensorSample::subscriber(&node)?,
            command: MotorCommand::publisher(&node, Delivery::NeverBlock)?,
            command_ready: ipc::notifier(&node, topics::COMMAND_READY)?,
            state: BilateralState::publisher(&node, delivery)?,
            recorded_ready: match clock {
                ClockMode::Lockstep => Some(ipc::notifier(&node, topics::RECORDED_READY)?),
                ClockMode::Realtime => None,
            },
            events: ControlEvent::publisher(&node, Delivery::NeverBlock)?,
            model_command: if autonomous {
                Some(ModelCommand::subscriber(&node)?)
            } else {
                None
            },
            refused: ipc::Refusals::default(),
            node,
        })
    }

    /// The newest sensor sample waiting, if any (older ones are dropped: the cycle counter
    /// tells the controller how many it skipped).
    #[inline]
    pub fn newest_sensor(&self) -> Option<SensorSample> {
        ipc::newest(&self.sensor)
    }

    /// The newest model command waiting, if any (autonomous mode).
    #[inline]
    pub fn newest_model_command(&self) -> Option<ModelCommand> {
        ipc::newest(self.model_command.as_ref()?)
    }

    /// The next sensor sample in order, if any (lockstep: the one written since the last
    /// taken).
    #[inline]
    pub fn next_sensor(&self) -> Option<SensorSample> {
        match &self.handoff {
            Some((sensor, _)) => sensor.take(),
            None => ipc::receive(&self.sensor),
        }
    }

    /// Passes `command` to the hardware: the lockstep handoff, else the command topic (a
    /// refusal is counted).
    #[inline]
    pub fn send_command(&self, command: MotorCommand) {
        match &self.handoff {
            Some((_, handoff)) => handoff.write(command),
            None => {
                self.refused.send(&self.command, command);
            }
        }
    }
}
