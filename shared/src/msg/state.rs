//! `bilateral/controller/state` — controller → recorder and inference, one per 1 ms cycle.

use crate::control::Response;
use iceoryx2::prelude::ZeroCopySend;

/// Response values of one robot: the 9 values the paper records per robot.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("bilateral::RobotState::v1")]
#[repr(C)]
pub struct RobotState {
    /// θres, rad.
    pub theta_rad: [f64; 3],
    /// θ̇res from pseudo-differentiation, rad/s.
    pub dtheta_rad_s: [f64; 3],
    /// τres from the RFOB, N·m.
    pub tau_nm: [f64; 3],
}

impl From<Response> for RobotState {
    fn from(r: Response) -> Self {
        Self {
            theta_rad: r.theta_rad,
            dtheta_rad_s: r.dtheta_rad_s,
            tau_nm: r.tau_nm,
        }
    }
}

impl From<RobotState> for Response {
    fn from(r: RobotState) -> Self {
        Self {
            theta_rad: r.theta_rad,
            dtheta_rad_s: r.dtheta_rad_s,
            tau_nm: r.tau_nm,
        }
    }
}

/// The full bilateral state of one control cycle (18 response values plus motor torques).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("bilateral::BilateralState::v1")]
#[repr(C)]
pub struct BilateralState {
    /// Control cycle.
    pub cycle: u64,
    /// Timestamp of the sensor sample of this cycle, ns.
    pub sensor_timestamp_ns: u64,
    /// Slave response values.
    pub slave: RobotState,
    /// Master response values.
    pub master: RobotState,
    /// Slave motor torque sent this cycle, N·m.
    pub slave_motor_torque_nm: [f64; 3],
    /// Master motor torque sent this cycle, N·m.
    pub master_motor_torque_nm: [f64; 3],
    /// [`ControlMode`](crate::msg::ControlMode) as u32.
    pub mode: u32,
    /// Bit set of [`FaultFlags`](crate::msg::FaultFlags) raised this cycle.
    pub faults: u32,
}

const _: () = assert!(core::mem::size_of::<BilateralState>() == 216);
