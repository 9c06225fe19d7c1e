//! `bilateral/sim/world` — simulator → recorder, one per 1 ms cycle. Ground truth that only a
//! simulator knows (a real driver does not publish this topic; the recorder then leaves the
//! columns NaN).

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
