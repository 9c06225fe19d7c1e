//! `bilateral/sim/world` — simulator → recorder: one [`WorldSample`] per 1 ms cycle, sent
//! [`WORLD_BATCH`] cycles at a time as a [`WorldBatch`]. Ground truth that only a simulator knows
//! (a real driver does not publish this topic; the recorder then leaves the columns NaN).

use iceoryx2::prelude::ZeroCopySend;

/// What happened in the simulated world during one control period.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("bilateral::WorldSample::v1")]
#[repr(C)]
pub struct WorldSample {
    /// Control cycle of the sensor sample published at the end of this period.
    pub cycle: u64,
    /// Simulated time at the end of the period, ns.
    pub timestamp_ns: u64,
    /// Force the simulated operator's hand applies at the master tip, N (world frame).
    pub operator_force_n: [f64; 3],
    /// Force the environment (paper, ruler) applies at the slave tool tip, N (world frame).
    pub environment_force_n: [f64; 3],
    /// Master tool-tip position, m.
    pub master_tip_m: [f64; 3],
    /// Slave tool-tip position, m.
    pub slave_tip_m: [f64; 3],
    /// Where the operator's plan wanted the tip, m.
    pub planned_tip_m: [f64; 3],
    /// Normal force between tool and paper, N (≥ 0).
    pub paper_normal_force_n: f64,
    /// 1 if the tool marked (pen) or erased (eraser) the paper this period.
    pub marking: u32,
    /// Index of the plan segment the operator is in.
    pub plan_segment: u32,
}

const _: () = assert!(core::mem::size_of::<WorldSample>() == 152);

/// Cycles of world samples per [`WorldBatch`]. Only the recorder reads them, and it writes a
/// record once both the controller's state and the world of a cycle are in, so a batch costs
/// nothing but 64 ms of latency in a file; one message per cycle cost the simulator a
/// publish (≈ 0.3 µs) inside every lockstep cycle and the recorder a receive per record.
pub const WORLD_BATCH: usize = 64;

/// Consecutive world samples, oldest first: the simulator sends one when it holds
/// [`WORLD_BATCH`] of them, after the last sample of a run, and when a run ends any other way.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("bilateral::WorldBatch::v1")]
#[repr(C)]
pub struct WorldBatch {
    /// How many of `samples` hold data (1 ..= [`WORLD_BATCH`] in a sent batch).
    pub len: u32,
    /// Zero.
    pub reserved: u32,
    /// The samples, `len` of them used.
    pub samples: [WorldSample; WORLD_BATCH],
}

const _: () = assert!(core::mem::size_of::<WorldBatch>() == 8 + 152 * WORLD_BATCH);

impl Default for WorldBatch {
    fn default() -> Self {
        Self {
            len: 0,
            reserved: 0,
            samples: [WorldSample::default(); WORLD_BATCH],
        }
    }
}

impl WorldBatch {
    /// Appends `sample`; `false` (and nothing appended) when the batch is full.
    #[inline]
    pub fn push(&mut self, sample: WorldSample) -> bool {
        match self.samples.get_mut(self.len as usize) {
            Some(slot) => {
                *slot = sample;
                self.len += 1;
                true
            }
            None => false,
        }
    }

    /// Whether it holds [`WORLD_BATCH`] samples.
    #[inline]
    pub fn is_full(&self) -> bool {
        self.len as usize >= WORLD_BATCH
    }

    /// Whether it holds none.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets its samples (after sending them).
    #[inline]
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// The samples it holds, or `None` when `len` claims more than [`WORLD_BATCH`] (a batch
    /// from a broken or foreign publisher).
    #[inline]
    pub fn samples(&self) -> Option<&[WorldSample]> {
        self.samples.get(..self.len as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_keeps_samples_in_order_until_full_and_refuses_a_bad_length() {
        let mut batch = WorldBatch::default();
        assert!(batch.is_empty() && batch.samples() == Some(&[][..]));
        for cycle in 0..WORLD_BATCH as u64 {
            assert!(batch.push(WorldSample {
                cycle,
                ..WorldSample::default()
            }));
        }
        assert!(batch.is_full());
        assert!(
            !batch.push(WorldSample::default()),
            "a full batch takes no more"
        );
        let cycles: Vec<u64> = batch.samples().unwrap().iter().map(|w| w.cycle).collect();
        assert_eq!(cycles, (0..WORLD_BATCH as u64).collect::<Vec<_>>());
        batch.clear();
        assert!(batch.is_empty());
        batch.len = WORLD_BATCH as u32 + 1;
        assert_eq!(batch.samples(), None);
    }
}
