//! Why a simulator could not be built.

use shared::kinematics::IkError;

/// Errors of [`Simulator::new`](crate::Simulator::new). `step` has none: it contains faults and
/// reports them in [`StepReport`](crate::StepReport).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A knob of [`SimConfig`](crate::SimConfig) is outside its range.
    #[error("invalid simulator config: {what} {why}")]
    InvalidConfig {
        /// Which knob.
        what: &'static str,
        /// What it must be.
        why: &'static str,
    },
    /// The plan's first point has no joint solution.
    #[error("the operator's start point is unreachable: {0}")]
    UnreachableStart(#[from] IkError),
}
