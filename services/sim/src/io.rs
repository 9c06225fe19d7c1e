//! The simulator as a [`driver_kit::Device`]: the kit owns the hardware contract (ports,
//! cycles, timestamps, watchdog, limits, start-up and shut-down); this adds the simulated
//! arms behind it and the simulator-only world topic. The only file of this crate that knows
//! the transport.

use crate::Simulator;
use driver_kit::{Applied, Device, DeviceError, Encoders, Torques};
use iceoryx2::prelude::Node;
use shared::clock::ClockMode;
use shared::ipc::{self, Delivery, Ipc, IpcError, Pub, Topic};
use shared::msg::{MotorCommand, SensorSample, WorldBatch};

/// The simulated arms as a device, publishing the world's ground truth after each sample
/// ([`WORLD_BATCH`](shared::msg::WORLD_BATCH) cycles at a time).
pub struct SimDevice {
    /// The simulated world.
    pub sim: Simulator,
    world: Option<Pub<WorldBatch>>,
    /// The world samples not sent yet (boxed: 9.7 kB, filled in place every cycle).
    pending: Box<WorldBatch>,
    /// World batches iceoryx2 refused (a lost ground-truth batch leaves a gap the recorder
    /// reports; this says where it came from).
    world_refused: ipc::Refusals,
    /// World batches sent that reached no subscriber (lost if a recorder was listening).
    world_unheard: u64,
}

impl SimDevice {
    /// `sim` at its first instant; the world publisher is opened by the kit's start-up.
    pub fn new(sim: Simulator) -> Self {
        Self {
            sim,
            world: None,
            pending: Box::default(),
            world_refused: ipc::Refusals::default(),
            world_unheard: 0,
        }
    }

    /// World batches iceoryx2 refused since the start.
    pub fn world_sends_refused(&self) -> u64 {
        self.world_refused.counts().sends
    }

    /// World batches that reached no subscriber since the start.
    pub fn world_batches_unheard(&self) -> u64 {
        self.world_unheard
    }

    /// Sends the world samples not sent yet, if any.
    #[inline]
    fn send_pending(&mut self) {
        if let Some(world) = &self.world {
            if !self.pending.is_empty() {
                match ipc::send_reaching(world, *self.pending) {
                    None => self.world_refused.count_refused_send(),
                    Some(0) => self.world_unheard += 1,
                    Some(_) => {}
                }
            }
        }
        self.pending.clear();
    }
}

impl Device for SimDevice {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn open_ports(&mut self, node: &Node<Ipc>, clock: ClockMode) -> Result<(), IpcError> {
        // Recorded topic: lockstep waits for a slow recorder, realtime never does.
        let delivery = match clock {
            ClockMode::Lockstep => Delivery::Lossless,
            ClockMode::Realtime => Delivery::NeverBlock,
        };
        self.world = Some(WorldBatch::publisher(node, delivery)?);
        Ok(())
    }

    #[inline]
    fn read_encoders(&mut self) -> Result<Encoders, DeviceError> {
        let s = self.sim.sensor();
        Ok(Encoders {
            master_rad: s.master_theta_rad,
            slave_rad: s.slave_theta_rad,
        })
    }

    #[inline]
    fn is_finished(&self) -> bool {
        self.sim.cycle() >= self.sim.duration_cycles()
    }

    /// Adds the world of the instant just sampled to the batch (sent when full or after the
    /// run's last sample), then starts the next period while the controller computes its
    /// command (the world sample reads the person's plan first).
    #[inline]
    fn published(&mut self, sample: &SensorSample) {
        if self.world.is_some() {
            self.pending.push(self.sim.world());
            if self.pending.is_full() || sample.flags & SensorSample::FLAG_LAST != 0 {
                self.send_pending();
            }
        }
        self.sim.prepare();
    }

    /// Sends the world samples of a run that ended before its last sample (a signal, a lost
    /// controller): the recorder keeps every cycle that reached it.
    fn run_ended(&mut self) {
        self.send_pending();
    }

    /// Integrates one control period under `torques` (the simulated amplifiers hold them).
    #[inline]
    fn write_torques(&mut self, torques: &Torques) -> Result<Applied, DeviceError> {
        let command = MotorCommand {
            cycle: self.sim.cycle(),
            master_torque_nm: torques.master_nm,
            slave_torque_nm: torques.slave_nm,
            ..MotorCommand::default()
        };
        let report = self.sim.step(&command);
        Ok(Applied {
            saturated: report.saturated,
        })
    }
}
