//! The recorder process: joins the controller's state and the simulator's world streams by
//! cycle and writes every 1 ms sample to `samples.npy`, failing loudly on any gap.
//!
//! - [`join`]: the pure join with continuity checks.
//! - [`record`]: the drain-and-write loop over iceoryx2.

pub mod join;
pub mod record;
