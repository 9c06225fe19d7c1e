//! `bilateral/set/trial` and `bilateral/set/trial-end` — the trial boundary of a set run
//! through one set of processes (lockstep): the supervisor announces each trial, every
//! process resets its own state for it (the simulator its world and person, the controller its
//! filters, observers and latched safe stop, inference its LSTM state, the recorder its file)
//! and answers when everything the trial produced is written.

use iceoryx2::prelude::ZeroCopySend;

/// Longest condition text (`key=value[,key=value]`) a trial can carry, bytes.
pub const TRIAL_CONDITION_BYTES: usize = 128;
/// Longest trial folder path a trial can carry, bytes.
pub const TRIAL_FOLDER_BYTES: usize = 1024;

/// Supervisor → every process: run this trial next.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("bilateral::TrialStart::v1")]
#[repr(C)]
pub struct TrialStart {
    /// Number of this trial in the process set's life, from 1; the answers echo it.
    pub sequence: u64,
    /// Seed of the plant variation and the operator.
    pub seed: u64,
    /// 1 ms cycles to run and record: samples 0 ..= duration.
    pub cycles: u64,
    /// Trial length, s.
    pub duration_s: f64,
    /// Bytes used in `condition`.
    pub condition_len: u32,
    /// Bytes used in `folder`.
    pub folder_len: u32,
    /// The condition, UTF-8 (`Condition`'s display form).
    pub condition: [u8; TRIAL_CONDITION_BYTES],
    /// The trial folder every file of the trial goes to, UTF-8.
    pub folder: [u8; TRIAL_FOLDER_BYTES],
}

/// A condition or folder that does not fit a [`TrialStart`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "the trial's {field} is {len} bytes, more than the {max} a trial message carries: {text:?}"
)]
pub struct TrialTooLong {
    /// "condition" or "folder".
    pub field: &'static str,
    /// Its length, bytes.
    pub len: usize,
    /// The most allowed.
    pub max: usize,
    /// The text.
    pub text: String,
}

fn pack<const N: usize>(field: &'static str, text: &str) -> Result<([u8; N], u32), TrialTooLong> {
    if text.len() > N {
        return Err(TrialTooLong {
            field,
            len: text.len(),
            max: N,
            text: text.to_string(),
        });
    }
    let mut bytes = [0u8; N];
    bytes[..text.len()].copy_from_slice(text.as_bytes());
    Ok((bytes, text.len() as u32))
}

fn unpack(bytes: &[u8], len: u32) -> &str {
    let used = &bytes[..(len as usize).min(bytes.len())];
    // Written by `TrialStart::new` from a &str; a torn or foreign message reads as empty.
    std::str::from_utf8(used).unwrap_or("")
}

impl TrialStart {
    /// The announcement of trial `sequence`.
    pub fn new(
        sequence: u64,
        seed: u64,
        duration_s: f64,
        condition: &str,
        folder: &str,
    ) -> Result<Self, TrialTooLong> {
        let (condition, condition_len) = pack("condition", condition)?;
        let (folder, folder_len) = pack("folder", folder)?;
        Ok(Self {
            sequence,
            seed,
            cycles: (duration_s * 1000.0).round() as u64 + 1,
            duration_s,
            condition_len,
            folder_len,
            condition,
            folder,
        })
    }

    /// The condition text.
    pub fn condition(&self) -> &str {
        unpack(&self.condition, self.condition_len)
    }

    /// The trial folder.
    pub fn folder(&self) -> std::path::PathBuf {
        std::path::PathBuf::from(unpack(&self.folder, self.folder_len))
    }
}

/// Process → supervisor: everything trial `sequence` produced in this process is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("bilateral::TrialEnd::v1")]
#[repr(C)]
pub struct TrialEnd {
    /// The trial's [`TrialStart::sequence`].
    pub sequence: u64,
    /// [`ProcessKind`](super::ProcessKind) of the process, as u32.
    pub source: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

// The wire layout docs/architecture.md gives.
const _: () = assert!(core::mem::size_of::<TrialStart>() == 1192);
const _: () = assert!(core::mem::size_of::<TrialEnd>() == 16);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trial_carries_its_condition_and_folder_whole() {
        let t = TrialStart::new(
            3,
            17,
            3.0,
            "inclination=40,line=B",
            "/tmp/run/.trial-002.partial",
        )
        .expect("fits");
        assert_eq!(t.condition(), "inclination=40,line=B");
        assert_eq!(
            t.folder(),
            std::path::PathBuf::from("/tmp/run/.trial-002.partial")
        );
        assert_eq!((t.sequence, t.seed, t.cycles), (3, 17, 3001));
    }

    #[test]
    fn a_folder_that_does_not_fit_is_refused_with_its_length() {
        let long = "x".repeat(TRIAL_FOLDER_BYTES + 1);
        let e = TrialStart::new(1, 1, 3.0, "", &long).unwrap_err();
        assert_eq!(
            (e.field, e.len, e.max),
            ("folder", TRIAL_FOLDER_BYTES + 1, TRIAL_FOLDER_BYTES)
        );
    }
}
