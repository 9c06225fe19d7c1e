//! The hardware side's iceoryx2 ports — the only file of the kit that knows the transport.

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{FileDescriptorBased, Node};
use shared::ipc::{self, Delivery, Ipc, IpcError, Pub, Sub, Topic};
use shared::msg::{ControlEvent, EventKind, MotorCommand, ProcessKind, SensorSample};
use shared::topics;
use std::time::Duration;

/// Every port of the hardware contract, created before the loop starts.
pub struct Ports {
    /// Keeps the node (and so the ports) alive; devices open their extra ports on it.
    pub node: Node<Ipc>,
    /// Encoder samples to the controller (never blocks: newest wins).
    pub sensor: Pub<SensorSample>,
    /// Torques from the controller.
    pub command: Sub<MotorCommand>,
    /// Wakes this process when a command was published (realtime).
    pub command_ready: Listener<Ipc>,
    /// Watchdog trips for the supervisor.
    pub events: Pub<ControlEvent>,
    /// The listener's socket, waited on with `ppoll` (hrtimer precision: the listener's own
    /// `timed_wait` is a socket receive timeout, which the kernel rounds up to jiffies — a
    /// 5 ms watchdog then trips after ≈ 10 ms on a 250 Hz kernel).
    command_ready_fd: i32,
}

impl Ports {
    /// Opens every port under `prefix` (node name "hardware").
    pub fn open(prefix: &str) -> Result<Self, IpcError> {
        let node = ipc::node("hardware", prefix)?;
        let command_ready = ipc::listener(&node, topics::COMMAND_READY)?;
        // SAFETY: the descriptor stays valid as long as the listener, which this struct owns;
        // it is only polled, never closed or read through this copy.
        let command_ready_fd = unsafe { command_ready.file_descriptor().native_handle() };
        Ok(Self {
            sensor: SensorSample::publisher(&node, Delivery::NeverBlock)?,
            command: MotorCommand::subscriber(&node)?,
            command_ready,
            events: ControlEvent::publisher(&node, Delivery::NeverBlock)?,
            command_ready_fd,
            node,
        })
    }

    /// The newest command waiting, if any (older ones are dropped).
    #[inline]
    pub fn newest_command(&self) -> Option<MotorCommand> {
        let mut newest = None;
        while let Some(c) = ipc::receive(&self.command) {
            newest = Some(c);
        }
        newest
    }

    /// The next command in order, if any.
    #[inline]
    pub fn next_command(&self) -> Option<MotorCommand> {
        ipc::receive(&self.command)
    }

    /// Sleeps until a command is published or `timeout` passes (to the µs, see
    /// `command_ready_fd`), then drains the event.
    #[inline]
    pub fn wait_command_ready(&self, timeout: Duration) {
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        let mut pfd = libc::pollfd {
            fd: self.command_ready_fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid, writable pollfd; a valid timespec; no signal mask (null).
        let rc = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if rc > 0 {
            let _ = self.command_ready.try_wait(|_| {});
        }
    }

    /// Reports a hardware event (`Fault` with its bits).
    #[inline]
    pub fn event(&self, kind: EventKind, cycle: u64, code: u32) {
        let e = ControlEvent::now(kind, ProcessKind::Hardware, cycle, code, 0.0);
        ipc::send(&self.events, e);
    }
}
