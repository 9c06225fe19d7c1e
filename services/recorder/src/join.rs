//! Joins the controller's state stream with the simulator's world stream by cycle, checking
//! that each stream is gap-free and in order. Pure: no I/O, testable with hand-made streams.

use dataset::SampleRecord;
use shared::msg::{BilateralState, WorldSample};
use shared::task::Condition;
use std::collections::VecDeque;

/// A stream broke its continuity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum JoinError {
    /// Samples are missing between two received ones.
    #[error("{stream} stream has a gap: expected cycle {expected}, got {got} ({} samples lost)", got - expected)]
    Gap {
        /// "state" or "world".
        stream: &'static str,
        /// The cycle that should have come.
        expected: u64,
        /// The cycle that came.
        got: u64,
    },
    /// A sample came from the past.
    #[error("{stream} stream went backwards: expected cycle {expected}, got {got}")]
    OutOfOrder {
        /// "state" or "world".
        stream: &'static str,
        /// The cycle that should have come.
        expected: u64,
        /// The cycle that came.
        got: u64,
    },
    /// A world batch claims more samples than a batch holds.
    #[error(
        "world batch claims {len} samples (a batch holds at most {})",
        shared::msg::WORLD_BATCH
    )]
    BadBatch {
        /// The length it claims.
        len: u32,
    },
}

/// The join of state and (optionally) world samples into dataset records.
#[derive(Debug)]
pub struct Joiner {
    condition: Condition,
    with_world: bool,
    next_state: u64,
    next_world: u64,
    states: VecDeque<BilateralState>,
    worlds: VecDeque<WorldSample>,
}

fn check(stream: &'static str, expected: u64, got: u64) -> Result<(), JoinError> {
    match got.cmp(&expected) {
        std::cmp::Ordering::Equal => Ok(()),
        std::cmp::Ordering::Greater => Err(JoinError::Gap {
            stream,
            expected,
            got,
        }),
        std::cmp::Ordering::Less => Err(JoinError::OutOfOrder {
            stream,
            expected,
            got,
        }),
    }
}

impl Joiner {
    /// A join starting at cycle 0. Without `with_world` (a real driver), the simulator-only
    /// columns are NaN.
    pub fn new(condition: Condition, with_world: bool) -> Self {
        Self {
            condition,
            with_world,
            next_state: 0,
            next_world: 0,
            states: VecDeque::with_capacity(1024),
            worlds: VecDeque::with_capacity(1024),
        }
    }

    /// Accepts the next state sample.
    pub fn push_state(&mut self, s: BilateralState) -> Result<(), JoinError> {
        check("state", self.next_state, s.cycle)?;
        self.next_state += 1;
        self.states.push_back(s);
        Ok(())
    }

    /// Accepts the next world sample.
    pub fn push_world(&mut self, w: WorldSample) -> Result<(), JoinError> {
        check("world", self.next_world, w.cycle)?;
        self.next_world += 1;
        self.worlds.push_back(w);
        Ok(())
    }

    /// The next complete record, if both of its halves have arrived.
    pub fn pop(&mut self) -> Option<SampleRecord> {
        if self.states.is_empty() || (self.with_world && self.worlds.is_empty()) {
            return None;
        }
        let s = self.states.pop_front()?;
        let w = if self.with_world {
            self.worlds.pop_front()
        } else {
            None
        };
        Some(self.record(&s, w.as_ref()))
    }

    /// Cycles of state received so far.
    pub fn states_received(&self) -> u64 {
        self.next_state
    }

    /// Cycles of world received so far.
    pub fn worlds_received(&self) -> u64 {
        self.next_world
    }

    fn record(&self, s: &BilateralState, w: Option<&WorldSample>) -> SampleRecord {
        SampleRecord::new(s.cycle as f64 * 1e-3, s, w, &self.condition)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cond() -> Condition {
        Condition::Drawing {
            inclination_deg: 20.0,
            line: shared::task::ReferenceLine::B,
        }
    }

    fn state(cycle: u64) -> BilateralState {
        BilateralState {
            cycle,
            ..Default::default()
        }
    }

    fn world(cycle: u64) -> WorldSample {
        WorldSample {
            cycle,
            paper_normal_force_n: cycle as f64,
            ..Default::default()
        }
    }

    #[test]
    fn joins_by_cycle_whichever_stream_is_ahead() {
        let mut j = Joiner::new(cond(), true);
        for k in 0..5 {
            j.push_state(state(k)).unwrap();
        }
        assert!(j.pop().is_none(), "no world yet");
        for k in 0..5 {
            j.push_world(world(k)).unwrap();
        }
        for k in 0..5 {
            let r = j.pop().unwrap();
            assert_eq!(r.cycle, k);
            assert_eq!(r.f_paper, k as f64);
            assert_eq!(r.inclination_deg, 20.0);
        }
        assert!(j.pop().is_none());
    }

    #[test]
    fn a_gap_is_an_error_naming_the_lost_samples() {
        let mut j = Joiner::new(cond(), true);
        j.push_state(state(0)).unwrap();
        let e = j.push_state(state(3)).unwrap_err();
        assert_eq!(
            e,
            JoinError::Gap {
                stream: "state",
                expected: 1,
                got: 3
            }
        );
        assert!(e.to_string().contains("2 samples lost"));
        let e = j.push_world(world(1)).unwrap_err();
        assert!(matches!(
            e,
            JoinError::Gap {
                stream: "world",
                ..
            }
        ));
    }

    #[test]
    fn a_repeated_cycle_is_out_of_order() {
        let mut j = Joiner::new(cond(), false);
        j.push_state(state(0)).unwrap();
        j.push_state(state(1)).unwrap();
        assert!(matches!(
            j.push_state(state(1)),
            Err(JoinError::OutOfOrder { .. })
        ));
    }

    #[test]
    fn without_a_simulator_the_world_columns_are_nan() {
        let mut j = Joiner::new(cond(), false);
        j.push_state(state(0)).unwrap();
        let r = j.pop().unwrap();
        assert!(r.f_op_x.is_nan() && r.tip_s_z.is_nan());
    }
}
