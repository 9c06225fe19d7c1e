//! The inference process's iceoryx2 ports — the only file of this crate that knows the
//! transport.

use iceoryx2::prelude::Node;
use shared::clock::ClockMode;
use shared::ipc::{self, Delivery, Ipc, IpcError, Pub, Sub, Topic};
use shared::msg::{BilateralState, ControlEvent, ModelCommand};

/// Every port the inference process uses, created before the loop starts.
pub struct Ports {
    /// Keeps the node (and so the ports) alive.
    pub node: Node<Ipc>,
    /// The controller's full state, every 1 ms.
    pub state: Sub<BilateralState>,
    /// Model commands to the controller, every 20 ms.
    pub command: Pub<ModelCommand>,
    /// Faults and deadline misses for the supervisor.
    pub events: Pub<ControlEvent>,
    /// What iceoryx2 refused on these ports, logged when the loop ends.
    pub refused: ipc::Refusals,
}

impl Ports {
    /// Opens every port under `prefix`.
    pub fn open(prefix: &str, clock: ClockMode) -> Result<Self, IpcError> {
        let node = ipc::node("inference", prefix)?;
        let delivery = match clock {
            ClockMode::Lockstep => Delivery::Lossless,
            ClockMode::Realtime => Delivery::NeverBlock,
        };
        Ok(Self {
            state: BilateralState::subscriber(&node)?,
            command: ModelCommand::publisher(&node, delivery)?,
            events: ControlEvent::publisher(&node, Delivery::NeverBlock)?,
            refused: ipc::Refusals::default(),
            node,
        })
    }

    /// The next state in order, if any.
    #[inline]
    pub fn next_state(&self) -> Option<BilateralState> {
        ipc::receive(&self.state)
    }

    /// The newest state waiting, if any (older ones are dropped).
    #[inline]
    pub fn newest_state(&self) -> Option<BilateralState> {
        ipc::newest(&self.state)
    }
}
