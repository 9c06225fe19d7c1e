//! Process plumbing every service shares: termination signals, readiness notification, the
//! systemd watchdog, logs.

use std::io::{IsTerminal, Write};
use std::os::unix::net::UnixDatagram;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::OnceLock;

static TERMINATE: AtomicBool = AtomicBool::new(false);

extern "C" fn on_terminate(_: libc::c_int) {
    TERMINATE.store(true, Ordering::Relaxed);
}

/// Environment variable the supervisor sets in every child it starts: its own pid.
pub const SUPERVISOR_PID_ENV: &str = "BILATERAL_SUPERVISOR_PID";

/// Installs SIGINT/SIGTERM handlers that only set a flag (async-signal-safe); loops poll
/// [`termination_requested`] and stop in order.
///
/// A process started by the supervisor (it finds [`SUPERVISOR_PID_ENV`]) also asks the kernel
/// for SIGTERM when its parent dies (`PR_SET_PDEATHSIG`), so a `kill -9` of the supervisor
/// makes every child take its ordered, safe path at once (hardware: zero torque, controller:
/// stop, recorder: close its file) instead of driving the robot on as an orphan. A parent that
/// died before the request is caught by comparing the parent's pid.
pub fn install_termination_handler() -> std::io::Result<()> {
    use nix::sys::signal::{sigaction, SaFlags, SigAction, SigHandler, SigSet, Signal};
    let action = SigAction::new(
        SigHandler::Handler(on_terminate),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe { sigaction(sig, &action) }.map_err(std::io::Error::from)?;
    }
    if let Some(supervisor) = std::env::var(SUPERVISOR_PID_ENV)
        .ok()
        .and_then(|p| p.parse::<i32>().ok())
    {
        nix::sys::prctl::set_pdeathsig(Signal::SIGTERM).map_err(std::io::Error::from)?;
        if nix::unistd::getppid().as_raw() != supervisor {
            // The supervisor died between our start and the request.
            TERMINATE.store(true, Ordering::Relaxed);
        }
    }
    Ok(())
}

/// Whether SIGINT or SIGTERM arrived.
#[inline]
pub fn termination_requested() -> bool {
    TERMINATE.load(Ordering::Relaxed)
}

/// The line a service prints on stdout once its ports exist; the supervisor waits for it
/// before starting the next process (the same role as systemd's READY=1).
pub const READY_LINE: &str = "READY";

/// Exit status of a process whose files could not be written because the disk is full
/// (ENOSPC's number). Its log is usually on the same full disk, so the status is what carries
/// the reason to the supervisor.
pub const EXIT_NO_SPACE: u8 = 28;

/// Exit status of a recorder whose subscriber iceoryx2 never connected to its publisher while
/// the other recorded stream came in full (EX_TEMPFAIL's number): nothing was wrong with the
/// trial, and the same trial through fresh processes records what it should
/// ([`UNCONNECTED_REASON`]; docs/status.md).
pub const EXIT_UNCONNECTED: u8 = 75;

/// [`exit_reason`] of [`EXIT_UNCONNECTED`]. iceoryx2 0.10 at times does not tell a port about
/// a counterpart created after it (eclipse-iceoryx/iceoryx2#129) and retries only when the
/// list of counterparts changes again.
pub const UNCONNECTED_REASON: &str =
    "iceoryx2 never connected a recorder subscriber to its publisher (eclipse-iceoryx/iceoryx2#129)";

/// What an exit status of ours means, where it means more than "failed".
pub fn exit_reason(code: i32) -> Option<&'static str> {
    if code == i32::from(EXIT_NO_SPACE) {
        Some("no space left on the device: its files could not be written")
    } else if code == i32::from(EXIT_UNCONNECTED) {
        Some(UNCONNECTED_REASON)
    } else {
        None
    }
}

/// Whether an exit status in words (`describe_exit` of the supervisor) is
/// [`EXIT_UNCONNECTED`]'s.
pub fn status_means_unconnected(status: &str) -> bool {
    status.contains(UNCONNECTED_REASON)
}

/// The exit status for a failure: [`EXIT_NO_SPACE`] when any error in `e`'s chain is the
/// disk being full, else 1.
pub fn failure_exit_code(e: &(dyn std::error::Error + 'static)) -> u8 {
    let mut next = Some(e);
    while let Some(err) = next {
        if let Some(io) = err.downcast_ref::<std::io::Error>() {
            if io.kind() == std::io::ErrorKind::StorageFull
                || io.raw_os_error() == Some(libc::ENOSPC)
            {
                return EXIT_NO_SPACE;
            }
        }
        next = err.source();
    }
    1
}

/// Tells the parent (and systemd, if `NOTIFY_SOCKET` is set) that this process is ready.
pub fn notify_ready() {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{READY_LINE}");
    let _ = out.flush();
    sd_notify("READY=1");
    init_watchdog();
    watchdog_ping();
}

/// Sends `state` to systemd's notification socket if there is one (Type=notify, watchdog).
pub fn sd_notify(state: &str) {
    let Ok(path) = std::env::var("NOTIFY_SOCKET") else {
        return;
    };
    let Ok(sock) = std::os::unix::net::UnixDatagram::unbound() else {
        return;
    };
    if let Some(abstract_name) = path.strip_prefix('@') {
        use std::os::linux::net::SocketAddrExt;
        if let Ok(addr) = std::os::unix::net::SocketAddr::from_abstract_name(abstract_name) {
            let _ = sock.send_to_addr(state.as_bytes(), &addr);
        }
    } else {
        let _ = sock.send_to(state.as_bytes(), path);
    }
}

/// systemd's watchdog as set up for this process: the notification socket connected once at
/// start-up, and the ping interval (half of `WATCHDOG_USEC`).
struct Watchdog {
    socket: UnixDatagram,
    interval_ns: u64,
    last_ns: AtomicU64,
}

static WATCHDOG: OnceLock<Option<Watchdog>> = OnceLock::new();

fn connect_watchdog() -> Option<Watchdog> {
    let usec: u64 = std::env::var("WATCHDOG_USEC").ok()?.parse().ok()?;
    if let Ok(pid) = std::env::var("WATCHDOG_PID") {
        if pid.parse::<u32>().ok()? != std::process::id() {
            return None;
        }
    }
    let path = std::env::var("NOTIFY_SOCKET").ok()?;
    let socket = UnixDatagram::unbound().ok()?;
    if let Some(abstract_name) = path.strip_prefix('@') {
        use std::os::linux::net::SocketAddrExt;
        let addr = std::os::unix::net::SocketAddr::from_abstract_name(abstract_name).ok()?;
        socket.connect_addr(&addr).ok()?;
    } else {
        socket.connect(path).ok()?;
    }
    socket.set_nonblocking(true).ok()?;
    Some(Watchdog {
        socket,
        interval_ns: usec * 1000 / 2,
        last_ns: AtomicU64::new(0),
    })
}

/// Connects to systemd's watchdog if the unit has `WatchdogSec=` (call once at start-up; it
/// allocates). Returns whether a watchdog is active.
pub fn init_watchdog() -> bool {
    WATCHDOG.get_or_init(connect_watchdog).is_some()
}

/// Tells systemd this process's loop is alive, at most once per half watchdog period. Called
/// from the loops themselves, so a hung loop stops the pings and systemd restarts the process.
/// Allocation-free and non-blocking (one datagram every half period); a no-op without systemd.
#[inline]
pub fn watchdog_ping() {
    let Some(Some(w)) = WATCHDOG.get() else {
        return;
    };
    let now = crate::time::monotonic_ns();
    if now.saturating_sub(w.last_ns.load(Ordering::Relaxed)) >= w.interval_ns {
        w.last_ns.store(now, Ordering::Relaxed);
        let _ = w.socket.send(b"WATCHDOG=1");
    }
}

/// Logs to stderr with `RUST_LOG`-style filtering (default `info`), so stdout stays free for
/// the readiness line.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .try_init();
}
