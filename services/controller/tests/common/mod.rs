//! A model-matched test plant: exactly the paper's joint model (Table I), integrated with
//! 0.1 ms sub-steps, with an external torque input. It isolates the control law from the
//! simulator's deliberate mismatch, friction and quantisation, so the bounds the tests assert
//! follow from the gains alone.

#![allow(dead_code, clippy::needless_range_loop)]

use shared::msg::{MotorCommand, SensorSample};
use shared::params::{JointVec, PlantParams};

pub struct ModelPlant {
    pub p: PlantParams,
    pub theta: JointVec,
    pub dtheta: JointVec,
}

impl ModelPlant {
    pub fn new(theta: JointVec) -> Self {
        Self {
            p: PlantParams::TABLE_I,
            theta,
            dtheta: [0.0; 3],
        }
    }

    /// One 1 ms period with motor torque `tau` and external torque `ext`.
    pub fn step(&mut self, tau: &JointVec, ext: &JointVec) {
        let h = 1e-4;
        for _ in 0..10 {
            let load = self.p.modelled_load(&self.theta, &self.dtheta);
            for j in 0..3 {
                let acc = (tau[j] - load[j] + ext[j]) / self.p.inertia_kgm2[j];
                self.dtheta[j] += h * acc;
                self.theta[j] += h * self.dtheta[j];
            }
        }
    }
}

pub struct Pair {
    pub master: ModelPlant,
    pub slave: ModelPlant,
    pub cycle: u64,
}

impl Pair {
    pub fn new(theta: JointVec) -> Self {
        Self {
            master: ModelPlant::new(theta),
            slave: ModelPlant::new(theta),
            cycle: 0,
        }
    }

    pub fn sample(&self) -> SensorSample {
        SensorSample {
            cycle: self.cycle,
            timestamp_ns: self.cycle * 1_000_000,
            master_theta_rad: self.master.theta,
            slave_theta_rad: self.slave.theta,
            ..Default::default()
        }
    }

    pub fn step(&mut self, cmd: &MotorCommand, master_ext: &JointVec, slave_ext: &JointVec) {
        self.master.step(&cmd.master_torque_nm, master_ext);
        self.slave.step(&cmd.slave_torque_nm, slave_ext);
        self.cycle += 1;
    }
}
