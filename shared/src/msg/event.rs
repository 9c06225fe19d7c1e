//! `bilateral/events` — any process → supervisor: what happened and when (not periodic).

use iceoryx2::prelude::ZeroCopySend;

/// Operating mode of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ControlMode {
    /// 4ch bilateral teleoperation (demonstrations).
    Teleoperation = 0,
    /// Slave-only law against model commands.
    Autonomous = 1,
    /// Slave held in place, zero force command, master torque-free (gravity compensated).
    SafeStop = 2,
}

impl ControlMode {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Teleoperation),
            1 => Some(Self::Autonomous),
            2 => Some(Self::SafeStop),
            _ => None,
        }
    }
}

/// Fault causes as a typed bit set: what the controller raises (and carries on the wire as
/// [`BilateralState::faults`](crate::msg::BilateralState), [`ControlEvent::code`] of a safe
/// stop or fault, via [`bits`](Self::bits)). Combine with `|`, test with
/// [`contains`](Self::contains) or [`intersects`](Self::intersects).
#[repr(transparent)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct FaultFlags(u32);

impl FaultFlags {
    /// No fault.
    pub const NONE: Self = Self(0);
    /// No sensor sample for this cycle arrived in time.
    pub const STALE_SENSOR: Self = Self(1 << 0);
    /// A sensor sample arrived with a cycle counter at or before the last one.
    pub const OUT_OF_ORDER: Self = Self(1 << 1);
    /// A sensor sample skipped cycles.
    pub const SENSOR_GAP: Self = Self(1 << 2);
    /// At least one motor torque was clipped to the safety limit.
    pub const TORQUE_LIMITED: Self = Self(1 << 3);
    /// A joint is beyond its soft limit; the virtual wall is pushing back.
    pub const JOINT_LIMIT: Self = Self(1 << 4);
    /// A non-finite value was seen in the input or the computation.
    pub const NON_FINITE: Self = Self(1 << 5);
    /// The hardware reported its watchdog tripped.
    pub const HARDWARE_WATCHDOG: Self = Self(1 << 6);
    /// Autonomous mode: no model command arrived within the allowed age.
    pub const INFERENCE_STALE: Self = Self(1 << 7);
    /// Autonomous mode: the inference process reported an unusable model output.
    pub const MODEL_INVALID: Self = Self(1 << 8);
    /// The deadline-miss policy stopped the run (too many misses in a row).
    pub const DEADLINE_POLICY: Self = Self(1 << 9);

    const NAMES: [(Self, &'static str); 10] = [
        (Self::STALE_SENSOR, "stale sensor"),
        (Self::OUT_OF_ORDER, "out-of-order sample"),
        (Self::SENSOR_GAP, "sensor gap"),
        (Self::TORQUE_LIMITED, "torque limited"),
        (Self::JOINT_LIMIT, "joint limit"),
        (Self::NON_FINITE, "non-finite value"),
        (Self::HARDWARE_WATCHDOG, "hardware watchdog"),
        (Self::INFERENCE_STALE, "inference stale"),
        (Self::MODEL_INVALID, "invalid model output"),
        (Self::DEADLINE_POLICY, "deadline-miss policy"),
    ];

    /// The set of a wire value (unknown bits are kept, so nothing is lost on the way through).
    #[inline]
    pub const fn from_bits(bits: u32) -> Self {
        Self(bits)
    }

    /// The wire value.
    #[inline]
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// No bit set.
    #[inline]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Every bit of `other` is set.
    #[inline]
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// Some bit of `other` is set.
    #[inline]
    pub const fn intersects(self, other: Self) -> bool {
        self.0 & other.0 != 0
    }

    /// The names of the bits set, joined with ", " ("none" for no bit).
    pub fn describe(self) -> String {
        let names: Vec<&str> = Self::NAMES
            .iter()
            .filter(|(b, _)| self.intersects(*b))
            .map(|(_, n)| *n)
            .collect();
        if names.is_empty() {
            "none".into()
        } else {
            names.join(", ")
        }
    }
}

impl std::ops::BitOr for FaultFlags {
    type Output = Self;
    #[inline]
    fn bitor(self, rhs: Self) -> Self {
        Self(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for FaultFlags {
    #[inline]
    fn bitor_assign(&mut self, rhs: Self) {
        self.0 |= rhs.0;
    }
}

impl std::ops::BitAnd for FaultFlags {
    type Output = Self;
    #[inline]
    fn bitand(self, rhs: Self) -> Self {
        Self(self.0 & rhs.0)
    }
}

impl std::fmt::Display for FaultFlags {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe())
    }
}

impl EventKind {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Ready),
            2 => Some(Self::SafeStop),
            3 => Some(Self::Fault),
            4 => Some(Self::DeadlineMiss),
            5 => Some(Self::Finished),
            _ => None,
        }
    }
}

impl ProcessKind {
    /// Decodes the wire value.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Hardware),
            2 => Some(Self::Controller),
            3 => Some(Self::Recorder),
            4 => Some(Self::Inference),
            5 => Some(Self::Supervisor),
            _ => None,
        }
    }

    /// Lower-case name, as in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Hardware => "hardware",
            Self::Controller => "controller",
            Self::Recorder => "recorder",
            Self::Inference => "inference",
            Self::Supervisor => "supervisor",
        }
    }
}

/// Kind of a [`ControlEvent`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EventKind {
    /// The process is ready (ports created, waiting for its first input).
    Ready = 1,
    /// The controller entered safe stop; `code` holds the fault bits that caused it.
    SafeStop = 2,
    /// A fault was raised; `code` holds its bits.
    Fault = 3,
    /// A cycle overran its deadline; `value` is the lateness in ns.
    DeadlineMiss = 4,
    /// The process finished its run normally.
    Finished = 5,
}

/// Which process sent an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ProcessKind {
    /// Hardware (sim or driver).
    Hardware = 1,
    /// The 1 kHz controller.
    Controller = 2,
    /// The recorder.
    Recorder = 3,
    /// The inference process.
    Inference = 4,
    /// The supervisor.
    Supervisor = 5,
}

/// A discrete event, for the supervisor and the run report.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("bilateral::ControlEvent::v1")]
#[repr(C)]
pub struct ControlEvent {
    /// Control cycle at which it happened.
    pub cycle: u64,
    /// Monotonic timestamp, ns.
    pub timestamp_ns: u64,
    /// [`EventKind`] as u32.
    pub kind: u32,
    /// [`ProcessKind`] as u32.
    pub source: u32,
    /// Kind-specific code (fault bits for `SafeStop`/`Fault`).
    pub code: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Kind-specific value (lateness in ns for `DeadlineMiss`).
    pub value: f64,
}

impl ControlEvent {
    /// An event of `kind` from `source` at `cycle`, stamped now.
    pub fn now(kind: EventKind, source: ProcessKind, cycle: u64, code: u32, value: f64) -> Self {
        Self {
            cycle,
            timestamp_ns: crate::time::monotonic_ns(),
            kind: kind as u32,
            source: source as u32,
            code,
            reserved: 0,
            value,
        }
    }
}

const _: () = assert!(core::mem::size_of::<ControlEvent>() == 40);
