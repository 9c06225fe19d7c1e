//! The two clocks every process supports, same code either way.

use serde::{Deserialize, Serialize};
use std::fmt;

/// How the processes advance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// The controller wakes every 1 ms on CLOCK_MONOTONIC (absolute); the hardware follows it.
    Realtime,
    /// Each process advances on the previous one's message, as fast as the machine allows;
    /// bit-for-bit reproducible from the seed.
    Lockstep,
}

impl fmt::Display for ClockMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ClockMode::Realtime => "realtime",
            ClockMode::Lockstep => "lockstep",
        })
    }
}

/// An unknown clock name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown clock {0:?}: expected realtime or lockstep")]
pub struct UnknownClock(pub String);

impl std::str::FromStr for ClockMode {
    type Err = UnknownClock;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "realtime" => Ok(ClockMode::Realtime),
            "lockstep" => Ok(ClockMode::Lockstep),
            other => Err(UnknownClock(other.to_string())),
        }
    }
}
