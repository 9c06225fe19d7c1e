//! `bilateral/inference/command` — inference → controller, one per 20 ms model step.

use super::RobotState;
use iceoryx2::prelude::ZeroCopySend;

/// The slave's command values predicted by the model (the place of the master's response in
/// the slave half of the 4ch law), or a report that the model produced nothing usable.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("bilateral::ModelCommand::v1")]
#[repr(C)]
pub struct ModelCommand {
    /// Cycle of the controller state the prediction was made from; the controller applies it
    /// from the next cycle on.
    pub cycle: u64,
    /// Sensor timestamp of that state, ns (start of the 20 ms deadline).
    pub state_timestamp_ns: u64,
    /// When the command was published, ns.
    pub published_ns: u64,
    /// Model step index since the start of the run (0 = first).
    pub step: u64,
    /// Command values: θ (rad), θ̇ (rad/s), τ (N·m).
    pub command: RobotState,
    /// Bit set of `FLAG_*` values.
    pub flags: u32,
    /// Why the step failed (a [`ModelFault`] as u32), 0 when valid.
    pub fault: u32,
}

impl ModelCommand {
    /// The model's output was unusable: `command` holds no values; the controller holds the
    /// slave safely.
    pub const FLAG_INVALID: u32 = 1 << 0;

    /// Whether the command carries usable values.
    pub fn is_valid(&self) -> bool {
        self.flags & Self::FLAG_INVALID == 0
    }
}

/// Why a model step produced no command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ModelFault {
    /// A predicted value or the LSTM state was NaN or infinite.
    NonFinite = 1,
    /// A predicted value left the trained range by more than the allowed margin.
    OutOfRange = 2,
    /// ONNX Runtime failed to run the step.
    Runtime = 3,
}

impl ModelFault {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::NonFinite),
            2 => Some(Self::OutOfRange),
            3 => Some(Self::Runtime),
            _ => None,
        }
    }
}

const _: () = assert!(core::mem::size_of::<ModelCommand>() == 112);
