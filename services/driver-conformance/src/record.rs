//! What the suite plays (the script of torque segments) and what it records (every sample,
//! every command, every event), as plain data for the checks.

use shared::msg::{ControlEvent, SensorSample};

/// Master and slave.
pub const ROBOTS: usize = 2;

/// What a segment of the script is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tag {
    /// Gravity compensation only (settling, or the rest of a bang-bang pulse).
    Hold,
    /// The first, measured leg of a sign probe on `robot`/`joint`.
    Sign {
        /// 0 master, 1 slave.
        robot: usize,
        /// 0..3.
        joint: usize,
    },
    /// The first, measured leg of a joint-1 pulse at (`over: false`) or 3× beyond the limit.
    Limit {
        /// 0 master, 1 slave.
        robot: usize,
        /// Beyond the limit.
        over: bool,
    },
    /// No commands at all for `silence_ms` of wall time (the watchdog phase).
    Silent,
}

/// A stretch of the script: `offset_nm` on one joint on top of gravity compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Length in driver cycles (ignored for [`Tag::Silent`]).
    pub cycles: u64,
    /// 0 master, 1 slave.
    pub robot: usize,
    /// 0..3.
    pub joint: usize,
    /// Torque added on that joint, N·m.
    pub offset_nm: f64,
    /// What it is for.
    pub tag: Tag,
    /// The first cycle it was commanded at (filled while playing).
    pub start_cycle: Option<u64>,
}

impl Segment {
    fn new(cycles: u64, robot: usize, joint: usize, offset_nm: f64, tag: Tag) -> Self {
        Self {
            cycles,
            robot,
            joint,
            offset_nm,
            tag,
            start_cycle: None,
        }
    }

    fn hold(cycles: u64) -> Self {
        Self::new(cycles, 0, 0, 0.0, Tag::Hold)
    }
}

/// A bang-bang pulse (+τ t, −τ 2t, +τ t, then rest): the joint ends where it started, at rest.
fn pulse(out: &mut Vec<Segment>, robot: usize, joint: usize, tau: f64, t: u64, tag: Tag) {
    out.push(Segment::new(t, robot, joint, tau, tag));
    out.push(Segment::new(2 * t, robot, joint, -tau, Tag::Hold));
    out.push(Segment::new(t, robot, joint, tau, Tag::Hold));
    out.push(Segment::hold(60));
}

/// The suite's script: settle, a sign probe of `probe_nm` for 30 ms on every joint, joint-1
/// pulses at and at 3× `limit_nm` for 20 ms on each robot, the silent phase, recovery.
pub fn script(probe_nm: f64, limit_nm: f64) -> Vec<Segment> {
    let mut s = vec![Segment::hold(300)];
    for robot in 0..ROBOTS {
        for joint in 0..3 {
            pulse(
                &mut s,
                robot,
                joint,
                probe_nm,
                30,
                Tag::Sign { robot, joint },
            );
        }
    }
    for robot in 0..ROBOTS {
        for (over, tau) in [(false, limit_nm), (true, 3.0 * limit_nm)] {
            pulse(&mut s, robot, 0, tau, 20, Tag::Limit { robot, over });
        }
    }
    s.push(Segment::new(0, 0, 0, 0.0, Tag::Silent));
    s.push(Segment::hold(200));
    s
}

/// A sample as received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// The sample.
    pub sample: SensorSample,
    /// When the suite took it, CLOCK_MONOTONIC ns.
    pub received_ns: u64,
    /// The suite's previous drain was more than 3.5 ms before this one (the 4-deep buffer
    /// may have overwritten samples: a gap here is not the driver's).
    pub after_stall: bool,
}

/// A command as sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sent {
    /// The cycle it answers.
    pub cycle: u64,
    /// When it was sent, CLOCK_MONOTONIC ns (the first time, if repeated).
    pub sent_ns: u64,
}

/// The silent phase, as played.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Silence {
    /// The last command before it, ns.
    pub last_command_ns: u64,
    /// The first command after it, ns.
    pub resumed_ns: u64,
}

/// Everything the suite saw.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The driver was started, ns.
    pub spawned_ns: u64,
    /// It printed READY, ns.
    pub ready_ns: Option<u64>,
    /// The script with the start cycles filled in.
    pub script: Vec<Segment>,
    /// Every sample, in arrival order.
    pub samples: Vec<Received>,
    /// Every command (first send per cycle).
    pub commands: Vec<Sent>,
    /// Every event on `bilateral/events`.
    pub events: Vec<ControlEvent>,
    /// The watchdog phase, if reached.
    pub silence: Option<Silence>,
}

impl Recording {
    /// The highest cycle received (0 if none).
    pub fn last_cycle(&self) -> u64 {
        self.samples
            .iter()
            .map(|r| r.sample.cycle)
            .max()
            .unwrap_or(0)
    }
}
