//! The on-disk trial dataset: one NumPy `.npy` file (format version 1.0) per trial, holding a
//! 1-D array of a little-endian structured dtype with scalar fields only.
//!
//! Why `.npy`: the training side is Python, and one `np.load(path)` (or
//! `pandas.DataFrame(np.load(path))`) must give named, typed columns with no parser or schema
//! file to keep in step. Scalar fields only, because pandas rejects sub-array fields.
//!
//! A record type implements [`NpyRecord`] through [`npy_record!`], which defines the struct and
//! its `(name, dtype)` table from one list, so the writer, the reader and the struct cannot
//! drift apart. [`DatasetWriter`] streams records to `<path>.partial` and only a successful
//! [`DatasetWriter::finish`] renames the file to its final name: a crashed or interrupted trial
//! never looks like a complete one. [`read_npy`] checks everything the header claims against
//! the record type and the file length.

mod header;
mod records;
pub mod schema;

pub use records::{condition_columns, SampleRecord, TraceRecord};

use std::fs::{self, File};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// Scalar field types the dataset uses (all little-endian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NpyType {
    /// `<u4`.
    U32,
    /// `<u8`.
    U64,
    /// `<f8`.
    F64,
}

impl NpyType {
    /// NumPy type string of the field, as it appears in the header's `descr`.
    pub const fn descr(self) -> &'static str {
        match self {
            NpyType::U32 => "<u4",
            NpyType::U64 => "<u8",
            NpyType::F64 => "<f8",
        }
    }

    /// Size of one value, bytes.
    pub const fn size(self) -> usize {
        match self {
            NpyType::U32 => 4,
            NpyType::U64 | NpyType::F64 => 8,
        }
    }
}

/// A Rust scalar that maps to one [`NpyType`].
pub trait NpyScalar: Copy {
    /// Its NumPy type.
    const TYPE: NpyType;
    /// Appends the little-endian bytes.
    fn put(self, out: &mut Vec<u8>);
    /// Reads it from the front of `bytes` (exactly `TYPE.size()` bytes long).
    fn get(bytes: &[u8]) -> Self;
    /// The value of a field a file does not have (recorded before it was appended).
    const ABSENT: Self;
}

macro_rules! scalar {
    ($t:ty, $k:ident, $absent:expr) => {
        impl NpyScalar for $t {
            const TYPE: NpyType = NpyType::$k;
            const ABSENT: Self = $absent;
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get(bytes: &[u8]) -> Self {
                let mut b = [0u8; core::mem::size_of::<$t>()];
                b.copy_from_slice(bytes);
                <$t>::from_le_bytes(b)
            }
        }
    };
}
scalar!(u32, U32, 0);
scalar!(u64, U64, 0);
scalar!(f64, F64, f64::NAN);

/// What a column is for: the roles a reader maps to its own vocabulary (LeRobot's
/// `observation.state` and `action`, robomimic's `obs` and `actions`), written into every set's
/// `schema.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The row's key (`cycle`).
    Index,
    /// Time since the start of the trial.
    Time,
    /// The slave's (follower's) response values: what the robot doing the task measured.
    Observation,
    /// The master's (leader's) response values: what the person did, the demonstrated action.
    Action,
    /// The slave's command: what its half of the 4ch law tracked (the master's response in
    /// teleoperation, the model's command in autonomous runs).
    Command,
    /// The model's newest 20 ms prediction (autonomous runs; NaN otherwise).
    Prediction,
    /// Motor torques sent.
    Motor,
    /// What only the simulator knows (NaN, or 0 for flags, with a hardware driver).
    GroundTruth,
    /// The trial's environment condition, repeated per row.
    Condition,
    /// Control mode and fault bits.
    Status,
}

impl Role {
    /// Every role, in the order `schema.json` lists them.
    pub const ALL: [Role; 10] = [
        Role::Index,
        Role::Time,
        Role::Observation,
        Role::Action,
        Role::Command,
        Role::Prediction,
        Role::Motor,
        Role::GroundTruth,
        Role::Condition,
        Role::Status,
    ];

    /// The role's name in `schema.json`.
    pub const fn name(self) -> &'static str {
        match self {
            Role::Index => "index",
            Role::Time => "time",
            Role::Observation => "observation",
            Role::Action => "action",
            Role::Command => "command",
            Role::Prediction => "prediction",
            Role::Motor => "motor",
            Role::GroundTruth => "ground_truth",
            Role::Condition => "condition",
            Role::Status => "status",
        }
    }

    /// What the role means, for a reader who has only the schema.
    pub const fn meaning(self) -> &'static str {
        match self {
            Role::Index => "the row's key: the 1 ms control cycle",
            Role::Time => "time since the start of the trial",
            Role::Observation => "the slave's (follower's) response values θ, θ̇, τ: what the robot doing the task measured (a policy's input)",
            Role::Action => "the master's (leader's) response values θ, θ̇, τ: what the person did (the demonstrated action; idle in autonomous runs)",
            Role::Command => "the slave's command applied this cycle, what its half of the 4ch law tracked: the master's response in teleoperation, the model's command (held or ramped between predictions) in autonomous runs, the held pose in safe stop",
            Role::Prediction => "the model's newest 20 ms prediction and the count of predictions taken (NaN and 0 in teleoperation)",
            Role::Motor => "motor torques sent this cycle",
            Role::GroundTruth => "simulator ground truth (NaN, or 0 for the integer flags, with a hardware driver)",
            Role::Condition => "the trial's environment condition, repeated per row (NaN where the task has no such parameter)",
            Role::Status => "control mode and fault bits (see the README's fault table)",
        }
    }
}

/// One column of a record: what `schema.json` says about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// Field name in the file.
    pub name: &'static str,
    /// Its type.
    pub dtype: NpyType,
    /// SI unit ("" for counts, flags and indices).
    pub unit: &'static str,
    /// What it is for.
    pub role: Role,
    /// The field's documentation.
    pub description: &'static str,
}

/// A fixed-size record stored as one element of a structured `.npy` array.
pub trait NpyRecord: Sized {
    /// Field names and types, in file order. The only description of the layout.
    const FIELDS: &'static [(&'static str, NpyType)];
    /// Every field's unit, role and documentation, in `FIELDS` order.
    const COLUMNS: &'static [Column];
    /// Fields every version of the file has: a file holding only the first `BASE_FIELDS` (or
    /// more) of `FIELDS` is read with the rest at their absent value (NaN, 0 for integers),
    /// so recordings made before a field was appended stay readable.
    const BASE_FIELDS: usize;
    /// Appends the record's bytes in `FIELDS` order (no padding).
    fn write_le(&self, out: &mut Vec<u8>);
    /// Decodes one record from the bytes of its first `present` fields (`present` ≥
    /// `BASE_FIELDS`); the others take their absent value.
    fn read_le(bytes: &[u8], present: usize) -> Self;
}

/// Bytes of one record in the file (the sum of its field sizes: NumPy's packed layout).
pub const fn record_size<R: NpyRecord>() -> usize {
    fields_size(R::FIELDS, R::FIELDS.len())
}

/// Bytes of the first `n` of `fields`.
pub const fn fields_size(fields: &[(&str, NpyType)], n: usize) -> usize {
    let mut i = 0;
    let mut size = 0;
    while i < n {
        size += fields[i].1.size();
        i += 1;
    }
    size
}

/// Defines a `#[repr(C)]` record struct and its [`NpyRecord`] impl from one field list, so the
/// `(name, dtype)` table, the schema and the struct cannot disagree. Each field carries its
/// unit and [`Role`] as `#[npy("unit", Role)]`; fields must be `u32`, `u64` or `f64`. Fields
/// appended after the first version go in an `appended { … }` block: files without them
/// still read.
#[macro_export]
macro_rules! npy_record {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[doc = $doc:literal])* #[npy($unit:literal, $role:ident)] pub $field:ident : $fty:ty ),* $(,)?
        }
        $( appended {
            $( $(#[doc = $adoc:literal])* #[npy($aunit:literal, $arole:ident)] pub $afield:ident : $afty:ty ),* $(,)?
        } )?
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct $name {
            $( $(#[doc = $doc])* pub $field: $fty, )*
            $( $( $(#[doc = $adoc])* pub $afield: $afty, )* )?
        }

        impl $crate::NpyRecord for $name {
            const FIELDS: &'static [(&'static str, $crate::NpyType)] = &[
                $( (stringify!($field), <$fty as $crate::NpyScalar>::TYPE), )*
                $( $( (stringify!($afield), <$afty as $crate::NpyScalar>::TYPE), )* )?
            ];
            const COLUMNS: &'static [$crate::Column] = &[
                $( $crate::Column {
                    name: stringify!($field),
                    dtype: <$fty as $crate::NpyScalar>::TYPE,
                    unit: $unit,
                    role: $crate::Role::$role,
                    description: concat!($($doc),*),
                }, )*
                $( $( $crate::Column {
                    name: stringify!($afield),
                    dtype: <$afty as $crate::NpyScalar>::TYPE,
                    unit: $aunit,
                    role: $crate::Role::$arole,
                    description: concat!($($adoc),*),
                }, )* )?
            ];
            const BASE_FIELDS: usize = [$( stringify!($field) ),*].len();
            fn write_le(&self, out: &mut Vec<u8>) {
                $( $crate::NpyScalar::put(self.$field, out); )*
                $( $( $crate::NpyScalar::put(self.$afield, out); )* )?
            }
            // The last field's cursor update is never read; that is fine.
            #[allow(unused_assignments, unused_variables, unused_mut)]
            fn read_le(bytes: &[u8], present: usize) -> Self {
                let mut at = 0usize;
                let mut index = 0usize;
                Self {
                    $( $field: {
                        let n = <$fty as $crate::NpyScalar>::TYPE.size();
                        let v = <$fty as $crate::NpyScalar>::get(&bytes[at..at + n]);
                        at += n;
                        index += 1;
                        v
                    }, )*
                    $( $( $afield: {
                        index += 1;
                        if index <= present {
                            let n = <$afty as $crate::NpyScalar>::TYPE.size();
                            let v = <$afty as $crate::NpyScalar>::get(&bytes[at..at + n]);
                            at += n;
                            v
                        } else {
                            <$afty as $crate::NpyScalar>::ABSENT
                        }
                    }, )* )?
                }
            }
        }

        impl $name {
            /// Byte offset of every field in the Rust struct, in `FIELDS` order (for the layout
            /// check: a `#[repr(C)]` struct without padding has the file's layout).
            pub fn rust_field_offsets() -> Vec<usize> {
                vec![
                    $( core::mem::offset_of!($name, $field), )*
                    $( $( core::mem::offset_of!($name, $afield), )* )?
                ]
            }
        }
    };
}

/// What was being done when an I/O error happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DatasetOp {
    /// Creating the `.partial` file.
    Create,
    /// Writing records or the header.
    Write,
    /// Flushing buffered records.
    Flush,
    /// Seeking back to the header.
    Seek,
    /// fsync of the file or its folder.
    Sync,
    /// Renaming `.partial` to the final name.
    Rename,
    /// Reading a dataset.
    Read,
}

impl std::fmt::Display for DatasetOp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DatasetOp::Create => "create",
            DatasetOp::Write => "write",
            DatasetOp::Flush => "flush",
            DatasetOp::Seek => "seek in",
            DatasetOp::Sync => "fsync",
            DatasetOp::Rename => "rename",
            DatasetOp::Read => "read",
        })
    }
}

/// Why a dataset could not be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The operating system refused an operation (full disk, missing or unwritable folder…).
    #[error("cannot {op} {path}: {source}")]
    Io {
        /// What was being done.
        op: DatasetOp,
        /// The file (for a rename: the destination).
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// The file does not start with the `.npy` magic string.
    #[error("{path} is not a .npy file (bad magic bytes)")]
    NotNpy {
        /// The file.
        path: PathBuf,
    },
    /// A `.npy` format version this reader does not know.
    #[error("{path} has .npy format version {major}.{minor}; only 1.0, 2.0 and 3.0 are read")]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// Major version byte.
        major: u8,
        /// Minor version byte.
        minor: u8,
    },
    /// The header is not the dictionary NumPy writes.
    #[error("{path} has a malformed .npy header: {reason}")]
    BadHeader {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The header's dtype is not the record type's.
    #[error("{path} holds a different record type: {reason}")]
    DtypeMismatch {
        /// The file.
        path: PathBuf,
        /// The first difference.
        reason: String,
    },
    /// The array is stored in Fortran order (never written by this crate).
    #[error("{path} is stored with fortran_order True; expected False")]
    FortranOrder {
        /// The file.
        path: PathBuf,
    },
    /// The shape is not one-dimensional.
    #[error("{path} has shape {shape}; expected a 1-D array (n,)")]
    BadShape {
        /// The file.
        path: PathBuf,
        /// The shape as written.
        shape: String,
    },
    /// The data part does not hold exactly `shape` records (truncated or trailing bytes).
    #[error("{path} should hold {records} records = {expected_bytes} data bytes but holds {actual_bytes}")]
    Length {
        /// The file.
        path: PathBuf,
        /// Records the header announces.
        records: u64,
        /// Bytes that makes.
        expected_bytes: u64,
        /// Bytes present after the header.
        actual_bytes: u64,
    },
    /// The record type's header does not fit a version 1.0 header (65 535 bytes).
    #[error("the header for {path} would be {bytes} bytes, more than .npy 1.0 allows")]
    HeaderTooLong {
        /// The file.
        path: PathBuf,
        /// Header size needed.
        bytes: usize,
    },
}

fn io_err(op: DatasetOp, path: &Path) -> impl FnOnce(io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        op,
        path: path.to_path_buf(),
        source,
    }
}

/// Records between two rewrites of a `.partial` file's header (1 s of samples at 1 kHz).
pub const CHECKPOINT_RECORDS: u64 = 1000;

/// The name a dataset has while it is being written: `final_path` + `.partial`.
pub fn partial_path(final_path: &Path) -> PathBuf {
    let mut s = final_path.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

/// Streams records of type `R` into a `.npy` file; see the module doc for the life cycle.
///
/// Dropping a writer without [`finish`](Self::finish) leaves `<path>.partial` (its header
/// counting the records up to the last checkpoint) and never a file with the final name.
pub struct DatasetWriter<R: NpyRecord> {
    final_path: PathBuf,
    partial_path: PathBuf,
    out: BufWriter<File>,
    header_len: usize,
    count: u64,
    scratch: Vec<u8>,
    sync: Durability,
    _record: PhantomData<fn(&R)>,
}

/// Who makes a finished dataset durable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// [`DatasetWriter::finish`] fsyncs the file and its folder before it returns.
    OnFinish,
    /// `finish` writes, flushes and renames but leaves the fsyncs to whoever commits the
    /// folder ([`make_durable`]): a lockstep set's supervisor, which syncs a trial's files
    /// while it analyses the trial, before the rename that makes the trial count. The
    /// processes then answer the trial's end without waiting 2–4 ms for the disk.
    Committer,
}

impl<R: NpyRecord> DatasetWriter<R> {
    /// Creates `<final_path>.partial` (truncating an older one) and writes a header with room
    /// for any record count.
    pub fn create(final_path: impl AsRef<Path>) -> Result<Self, DatasetError> {
        let final_path = final_path.as_ref().to_path_buf();
        let partial = partial_path(&final_path);
        let header_len = header::reserved_len(R::FIELDS);
        let head = header::encode(R::FIELDS, 0, header_len).ok_or_else(|| {
            DatasetError::HeaderTooLong {
                path: final_path.clone(),
                bytes: header_len,
            }
        })?;
        let file = File::create(&partial).map_err(io_err(DatasetOp::Create, &partial))?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        out.write_all(&head)
            .map_err(io_err(DatasetOp::Write, &partial))?;
        Ok(Self {
            final_path,
            partial_path: partial,
            out,
            header_len,
            count: 0,
            scratch: Vec::with_capacity(record_size::<R>()),
            sync: Durability::OnFinish,
            _record: PhantomData,
        })
    }

    /// Leaves the fsyncs of [`finish`](Self::finish) to `durability`'s party.
    pub fn durability(mut self, durability: Durability) -> Self {
        self.sync = durability;
        self
    }

    /// Appends one record (buffered; errors of the OS may show up here or at `finish`). Every
    /// [`CHECKPOINT_RECORDS`] records the buffer is flushed and the header rewritten with the
    /// count on disk, so the `.partial` file a crash leaves is a valid `.npy` of every record
    /// up to the last checkpoint (`numpy.load` reads it; the records after it follow).
    pub fn append(&mut self, record: &R) -> Result<(), DatasetError> {
        self.scratch.clear();
        record.write_le(&mut self.scratch);
        debug_assert_eq!(self.scratch.len(), record_size::<R>());
        self.out
            .write_all(&self.scratch)
            .map_err(io_err(DatasetOp::Write, &self.partial_path))?;
        self.count += 1;
        if self.count.is_multiple_of(CHECKPOINT_RECORDS) {
            self.checkpoint()?;
        }
        Ok(())
    }

    /// The header for the records appended so far.
    fn header(&self) -> Result<Vec<u8>, DatasetError> {
        header::encode(R::FIELDS, self.count, self.header_len).ok_or_else(|| {
            DatasetError::HeaderTooLong {
                path: self.final_path.clone(),
                bytes: self.header_len,
            }
        })
    }

    /// Flushes what is buffered, then writes the header with the record count now on disk
    /// (positioned, so the stream's offset stays where it is).
    fn checkpoint(&mut self) -> Result<(), DatasetError> {
        use std::os::unix::fs::FileExt;
        let p = &self.partial_path;
        let head = self.header()?;
        self.out.flush().map_err(io_err(DatasetOp::Flush, p))?;
        self.out
            .get_ref()
            .write_all_at(&head, 0)
            .map_err(io_err(DatasetOp::Write, p))
    }

    /// Records appended so far.
    pub fn len(&self) -> u64 {
        self.count
    }

    /// Whether nothing was appended yet.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The path the finished file will have.
    pub fn final_path(&self) -> &Path {
        &self.final_path
    }

    /// Writes the real record count into the header, flushes, fsyncs, renames the file to its
    /// final name (and fsyncs the folder so the rename survives a power cut). Returns the count.
    /// With [`Durability::Committer`] the two fsyncs are the committer's ([`make_durable`]).
    pub fn finish(self) -> Result<u64, DatasetError> {
        let p = &self.partial_path;
        let head = self.header()?;
        let mut file = self
            .out
            .into_inner()
            .map_err(|e| io_err(DatasetOp::Flush, p)(e.into_error()))?;
        file.seek(SeekFrom::Start(0))
            .map_err(io_err(DatasetOp::Seek, p))?;
        file.write_all(&head).map_err(io_err(DatasetOp::Write, p))?;
        if self.sync == Durability::OnFinish {
            file.sync_all().map_err(io_err(DatasetOp::Sync, p))?;
        }
        drop(file);
        fs::rename(p, &self.final_path).map_err(io_err(DatasetOp::Rename, &self.final_path))?;
        if self.sync == Durability::OnFinish {
            sync_folder(folder_of(&self.final_path))?;
        }
        Ok(self.count)
    }
}

fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

fn sync_folder(dir: &Path) -> Result<(), DatasetError> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io_err(DatasetOp::Sync, dir))
}

/// Makes finished datasets durable, whoever wrote them: fsyncs every file of `paths`, then each
/// folder that holds one (so their renames survive a power cut too). What a
/// [`Durability::Committer`] does before it commits the folder.
pub fn make_durable(paths: &[&Path]) -> Result<(), DatasetError> {
    let mut folders: Vec<&Path> = Vec::with_capacity(paths.len());
    for path in paths {
        File::open(path)
            .and_then(|f| f.sync_all())
            .map_err(io_err(DatasetOp::Sync, path))?;
        let dir = folder_of(path);
        if !folders.contains(&dir) {
            folders.push(dir);
        }
    }
    folders.into_iter().try_for_each(sync_folder)
}

/// Reads a whole `.npy` file of `R` records, checking magic, version, that the dtype is
/// `R::FIELDS` (or its first `R::BASE_FIELDS` or more: a file from before fields were
/// appended), `fortran_order` False, a 1-D shape and that the file length matches.
pub fn read_npy<R: NpyRecord>(path: impl AsRef<Path>) -> Result<Vec<R>, DatasetError> {
    let path = path.as_ref();
    let bytes = fs::read(path).map_err(io_err(DatasetOp::Read, path))?;
    let (count, present, data) = header::decode(path, &bytes, R::FIELDS, R::BASE_FIELDS)?;
    let size = fields_size(R::FIELDS, present) as u64;
    let expected = count.checked_mul(size);
    if expected != Some(data.len() as u64) {
        return Err(DatasetError::Length {
            path: path.to_path_buf(),
            records: count,
            expected_bytes: expected.unwrap_or(u64::MAX),
            actual_bytes: data.len() as u64,
        });
    }
    Ok(data
        .chunks_exact(size as usize)
        .map(|b| R::read_le(b, present))
        .collect())
}

#[cfg(test)]
mod tests;
