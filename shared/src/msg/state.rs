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

impl RobotState {
    /// Every value NaN: "no such values" (a model prediction before the first, in
    /// teleoperation).
    pub const NAN: Self = Self {
        theta_rad: [f64::NAN; 3],
        dtheta_rad_s: [f64::NAN; 3],
        tau_nm: [f64::NAN; 3],
    };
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

/// The full bilateral state of one control cycle: the 18 response values, the slave's command
/// (what its half of the 4ch law tracked), the newest model prediction, and the motor torques.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("bilateral::BilateralState::v2")]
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
    /// The slave's command this cycle, the place of the master's response in the slave half of
    /// the 4ch law: the master's response in teleoperation, the model's command (held or
    /// ramped between predictions) in autonomous operation, the held pose at rest in safe stop.
    pub slave_command: RobotState,
    /// The newest model prediction taken (autonomous operation; NaN before the first one and in
    /// teleoperation). With `--interpolate` the command ramps towards it.
    pub model_prediction: RobotState,
    /// Model predictions taken so far (0 before the first one and in teleoperation): a change
    /// marks the cycle a new 20 ms prediction was applied from.
    pub model_steps: u64,
    /// Slave motor torque sent this cycle, N·m.
    pub slave_motor_torque_nm: [f64; 3],
    /// Master motor torque sent this cycle, N·m.
    pub master_motor_torque_nm: [f64; 3],
    /// [`ControlMode`](crate::msg::ControlMode) as u32.
    pub mode: u32,
    /// Bit set of [`FaultFlags`](crate::msg::FaultFlags) raised this cycle.
    pub faults: u32,
}

const _: () = assert!(core::mem::size_of::<BilateralState>() == 368);
