//! iceoryx2 for every process: the set-up (a node under a run-specific prefix, the services of
//! [`topics`](crate::topics) with their fixed quality of service, cleanup), which allocates and
//! runs before a loop starts, and the few per-cycle operations every loop shares, which do not
//! allocate: [`send`] and [`receive`] by value, [`newest`] (drain to the newest sample),
//! [`wait_next`] (the next message, or termination, or a timeout) and [`Refusals`] (what
//! iceoryx2 refused, counted for the end-of-run report).

use crate::msg::{
    BilateralState, ControlEvent, ModelCommand, MotorCommand, SensorSample, WorldSample,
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
        None => Config::default(),
    };
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| IpcError::Prefix {
        prefix: prefix.to_string(),
        source: cause(e),
    })?;
    Ok(config)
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
    NodeBuilder::new()
        .name(&node_name)
        .config(&config(prefix)?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| err(cause(e)))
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
    safe_overflow: bool,
    publishers: usize,
) -> Result<PubSubFactory<Ipc, T, ()>, IpcError> {
    let e = service_err(service);
    let name = ServiceName::new(service).map_err(|x| e(cause(x)))?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .subscriber_max_buffer_size(buffer)
        .history_size(0)
        .enable_safe_overflow(safe_overflow)
        .max_publishers(publishers)
        .max_subscribers(topics::MAX_SUBSCRIBERS)
        .max_nodes(8)
        .open_or_create()
        .map_err(|x| e(cause(x)))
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

    /// The service's port factory.
    fn service(node: &Node<Ipc>) -> Result<PubSubFactory<Ipc, Self, ()>, IpcError> {
        pubsub::<Self>(
            node,
            Self::NAME,
            Self::BUFFER,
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
            .create()
            .map_err(|x| IpcError::Port {
                port: "publisher",
                service: Self::NAME,
                source: cause(x),
            })
    }

    /// A subscriber with the topic's buffer.
    fn subscriber(node: &Node<Ipc>) -> Result<Sub<Self>, IpcError> {
        Self::service(node)?
            .subscriber_builder()
            .buffer_size(Self::BUFFER)
            .create()
            .map_err(|x| IpcError::Port {
                port: "subscriber",
                service: Self::NAME,
                source: cause(x),
            })
    }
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
impl Topic for WorldSample {
    const NAME: &'static str = topics::WORLD;
    const BUFFER: usize = topics::RECORDED_BUFFER;
    const SAFE_OVERFLOW: bool = false;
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
    match publisher.loan_uninit() {
        Ok(sample) => sample.write_payload(value).send().is_ok(),
        Err(_) => false,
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

/// An event notifier on `service` (e.g. [`topics::COMMAND_READY`]).
pub fn notifier(node: &Node<Ipc>, service: &'static str) -> Result<Notify, IpcError> {
    let e = service_err(service);
    let name = ServiceName::new(service).map_err(|x| e(cause(x)))?;
    node.service_builder(&name)
        .event()
        .max_notifiers(4)
        .max_listeners(4)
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
        .max_notifiers(4)
        .max_listeners(4)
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
    if k == 0 || !rest[k..].starts_with('_') {
        return None;
    }
    let len = file_name.len() - rest.len() + k + 1;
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
        for other in [
            "bilateral_iox2",
            "bl12x0g0_",
            "bl12t0g_",
            "bl12t0g0",
            "blt0g0_",
            "iox2_bl1t0g0_",
        ] {
            assert_eq!(run_prefix_of(other), None, "{other}");
        }
    }
}
