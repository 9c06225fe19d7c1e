//! iceoryx2 for every process: the set-up (a node under a run-specific prefix, the services of
//! [`topics`](crate::topics) with their fixed quality of service, cleanup), which allocates and
//! runs before a loop starts, and the few per-cycle operations every loop shares, which do not
//! allocate: [`send`] and [`receive`] by value, [`newest`] (drain to the newest sample),
//! [`wait_next`] (the next message, or termination, or a timeout) and [`Refusals`] (what
//! iceoryx2 refused, counted for the end-of-run report).

use crate::msg::{
    BilateralState, ControlEvent, ModelCommand, MotorCommand, SensorSample, WorldBatch,
};
use crate::topics;
use iceoryx2::config::Config;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::cell::Cell;
use std::fmt::Debug;
use std::time::Duration;

pub mod handoff;
pub use handoff::{Handoff, HandoffReader, HandoffWriter};

/// What iceoryx2 said when it refused (the source of an [`IpcError`]).
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

fn cause(e: impl std::error::Error + Send + Sync + 'static) -> Cause {
    Box::new(e)
}

/// The iceoryx2 service flavour every process uses: shared memory between processes.
pub type Ipc = ipc::Service;
/// A publisher of `T` on the inter-process transport.
pub type Pub<T> = Publisher<Ipc, T, ()>;
/// A subscriber of `T` on the inter-process transport.
pub type Sub<T> = Subscriber<Ipc, T, ()>;
/// An event notifier on the inter-process transport.
pub type Notify = Notifier<Ipc>;

/// Prefix of every shared-memory file when none is given (`/dev/shm/<prefix>…`).
pub const DEFAULT_PREFIX: &str = "bilateral_";
/// Environment variable that overrides the prefix (the supervisor sets it per run so parallel
/// runs and tests never see each other's services).
pub const PREFIX_ENV: &str = "BILATERAL_IOX_PREFIX";

/// Why setting up iceoryx2 failed. Set-up only; carries the service name and, as its source,
/// iceoryx2's own typed error.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The prefix is not a valid file name.
    #[error("invalid iceoryx2 prefix {prefix:?}")]
    Prefix {
        /// The rejected prefix.
        prefix: String,
        /// What iceoryx2 said.
        #[source]
        source: Cause,
    },
    /// The config file named by `$BILATERAL_IOX_CONFIG` could not be used.
    #[error("iceoryx2 config {path} ({CONFIG_ENV})")]
    Config {
        /// The file.
        path: String,
        /// What iceoryx2 said.
        #[source]
        source: Cause,
    },
    /// The node could not be created (or the nodes under a prefix listed).
    #[error("cannot create iceoryx2 node {name:?}")]
    Node {
        /// Node name.
        name: String,
        /// What iceoryx2 said.
        #[source]
        source: Cause,
    },
    /// A service could not be opened or created.
    #[error("cannot open service {service:?} (a stale run with other settings? `bilateral clean` removes it)")]
    Service {
        /// Service name.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: Cause,
    },
    /// The private iceoryx2 root folder of this user cannot be trusted or made.
    #[error("iceoryx2 root folder {path}: {reason}")]
    RootPath {
        /// The folder.
        path: std::path::PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The configuration for `iox2` could not be written.
    #[error("cannot write the iceoryx2 config for iox2 to {path}: {reason}")]
    InspectionConfig {
        /// The file.
        path: std::path::PathBuf,
        /// What failed.
        reason: String,
    },
    /// A port could not be created.
    #[error("cannot create a {port} on {service:?}")]
    Port {
        /// "publisher", "subscriber", "notifier" or "listener".
        port: &'static str,
        /// Service name.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: Cause,
    },
    /// A subscriber could not take a sample (not "nothing yet": a failure of the transport).
    #[error("cannot receive on {service:?}: {source}")]
    Receive {
        /// Service name.
        service: &'static str,
        /// What iceoryx2 said.
        #[source]
        source: Cause,
    },
}

/// What a publisher does when a subscriber's buffer is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Wait until there is room: nothing is lost (lockstep).
    Lossless,
    /// Never wait: the subscriber sees a gap in the cycle counter (realtime).
    NeverBlock,
}

/// Environment variable naming an iceoryx2 config file (the deployment's
/// `/etc/bilateral/iceoryx2.toml`: root path, …); the prefix is always set on top of it.
pub const CONFIG_ENV: &str = "BILATERAL_IOX_CONFIG";

/// The iceoryx2 configuration for runs under `prefix`: iceoryx2's defaults, or the file named
/// by `$BILATERAL_IOX_CONFIG`, with the prefix set.
pub fn config(prefix: &str) -> Result<Config, IpcError> {
    let mut config = match std::env::var_os(CONFIG_ENV) {
        Some(path) => {
            let file = FilePath::new(path.as_encoded_bytes()).map_err(|e| IpcError::Config {
                path: path.to_string_lossy().into_owned(),
                source: cause(e),
            })?;
            Config::from_file(&file).map_err(|e| IpcError::Config {
                path: path.to_string_lossy().into_owned(),
                source: cause(e),
            })?
        }
        None => {
            let mut config = Config::default();
            let root = private_root_path()?;
            let root =
                Path::new(root.as_os_str().as_encoded_bytes()).map_err(|e| IpcError::RootPath {
                    path: root.clone(),
                    reason: format!("not a valid iceoryx2 path ({e:?})"),
                })?;
            config.global.set_root_path(&root);
            config
        }
    };
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| IpcError::Prefix {
        prefix: prefix.to_string(),
        source: cause(e),
    })?;
    Ok(config)
}

/// Where iceoryx2's own tools (`iox2 service list`, `… hz`, `… subscribe`) look first for
/// their configuration: `config/iceoryx2.toml` under the folder they are started in (then the
/// user's `~/.config/iceoryx2/`, then `/etc/iceoryx2/`). `iox2` has no prefix flag: this file is
/// how it finds a run's services.
pub const INSPECTION_CONFIG: &str = "config/iceoryx2.toml";

/// Writes the complete iceoryx2 configuration of the run under `prefix` (the one every process
/// of the run uses: [`config`]) as `dir/config/iceoryx2.toml`, so that `cd dir && iox2 service
/// list` sees that run and no other. Returns the file.
pub fn write_inspection_config(
    dir: &std::path::Path,
    prefix: &str,
) -> Result<std::path::PathBuf, IpcError> {
    let path = dir.join(INSPECTION_CONFIG);
    let fail = |reason: String| IpcError::InspectionConfig {
        path: path.clone(),
        reason,
    };
    let text = toml::to_string(&config(prefix)?).map_err(|e| fail(e.to_string()))?;
    let header = format!(
        "# The iceoryx2 configuration of the bilateral run under prefix {prefix:?}, for iceoryx2's\n\
         # own tools: `cd {} && iox2 service list` (iox2 reads ./config/iceoryx2.toml first).\n\n",
        dir.display()
    );
    std::fs::create_dir_all(dir.join("config")).map_err(|e| fail(e.to_string()))?;
    std::fs::write(&path, header + &text).map_err(|e| fail(e.to_string()))?;
    Ok(path)
}

/// The iceoryx2 root folder of this user's runs when no config file names one:
/// `/tmp/bilateral-iox2-<euid>/`. iceoryx2's own default, `/tmp/iceoryx2/`, is shared by every
/// user and owned by whoever created it first, so another local user could hold it (and plant
/// or remove a run's service and node files in it). This one is created 0700 and used only if
/// it is a real folder (not a link) of this user that nobody else can write; anything else is
/// refused with the reason. Short on purpose: iceoryx2's event sockets live in it, and a Unix
/// socket path has at most 107 bytes.
pub fn private_root_path() -> Result<std::path::PathBuf, IpcError> {
    // SAFETY: geteuid has no preconditions and cannot fail.
    let uid = unsafe { libc::geteuid() };
    let path = std::path::PathBuf::from(format!("/tmp/bilateral-iox2-{uid}/"));
    private_dir(&path, uid)?;
    Ok(path)
}

/// Makes `path` (0700) or checks that the one there is a real folder of `uid` that nobody else
/// can write.
fn private_dir(path: &std::path::Path, uid: u32) -> Result<(), IpcError> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    let refuse = |reason: String| IpcError::RootPath {
        path: path.to_path_buf(),
        reason,
    };
    match std::fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(refuse(format!("cannot create it ({e})"))),
    }
    let meta = std::fs::symlink_metadata(path).map_err(|e| refuse(e.to_string()))?;
    if !meta.file_type().is_dir() {
        return Err(refuse(
            "it is not a folder (a link or a file someone else put there); remove it".into(),
        ));
    }
    if meta.uid() != uid {
        return Err(refuse(format!(
            "it belongs to uid {}, not to this user (uid {uid}): another user made it, so it cannot be trusted; remove it, or set {CONFIG_ENV}",
            meta.uid()
        )));
    }
    if meta.mode() & 0o022 != 0 {
        return Err(refuse(format!(
            "others may write to it (mode {:o}): chmod 700 it",
            meta.mode() & 0o777
        )));
    }
    Ok(())
}

/// How a run's processes are grouped under one prefix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunScope {
    /// Processes started for one trial (`t<trial>`).
    Trial,
    /// Processes that serve a set's trials (`s<session>`).
    Set,
}

/// The prefix of a run of `bilateral`'s processes: `bl<pid><t|s><n>g<tag>r<12 hex>_`. The pid
/// lets `bilateral clean` tell a dead run's files from a live one's ([`run_prefix_of`]); the
/// 48 random bits (the kernel's random source) make the names unguessable, so another local
/// user cannot plant files under the names of the next run (iceoryx2 creates some of its
/// files world-writable, and a planted one stops a node from being created).
pub fn run_prefix(scope: RunScope, n: u64, tag: u64) -> Result<String, IpcError> {
    use std::io::Read;
    let mut random = [0u8; 6];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut random))
        .map_err(|e| IpcError::Prefix {
            prefix: "bl…".into(),
            source: cause(e),
        })?;
    let hex: String = random.iter().map(|b| format!("{b:02x}")).collect();
    let scope = match scope {
        RunScope::Trial => 't',
        RunScope::Set => 's',
    };
    Ok(format!("bl{}{scope}{n}g{tag}r{hex}_", std::process::id()))
}

/// The prefix this process should use: `$BILATERAL_IOX_PREFIX` or [`DEFAULT_PREFIX`].
pub fn prefix_from_env() -> String {
    std::env::var(PREFIX_ENV).unwrap_or_else(|_| DEFAULT_PREFIX.to_string())
}

/// A node named `name` under `prefix`. Signal handling is left to the process.
pub fn node(name: &str, prefix: &str) -> Result<Node<Ipc>, IpcError> {
    let err = |source: Cause| IpcError::Node {
        name: name.to_string(),
        source,
    };
    let node_name = NodeName::new(name).map_err(|e| err(cause(e)))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&config(prefix)?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| err(cause(e)))?;
    close_world_writable(prefix);
    Ok(node)
}

/// iceoryx2 0.10 creates its node-id counter (`<prefix>…global_mgmt` in /dev/shm) readable and
/// writable by everyone; another user who writes to it stops the run's next node from being
/// created. Every node of a run belongs to the run's user, so this makes each such file of
/// this user under `prefix` 0600 as soon as a node exists (a planted file is not ours and is
/// left alone: with an unguessable prefix there is none).
fn close_world_writable(prefix: &str) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    // SAFETY: geteuid has no preconditions and cannot fail.
    let uid = unsafe { libc::geteuid() };
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        if !name.to_string_lossy().starts_with(prefix) {
            continue;
        }
        let Ok(meta) = entry.metadata() else {
            continue;
        };
        if meta.is_file() && meta.uid() == uid && meta.mode() & 0o022 != 0 {
            let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}

/// Removes the shared-memory resources of dead nodes under `prefix`; returns how many nodes
/// were cleaned and how many could not be.
pub fn cleanup_dead_nodes(prefix: &str) -> Result<(u64, u64), IpcError> {
    let cfg = config(prefix)?;
    let mut dead = Vec::new();
    Node::<Ipc>::list(&cfg, |state| {
        if let NodeState::Dead(d) = state {
            dead.push(d);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::Node {
        name: "<list>".into(),
        source: cause(e),
    })?;
    let (mut ok, mut failed) = (0, 0);
    for d in dead {
        match d.try_remove_stale_resources() {
            Ok(_) => ok += 1,
            Err(_) => failed += 1,
        }
    }
    Ok((ok, failed))
}

fn service_err(service: &'static str) -> impl Fn(Cause) -> IpcError {
    move |source| IpcError::Service { service, source }
}

fn pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    service: &'static str,
    buffer: usize,
    history: usize,
    safe_overflow: bool,
    publishers: usize,
) -> Result<PubSubFactory<Ipc, T, ()>, IpcError> {
    let e = service_err(service);
    let name = ServiceName::new(service).map_err(|x| e(cause(x)))?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .subscriber_max_buffer_size(buffer)
        .history_size(history)
        .enable_safe_overflow(safe_overflow)
        .max_publishers(publishers)
        .max_subscribers(topics::MAX_SUBSCRIBERS)
        .max_nodes(8)
        .open_or_create()
        .map_err(|x| e(cause(x)))
}

/// Connections iceoryx2 failed to establish in this process (a publisher to a new subscriber
/// or a subscriber to a new publisher), counted by the degradation handler every port here
/// gets. iceoryx2 retries such a connection only when the counterpart list changes again, so
/// one failure can silence a topic for the rest of the run: the recorder names it when it
/// stalls (seen: the world batches of fresh per-trial processes, 1–3 % of trials on a quiet
/// 2-core host; docs/status.md).
static CONNECTION_FAILURES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// [`CONNECTION_FAILURES`] so far.
pub fn connection_failures() -> u64 {
    CONNECTION_FAILURES.load(std::sync::atomic::Ordering::Relaxed)
}

fn count_degradation(
    _cause: iceoryx2::port::DegradationCause,
    _info: &iceoryx2::port::DegradationInfo,
) -> iceoryx2::port::DegradationAction {
    CONNECTION_FAILURES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    iceoryx2::port::DegradationAction::Warn
}

/// Opens (or creates) one of the topics with its fixed QoS.
pub trait Topic: Debug + ZeroCopySend + Copy + Sized + 'static {
    /// Service name.
    const NAME: &'static str;
    /// Subscriber buffer size.
    const BUFFER: usize;
    /// Whether a full buffer overwrites the oldest sample (hardware topics) or not (recorded).
    const SAFE_OVERFLOW: bool;
    /// Most publishers (one per process that writes the topic, plus a test probe).
    const PUBLISHERS: usize = 2;
    /// The samples each publisher keeps for a subscriber that asks for them on connecting
    /// ([`Topic::late_subscriber`]); an ordinary [`Topic::subscriber`] asks for none.
    const HISTORY: usize = 0;

    /// The service's port factory.
    fn service(node: &Node<Ipc>) -> Result<PubSubFactory<Ipc, Self, ()>, IpcError> {
        pubsub::<Self>(
            node,
            Self::NAME,
            Self::BUFFER,
            Self::HISTORY,
            Self::SAFE_OVERFLOW,
            Self::PUBLISHERS,
        )
    }

    /// A publisher with the given delivery guarantee.
    fn publisher(node: &Node<Ipc>, delivery: Delivery) -> Result<Pub<Self>, IpcError> {
        let strategy = match delivery {
            Delivery::Lossless if !Self::SAFE_OVERFLOW => BackpressureStrategy::RetryUntilDelivered,
            _ => BackpressureStrategy::DiscardData,
        };
        Self::service(node)?
            .publisher_builder()
            .backpressure_strategy(strategy)
            .max_loaned_samples(2)
            .set_degradation_handler(count_degradation)
            .create()
            .map_err(|x| IpcError::Port {
                port: "publisher",
                service: Self::NAME,
                source: cause(x),
            })
    }

    /// A subscriber with the topic's buffer: it receives what is published from its
    /// connection on, nothing sent before.
    fn subscriber(node: &Node<Ipc>) -> Result<Sub<Self>, IpcError> {
        subscriber_with_history::<Self>(node, 0)
    }

    /// A subscriber that also receives the last [`Topic::HISTORY`] samples each publisher
    /// sent before it connected: the replacement for a subscriber iceoryx2 never connected
    /// (the recorder's world, docs/status.md), which must not lose what was sent meanwhile.
    fn late_subscriber(node: &Node<Ipc>) -> Result<Sub<Self>, IpcError> {
        subscriber_with_history::<Self>(node, Self::HISTORY)
    }
}

fn subscriber_with_history<T: Topic>(node: &Node<Ipc>, history: usize) -> Result<Sub<T>, IpcError> {
    T::service(node)?
        .subscriber_builder()
        .buffer_size(T::BUFFER)
        .history_request(history)
        .set_degradation_handler(count_degradation)
        .create()
        .map_err(|x| IpcError::Port {
            port: "subscriber",
            service: T::NAME,
            source: cause(x),
        })
}

impl Topic for SensorSample {
    const NAME: &'static str = topics::SENSOR;
    const BUFFER: usize = topics::HARDWARE_BUFFER;
    const SAFE_OVERFLOW: bool = true;
}
impl Topic for MotorCommand {
    const NAME: &'static str = topics::COMMAND;
    const BUFFER: usize = topics::HARDWARE_BUFFER;
    const SAFE_OVERFLOW: bool = true;
}
impl Topic for BilateralState {
    const NAME: &'static str = topics::STATE;
    const BUFFER: usize = topics::RECORDED_BUFFER;
    const SAFE_OVERFLOW: bool = false;
}
impl Topic for WorldBatch {
    const NAME: &'static str = topics::WORLD;
    // As many cycles as the state topic holds.
    const BUFFER: usize = topics::RECORDED_BUFFER / crate::msg::WORLD_BATCH;
    const SAFE_OVERFLOW: bool = false;
    // 1 024 cycles: the recorder reopens a world subscriber that received nothing after 2,
    // 4 and 6 batches of states, when at most 7 were sent (recorder::record).
    const HISTORY: usize = 16;
}
impl Topic for ModelCommand {
    const NAME: &'static str = topics::MODEL_COMMAND;
    const BUFFER: usize = topics::HARDWARE_BUFFER;
    const SAFE_OVERFLOW: bool = true;
}
impl Topic for ControlEvent {
    const NAME: &'static str = topics::EVENTS;
    const BUFFER: usize = topics::EVENT_BUFFER;
    const SAFE_OVERFLOW: bool = true;
    // Every process reports events, the supervisor too.
    const PUBLISHERS: usize = 8;
}

/// Publishes a copy of `value`: loan, write, send — no allocation after the publisher exists.
/// Returns `false` if iceoryx2 refused (the caller counts it; never blocks longer than the
/// publisher's strategy allows).
#[inline]
pub fn send<T: Topic>(publisher: &Pub<T>, value: T) -> bool {
    send_reaching(publisher, value).is_some()
}

/// [`send`], returning how many subscribers the sample reached (`None`: iceoryx2 refused).
/// A lossless recorded topic whose send reaches none while its recorder listens has lost
/// that sample: iceoryx2 left the connection unmade (seen for the world batches of fresh
/// per-trial processes, about one trial in a hundred on a quiet 2-core host).
#[inline]
pub fn send_reaching<T: Topic>(publisher: &Pub<T>, value: T) -> Option<usize> {
    match publisher.loan_uninit() {
        Ok(sample) => sample.write_payload(value).send().ok(),
        Err(_) => None,
    }
}

/// Takes the next sample, if any, by value (the shared-memory slot is released at once).
#[inline]
pub fn receive<T: Topic>(subscriber: &Sub<T>) -> Option<T> {
    match subscriber.receive() {
        Ok(Some(sample)) => Some(*sample),
        _ => None,
    }
}

/// [`receive`], but an iceoryx2 failure (e.g. a publisher's data segment it cannot map) is
/// returned instead of reading as "nothing yet", for a reader that must say why it saw no
/// data (the recorder).
#[inline]
pub fn try_receive<T: Topic>(subscriber: &Sub<T>) -> Result<Option<T>, IpcError> {
    match subscriber.receive() {
        Ok(sample) => Ok(sample.map(|s| *s)),
        Err(e) => Err(IpcError::Receive {
            service: T::NAME,
            source: cause(e),
        }),
    }
}

/// Takes every sample waiting and returns the newest, if any: the older ones are dropped (the
/// cycle counter tells the reader how many it skipped).
#[inline]
pub fn newest<T: Topic>(subscriber: &Sub<T>) -> Option<T> {
    let mut newest = None;
    while let Some(s) = receive(subscriber) {
        newest = Some(s);
    }
    newest
}

/// How a wait for the next message ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next<T> {
    /// The message.
    Message(T),
    /// SIGINT or SIGTERM arrived first.
    Terminated,
    /// Nothing came within the timeout.
    TimedOut,
}

/// Waits until `poll` yields the next message, SIGINT/SIGTERM arrives, or `timeout` passes:
/// the bounded busy-wait of lockstep ([`Backoff`](crate::time::Backoff): spin, yield, short
/// sleeps), pinging the systemd watchdog and checking for termination before every poll. Every
/// loop's "wait for the next sample / command / state" is this one call.
#[inline]
pub fn wait_next<T>(timeout: Duration, mut poll: impl FnMut() -> Option<T>) -> Next<T> {
    let got = crate::time::Backoff::wait_for(timeout, || {
        crate::process::watchdog_ping();
        if crate::process::termination_requested() {
            return Some(None);
        }
        poll().map(Some)
    });
    match got {
        Some(Some(message)) => Next::Message(message),
        Some(None) => Next::Terminated,
        None => Next::TimedOut,
    }
}

/// [`wait_next`] for a lockstep process that shares its core with the one it waits for (the
/// controller and inference, see `realtime::pin_lockstep`): it gives the core away after every
/// look instead of spinning first, so the partner runs at once. A spin there would hold the
/// core the answer has to be computed on; alone on a core, this is a poll at system-call speed.
#[inline]
pub fn wait_next_yielding<T>(timeout: Duration, mut poll: impl FnMut() -> Option<T>) -> Next<T> {
    let started = std::time::Instant::now();
    loop {
        crate::process::watchdog_ping();
        if crate::process::termination_requested() {
            return Next::Terminated;
        }
        if let Some(message) = poll() {
            return Next::Message(message);
        }
        if started.elapsed() > timeout {
            return match poll() {
                Some(message) => Next::Message(message),
                None => Next::TimedOut,
            };
        }
        std::thread::yield_now();
    }
}

/// What iceoryx2 refused during a loop — sends (no sample to loan, or the send failed) and
/// event notifications — counted without allocating (`Cell`s, so the ports can stay shared)
/// and reported when the loop ends. A lossless publisher in lockstep waits instead of
/// refusing; a never-blocking one refuses only when its own loans are exhausted.
#[derive(Debug, Default)]
pub struct Refusals {
    sends: Cell<u64>,
    notifies: Cell<u64>,
}

/// The counts of a [`Refusals`], for a report.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RefusalCounts {
    /// Sends iceoryx2 refused.
    pub sends: u64,
    /// Notifications iceoryx2 refused.
    pub notifies: u64,
}

impl Refusals {
    /// Publishes `value` ([`send`]) and counts a refusal.
    #[inline]
    pub fn send<T: Topic>(&self, publisher: &Pub<T>, value: T) {
        if !send(publisher, value) {
            self.sends.set(self.sends.get() + 1);
        }
    }

    /// Counts a send refused elsewhere (a caller that needs [`send_reaching`]'s count).
    #[inline]
    pub fn count_refused_send(&self) {
        self.sends.set(self.sends.get() + 1);
    }

    /// Notifies the event's listeners and counts a refusal.
    #[inline]
    pub fn notify(&self, notifier: &Notify) {
        if notifier.notify().is_err() {
            self.notifies.set(self.notifies.get() + 1);
        }
    }

    /// The counts so far.
    pub fn counts(&self) -> RefusalCounts {
        RefusalCounts {
            sends: self.sends.get(),
            notifies: self.notifies.get(),
        }
    }
}

/// Number of subscribers currently connected to topic `T`.
pub fn subscriber_count<T: Topic>(node: &Node<Ipc>) -> Result<usize, IpcError> {
    Ok(T::service(node)?.dynamic_config().number_of_subscribers())
}

/// Most notifiers and most listeners of one event: every process of a set and a probe.
const EVENT_PORTS: usize = 8;

/// An event notifier on `service` (e.g. [`topics::COMMAND_READY`]).
pub fn notifier(node: &Node<Ipc>, service: &'static str) -> Result<Notify, IpcError> {
    let e = service_err(service);
    let name = ServiceName::new(service).map_err(|x| e(cause(x)))?;
    node.service_builder(&name)
        .event()
        .max_notifiers(EVENT_PORTS)
        .max_listeners(EVENT_PORTS)
        .open_or_create()
        .map_err(|x| e(cause(x)))?
        .notifier_builder()
        .create()
        .map_err(|x| IpcError::Port {
            port: "notifier",
            service,
            source: cause(x),
        })
}

/// An event listener on `service`.
pub fn listener(
    node: &Node<Ipc>,
    service: &'static str,
) -> Result<iceoryx2::port::listener::Listener<Ipc>, IpcError> {
    let e = service_err(service);
    let name = ServiceName::new(service).map_err(|x| e(cause(x)))?;
    node.service_builder(&name)
        .event()
        .max_notifiers(EVENT_PORTS)
        .max_listeners(EVENT_PORTS)
        .open_or_create()
        .map_err(|x| e(cause(x)))?
        .listener_builder()
        .create()
        .map_err(|x| IpcError::Port {
            port: "listener",
            service,
            source: cause(x),
        })
}

/// An event listener waited on with `ppoll` on its socket: hrtimer precision, where the
/// listener's own `timed_wait` is a socket receive timeout that the kernel rounds up to
/// jiffies (a 5 ms watchdog then trips after ≈ 10 ms on a 250 Hz kernel).
pub struct Wake {
    listener: iceoryx2::port::listener::Listener<Ipc>,
    fd: i32,
}

impl Wake {
    /// A listener on `service` (e.g. [`topics::COMMAND_READY`]).
    pub fn open(node: &Node<Ipc>, service: &'static str) -> Result<Self, IpcError> {
        let listener = listener(node, service)?;
        // SAFETY: the descriptor stays valid as long as the listener, which this struct owns;
        // it is only polled, never closed or read through this copy.
        let fd = unsafe { listener.file_descriptor().native_handle() };
        Ok(Self { listener, fd })
    }

    /// Sleeps until the event is notified or `timeout` passes, then drains it. `true` when
    /// it was notified (which says nothing about what the payload topic holds: check it).
    #[inline]
    pub fn wait(&self, timeout: std::time::Duration) -> bool {
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        let mut pfd = libc::pollfd {
            fd: self.fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid, writable pollfd; a valid timespec; no signal mask (null).
        let rc = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if rc > 0 {
            let _ = self.listener.try_wait(|_| {});
        }
        rc > 0
    }
}

/// Removes what a finished run leaves under `prefix`: the resources of dead nodes and, once
/// no node under the prefix is alive, the prefix's remaining files in `/dev/shm`. Returns the
/// number of files removed. Call only when every process of the run has exited.
pub fn remove_run_files(prefix: &str) -> Result<usize, IpcError> {
    cleanup_dead_nodes(prefix)?;
    let cfg = config(prefix)?;
    let mut alive = 0usize;
    Node::<Ipc>::list(&cfg, |state| {
        if matches!(state, NodeState::Alive(_)) {
            alive += 1;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::Node {
        name: "<list>".into(),
        source: cause(e),
    })?;
    if alive > 0 {
        return Ok(0);
    }
    let mut removed = 0;
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(prefix)
                && std::fs::remove_file(entry.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    Ok(removed)
}

/// The run prefix a shared-memory file name starts with, and the supervisor's pid in it:
/// `bl<pid>t<trial>g<n>_` (processes of one trial) or `bl<pid>s<set>g<n>_` (processes of a
/// set), as `bilateral` names them.
pub fn run_prefix_of(file_name: &str) -> Option<(&str, u32)> {
    let rest = file_name.strip_prefix("bl")?;
    let digits = |s: &str| s.len() - s.trim_start_matches(|c: char| c.is_ascii_digit()).len();
    let n = digits(rest);
    let pid: u32 = rest[..n].parse().ok()?;
    let rest = &rest[n..];
    let rest = rest.strip_prefix('t').or_else(|| rest.strip_prefix('s'))?;
    let m = digits(rest);
    let rest = rest[m..].strip_prefix('g').filter(|_| m > 0)?;
    let k = digits(rest);
    if k == 0 {
        return None;
    }
    // The random part of [`run_prefix`] (absent from the prefixes of earlier versions).
    let after = &rest[k..];
    let random = after.strip_prefix('r').map_or(0, |r| {
        1 + r.len() - r.trim_start_matches(|c: char| c.is_ascii_hexdigit()).len()
    });
    if !after[random..].starts_with('_') {
        return None;
    }
    let len = file_name.len() - after.len() + random + 1;
    Some((&file_name[..len], pid))
}

/// The run prefixes in /dev/shm whose supervisor is no longer alive (a run whose `bilateral`
/// was killed or lost power): each once, sorted.
pub fn dead_run_prefixes() -> Vec<String> {
    let mut found: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|entries| {
            entries
                .flatten()
                .filter_map(|e| {
                    let name = e.file_name().to_string_lossy().to_string();
                    let (prefix, pid) = run_prefix_of(&name)?;
                    let alive = std::path::Path::new(&format!("/proc/{pid}")).exists();
                    (!alive).then(|| prefix.to_string())
                })
                .collect()
        })
        .unwrap_or_default();
    found.sort();
    found.dedup();
    found
}

#[cfg(test)]
mod run_prefix_tests {
    use super::run_prefix_of;

    #[test]
    fn run_prefixes_are_read_from_file_names() {
        assert_eq!(
            run_prefix_of("bl1234t0g0_iox2_abc"),
            Some(("bl1234t0g0_", 1234))
        );
        assert_eq!(
            run_prefix_of("bl77s3g100012_x"),
            Some(("bl77s3g100012_", 77))
        );
        assert_eq!(
            run_prefix_of("bl77s3g0r0a1b2c3d4e5f_iox2_x"),
            Some(("bl77s3g0r0a1b2c3d4e5f_", 77))
        );
        for other in [
            "bilateral_iox2",
            "bl12x0g0_",
            "bl12t0g_",
            "bl12t0g0",
            "blt0g0_",
            "iox2_bl1t0g0_",
            "bl1t0g0rxyz_",
        ] {
            assert_eq!(run_prefix_of(other), None, "{other}");
        }
    }
}

#[cfg(test)]
mod inspection_config_tests {
    use super::*;

    #[test]
    fn the_private_root_is_refused_when_another_user_could_have_planted_it() {
        use std::os::unix::fs::PermissionsExt;
        // SAFETY: no preconditions.
        let uid = unsafe { libc::geteuid() };
        let base = std::env::temp_dir().join(format!("bilateral-root-{}", std::process::id()));
        std::fs::create_dir_all(&base).unwrap();
        let fresh = base.join("fresh");
        private_dir(&fresh, uid).unwrap();
        let mode = std::fs::metadata(&fresh).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700, "made private");
        private_dir(&fresh, uid).unwrap();
        let open = base.join("open");
        std::fs::create_dir(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = private_dir(&open, uid).unwrap_err().to_string();
        assert!(e.contains("others may write") && e.contains("777"), "{e}");
        let link = base.join("link");
        std::os::unix::fs::symlink(&fresh, &link).unwrap();
        let e = private_dir(&link, uid).unwrap_err().to_string();
        assert!(e.contains("not a folder"), "{e}");
        let e = private_dir(&fresh, uid + 1).unwrap_err().to_string();
        assert!(
            e.contains(&format!("belongs to uid {uid}")) && e.contains("another user"),
            "{e}"
        );
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn run_prefixes_are_unguessable_and_parse_back() {
        let a = run_prefix(RunScope::Set, 3, 0).unwrap();
        let b = run_prefix(RunScope::Set, 3, 0).unwrap();
        assert_ne!(a, b, "48 random bits each");
        let pid = std::process::id();
        assert!(
            a.starts_with(&format!("bl{pid}s3g0r")) && a.ends_with('_'),
            "{a}"
        );
        let file = format!("{a}iox2_0123.node");
        assert_eq!(run_prefix_of(&file), Some((a.as_str(), pid)));
        assert!(FileName::new(a.as_bytes()).is_ok());
    }

    #[test]
    fn the_file_for_iox2_loads_as_the_runs_own_config() {
        let dir = std::env::temp_dir().join(format!("bilateral-iox2-{}", std::process::id()));
        let path = write_inspection_config(&dir, "bl42s1g0_").unwrap();
        assert_eq!(path, dir.join("config/iceoryx2.toml"));
        let file = FilePath::new(path.to_str().unwrap().as_bytes()).unwrap();
        let loaded = Config::from_file(&file).unwrap();
        assert_eq!(
            loaded,
            config("bl42s1g0_").unwrap(),
            "every key, not only the prefix"
        );
        assert_eq!(loaded.global.prefix.as_bytes(), b"bl42s1g0_");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
