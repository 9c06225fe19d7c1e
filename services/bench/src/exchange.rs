//! Section 1: the sensor → controller → command exchange of the real 72-byte messages between
//! two processes, over iceoryx2 as the system uses it (busy-poll with `Backoff` as in lockstep;
//! in realtime, event-notified, and phased: spinning for the time a phased command takes
//! before sleeping on the event) and over a Unix datagram socket and a pipe. The bench binary
//! re-executes itself as the echo server (`--echo-server KIND`), which plays the controller:
//! it answers each sample with a command stamped with its receive and send times.

use crate::stats::{Lat, Pct};
use crate::wire::{self, SIZE};
use anyhow::{bail, Context};
use shared::ipc::{
    self, Delivery, HandoffReader, HandoffWriter, Ipc, Notify, Pub, Sub, Topic, Wake,
};
use shared::msg::{MotorCommand, SensorSample};
use shared::time::{monotonic_ns, Backoff};
use shared::topics;
use std::io::{Read, Write};
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::Duration;

/// How long the phased wait spins before it sleeps on the event: the hardware's spin window
/// around the tick its command is due after (an echo has no tick: the window starts with the
/// wait, as the command is due at once).
pub const PHASED_SPIN: Duration = Duration::from_nanos(
    driver_kit::options::COMMAND_SPIN_EARLY_NS + driver_kit::options::COMMAND_SPIN_MARGIN_NS,
);

/// Longest wait for one reply before the exchange counts it as lost.
const REPLY_TIMEOUT: Duration = Duration::from_secs(1);

/// A transport under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// iceoryx2 blackboard entries, one per direction, both sides polling with `Backoff`: the
    /// lockstep handoff (`shared::ipc::handoff`).
    IoxHandoff,
    /// iceoryx2 publish/subscribe, both sides polling with `Backoff` (lockstep's wait before
    /// the handoff).
    IoxPoll,
    /// iceoryx2 publish/subscribe plus an event per message, both sides blocking on the event
    /// (how the realtime hardware waits for a command with `--phase-lead-us 0`).
    IoxEvent,
    /// The same, both sides spinning on the topic for [`PHASED_SPIN`] before blocking on the
    /// event (how the realtime hardware waits with its default phase lead: its read comes
    /// just before the controller's tick, so the command is due within the spin).
    IoxPhased,
    /// Unix datagram socket, blocking `recv`.
    Uds,
    /// Unix datagram socket, non-blocking, polled with the same `Backoff`.
    UdsSpin,
    /// A pair of pipes (the child's stdin and stdout), blocking reads.
    Pipe,
}

impl Kind {
    /// Every kind, ours first.
    pub const ALL: [Kind; 7] = [
        Kind::IoxHandoff,
        Kind::IoxPoll,
        Kind::IoxEvent,
        Kind::IoxPhased,
        Kind::Uds,
        Kind::UdsSpin,
        Kind::Pipe,
    ];

    /// Name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::IoxHandoff => "iox-handoff",
            Kind::IoxPoll => "iox-poll",
            Kind::IoxEvent => "iox-event",
            Kind::IoxPhased => "iox-phased",
            Kind::Uds => "uds",
            Kind::UdsSpin => "uds-spin",
            Kind::Pipe => "pipe",
        }
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> anyhow::Result<Self> {
        Self::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .with_context(|| format!("unknown transport {s:?}"))
    }
}

/// Pins the calling thread to `cpu`; returns the previous mask to restore.
pub fn pin(cpu: usize) -> anyhow::Result<nix::sched::CpuSet> {
    use nix::sched::{sched_getaffinity, sched_setaffinity, CpuSet};
    let me = nix::unistd::Pid::from_raw(0);
    let old = sched_getaffinity(me)?;
    let mut set = CpuSet::new();
    set.set(cpu)?;
    sched_setaffinity(me, &set).with_context(|| format!("pinning to core {cpu}"))?;
    Ok(old)
}

/// Restores a mask returned by [`pin`].
pub fn unpin(old: &nix::sched::CpuSet) {
    let _ = nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), old);
}

// One value per process for the whole run: the size difference of the variants costs nothing.
#[allow(clippy::large_enum_variant)]
enum End {
    Iox {
        sensor_pub: Option<Pub<SensorSample>>,
        sensor_sub: Option<Sub<SensorSample>>,
        cmd_pub: Option<Pub<MotorCommand>>,
        cmd_sub: Option<Sub<MotorCommand>>,
        notify: Option<Notify>,
        listen: Option<Wake>,
        spin: Duration,
        _node: iceoryx2::node::Node<Ipc>,
    },
    Handoff {
        sensor_w: Option<HandoffWriter<SensorSample>>,
        sensor_r: Option<HandoffReader<SensorSample>>,
        cmd_w: Option<HandoffWriter<MotorCommand>>,
        cmd_r: Option<HandoffReader<MotorCommand>>,
        _node: iceoryx2::node::Node<Ipc>,
    },
    Uds {
        sock: UnixDatagram,
        peer: PathBuf,
        connected: bool,
        spin: bool,
    },
    Pipe {
        tx: Box<dyn Write>,
        rx: Box<dyn Read>,
    },
}

impl End {
    fn iox(kind: Kind, prefix: &str, server: bool) -> anyhow::Result<Self> {
        let node = ipc::node(if server { "bench-echo" } else { "bench-client" }, prefix)?;
        let event = matches!(kind, Kind::IoxEvent | Kind::IoxPhased);
        let spin = if kind == Kind::IoxPhased {
            PHASED_SPIN
        } else {
            Duration::ZERO
        };
        let (notify, listen) = match (event, server) {
            (false, _) => (None, None),
            (true, true) => (
                Some(ipc::notifier(&node, topics::COMMAND_READY)?),
                Some(Wake::open(&node, topics::SENSOR_READY)?),
            ),
            (true, false) => (
                Some(ipc::notifier(&node, topics::SENSOR_READY)?),
                Some(Wake::open(&node, topics::COMMAND_READY)?),
            ),
        };
        let d = Delivery::NeverBlock;
        Ok(if server {
            End::Iox {
                sensor_pub: None,
                sensor_sub: Some(SensorSample::subscriber(&node)?),
                cmd_pub: Some(MotorCommand::publisher(&node, d)?),
                cmd_sub: None,
                notify,
                listen,
                spin,
                _node: node,
            }
        } else {
            End::Iox {
                sensor_pub: Some(SensorSample::publisher(&node, d)?),
                sensor_sub: None,
                cmd_pub: None,
                cmd_sub: Some(MotorCommand::subscriber(&node)?),
                notify,
                listen,
                spin,
                _node: node,
            }
        })
    }

    fn handoff(prefix: &str, server: bool) -> anyhow::Result<Self> {
        let node = ipc::node(if server { "bench-echo" } else { "bench-client" }, prefix)?;
        Ok(if server {
            End::Handoff {
                sensor_w: None,
                sensor_r: Some(HandoffReader::open(&node)?),
                cmd_w: Some(HandoffWriter::open(&node)?),
                cmd_r: None,
                _node: node,
            }
        } else {
            End::Handoff {
                sensor_w: Some(HandoffWriter::open(&node)?),
                sensor_r: None,
                cmd_w: None,
                cmd_r: Some(HandoffReader::open(&node)?),
                _node: node,
            }
        })
    }

    fn uds(kind: Kind, dir: &Path, server: bool) -> anyhow::Result<Self> {
        let (me, peer) = if server {
            (dir.join("srv.sock"), dir.join("cli.sock"))
        } else {
            (dir.join("cli.sock"), dir.join("srv.sock"))
        };
        let sock = UnixDatagram::bind(&me).with_context(|| format!("bind {}", me.display()))?;
        let spin = kind == Kind::UdsSpin;
        sock.set_nonblocking(spin)?;
        if !server {
            sock.connect(&peer)?;
        }
        Ok(End::Uds {
            sock,
            peer,
            connected: !server,
            spin,
        })
    }

    fn send_bytes(&mut self, buf: &[u8; SIZE]) -> anyhow::Result<()> {
        match self {
            End::Uds {
                sock,
                peer,
                connected,
                ..
            } => {
                if !*connected {
                    sock.connect(&*peer)?;
                    *connected = true;
                }
                sock.send(buf)?;
            }
            End::Pipe { tx, .. } => {
                tx.write_all(buf)?;
                tx.flush()?;
            }
            End::Iox { .. } | End::Handoff { .. } => unreachable!("iceoryx2 sends structs"),
        }
        Ok(())
    }

    fn recv_bytes(&mut self, buf: &mut [u8; SIZE], timeout: Duration) -> anyhow::Result<bool> {
        match self {
            End::Uds { sock, spin, .. } => {
                if *spin {
                    let got = Backoff::wait_for(timeout, || sock.recv(buf).ok());
                    Ok(got == Some(SIZE))
                } else {
                    sock.set_read_timeout(Some(timeout))?;
                    Ok(matches!(sock.recv(buf), Ok(SIZE)))
                }
            }
            End::Pipe { rx, .. } => {
                rx.read_exact(buf)?;
                Ok(true)
            }
            End::Iox { .. } | End::Handoff { .. } => unreachable!("iceoryx2 receives structs"),
        }
    }

    fn send_sensor(&mut self, s: &SensorSample) -> anyhow::Result<()> {
        if let End::Handoff {
            sensor_w: Some(w), ..
        } = self
        {
            w.write(*s);
            return Ok(());
        }
        if let End::Iox {
            sensor_pub: Some(p),
            notify,
            ..
        } = self
        {
            if !ipc::send(p, *s) {
                bail!("iceoryx2 refused a sample");
            }
            if let Some(n) = notify {
                let _ = n.notify();
            }
            return Ok(());
        }
        let mut b = [0u8; SIZE];
        wire::sensor_to(s, &mut b);
        self.send_bytes(&b)
    }

    fn send_command(&mut self, c: &MotorCommand) -> anyhow::Result<()> {
        if let End::Handoff { cmd_w: Some(w), .. } = self {
            w.write(*c);
            return Ok(());
        }
        if let End::Iox {
            cmd_pub: Some(p),
            notify,
            ..
        } = self
        {
            if !ipc::send(p, *c) {
                bail!("iceoryx2 refused a command");
            }
            if let Some(n) = notify {
                let _ = n.notify();
            }
            return Ok(());
        }
        let mut b = [0u8; SIZE];
        wire::command_to(c, &mut b);
        self.send_bytes(&b)
    }

    fn recv_iox<T: Topic>(
        sub: &Sub<T>,
        listen: &Option<Wake>,
        spin: Duration,
        timeout: Duration,
    ) -> Option<T> {
        match listen {
            None => Backoff::wait_for(timeout, || ipc::receive(sub)),
            // The realtime hardware's wait (`driver_kit` `wait_realtime`): check the topic,
            // else ppoll the event's socket until the deadline.
            Some(wake) => {
                let t0 = std::time::Instant::now();
                let spun = monotonic_ns() + spin.as_nanos() as u64;
                if let Some(v) = shared::time::spin_until(spun, || ipc::receive(sub)) {
                    return Some(v);
                }
                loop {
                    if let Some(v) = ipc::receive(sub) {
                        return Some(v);
                    }
                    let left = timeout.checked_sub(t0.elapsed())?;
                    wake.wait(left);
                }
            }
        }
    }

    fn recv_sensor(&mut self, timeout: Duration) -> anyhow::Result<Option<SensorSample>> {
        if let End::Handoff {
            sensor_r: Some(r), ..
        } = self
        {
            return Ok(Backoff::wait_for(timeout, || r.take()));
        }
        if let End::Iox {
            sensor_sub: Some(s),
            listen,
            spin,
            ..
        } = self
        {
            return Ok(Self::recv_iox(s, listen, *spin, timeout));
        }
        let mut b = [0u8; SIZE];
        Ok(self
            .recv_bytes(&mut b, timeout)?
            .then(|| wire::sensor_from(&b)))
    }

    fn recv_command(&mut self, timeout: Duration) -> anyhow::Result<Option<MotorCommand>> {
        if let End::Handoff { cmd_r: Some(r), .. } = self {
            return Ok(Backoff::wait_for(timeout, || r.take()));
        }
        if let End::Iox {
            cmd_sub: Some(s),
            listen,
            spin,
            ..
        } = self
        {
            return Ok(Self::recv_iox(s, listen, *spin, timeout));
        }
        let mut b = [0u8; SIZE];
        Ok(self
            .recv_bytes(&mut b, timeout)?
            .then(|| wire::command_from(&b)))
    }
}

/// The child process: answers every sample until one carries `FLAG_LAST`.
pub fn serve(kind: Kind, dir: &Path, prefix: &str, cpu: Option<usize>) -> anyhow::Result<()> {
    if let Some(c) = cpu {
        pin(c)?;
    }
    let mut end = match kind {
        Kind::IoxHandoff => End::handoff(prefix, true)?,
        Kind::IoxPoll | Kind::IoxEvent | Kind::IoxPhased => End::iox(kind, prefix, true)?,
        Kind::Uds | Kind::UdsSpin => End::uds(kind, dir, true)?,
        Kind::Pipe => End::Pipe {
            tx: Box::new(std::io::stdout()),
            rx: Box::new(std::io::stdin()),
        },
    };
    {
        let mut out = std::io::stdout();
        out.write_all(b"READY\n")?;
        out.flush()?;
    }
    loop {
        let Some(s) = end.recv_sensor(Duration::from_secs(30))? else {
            bail!("no sample for 30 s");
        };
        let received = monotonic_ns();
        let mut c = MotorCommand {
            cycle: s.cycle,
            sensor_timestamp_ns: s.timestamp_ns,
            master_torque_nm: [-s.master_theta_rad[0], 0.0, 0.0],
            slave_torque_nm: [received as f64, 0.0, 0.0],
            ..MotorCommand::default()
        };
        c.slave_torque_nm[1] = monotonic_ns() as f64;
        end.send_command(&c)?;
        if s.flags & SensorSample::FLAG_LAST != 0 {
            return Ok(());
        }
    }
}

/// What one exchange measured.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Measured {
    /// Sample sent → command received, µs.
    pub round_trip: Pct,
    /// Sample sent → received by the other process, µs.
    pub one_way: Pct,
    /// Command sent → received back, µs.
    pub one_way_back: Pct,
    /// Exchanges without a reply within 1 s.
    pub lost: u64,
}

fn spawn(kind: Kind, dir: &Path, prefix: &str, cpu: Option<usize>) -> anyhow::Result<Child> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(["--echo-server", kind.as_str(), "--prefix", prefix])
        .arg("--dir")
        .arg(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped());
    if let Some(c) = cpu {
        cmd.args(["--cpu", &c.to_string()]);
    }
    let mut child = cmd.spawn().context("spawning the echo server")?;
    let mut ready = [0u8; 6];
    child
        .stdout
        .as_mut()
        .context("child stdout")?
        .read_exact(&mut ready)?;
    if &ready != b"READY\n" {
        bail!("echo server said {:?}", String::from_utf8_lossy(&ready));
    }
    Ok(child)
}

/// Runs `warm_up + n` exchanges of `kind` with a fresh echo server; `pinned` puts this thread on
/// core 0 and the server on core 1.
pub fn measure(kind: Kind, n: u64, warm_up: u64, pinned: bool) -> anyhow::Result<Measured> {
    let dir = tempfile::tempdir()?;
    let prefix = format!(
        "bench{}{}_",
        std::process::id(),
        kind.as_str().replace('-', "")
    );
    let mut child = spawn(kind, dir.path(), &prefix, pinned.then_some(1))?;
    let restore = if pinned { Some(pin(0)?) } else { None };
    let result = (|| {
        let mut end = match kind {
            Kind::IoxHandoff => End::handoff(&prefix, false)?,
            Kind::IoxPoll | Kind::IoxEvent | Kind::IoxPhased => End::iox(kind, &prefix, false)?,
            Kind::Uds | Kind::UdsSpin => End::uds(kind, dir.path(), false)?,
            Kind::Pipe => {
                let tx: ChildStdin = child.stdin.take().context("stdin")?;
                let rx: ChildStdout = child.stdout.take().context("stdout")?;
                End::Pipe {
                    tx: Box::new(tx),
                    rx: Box::new(rx),
                }
            }
        };
        let (mut rt, mut out, mut back) = (Lat::new(), Lat::new(), Lat::new());
        let mut lost = 0;
        let total = warm_up + n;
        for i in 0..=total {
            let t0 = monotonic_ns();
            let s = SensorSample {
                cycle: i,
                timestamp_ns: t0,
                master_theta_rad: [0.1, 0.2, 0.3],
                flags: if i == total {
                    SensorSample::FLAG_LAST
                } else {
                    0
                },
                ..SensorSample::default()
            };
            end.send_sensor(&s)?;
            let reply = loop {
                match end.recv_command(REPLY_TIMEOUT)? {
                    Some(c) if c.cycle == i => break Some(c),
                    Some(_) => continue,
                    None => break None,
                }
            };
            let t3 = monotonic_ns();
            let Some(c) = reply else {
                lost += 1;
                continue;
            };
            if i >= warm_up && i < total {
                rt.record(t3 - t0);
                out.record((c.slave_torque_nm[0] as u64).saturating_sub(t0));
                back.record(t3.saturating_sub(c.slave_torque_nm[1] as u64));
            }
        }
        Ok(Measured {
            round_trip: rt.pct(),
            one_way: out.pct(),
            one_way_back: back.pct(),
            lost,
        })
    })();
    if let Some(old) = restore {
        unpin(&old);
    }
    if result.is_err() {
        let _ = child.kill();
    }
    let _ = child.wait();
    let _ = ipc::remove_run_files(&prefix);
    result
}

/// A flag on a cache line of its own.
#[repr(align(128))]
struct Flag(std::sync::atomic::AtomicU64);

/// The floor under any cross-core exchange on this machine: `n` round trips between this thread
/// (core 0 when `pinned`) and a second one (core 1), one atomic store and spin each way, no
/// transport at all. What iceoryx2's lockstep handoff costs beyond it is the transport's.
pub fn cross_core_floor(n: u64, warm_up: u64, pinned: bool) -> anyhow::Result<Pct> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let (ping, pong) = (Arc::new(Flag(0.into())), Arc::new(Flag(0.into())));
    let echo_failed = Arc::new(AtomicBool::new(false));
    let total = warm_up + n;
    // This thread is pinned before the echo starts; an echo that cannot pin itself says so
    // and stops, rather than spinning on this thread's core.
    let restore = if pinned { Some(pin(0)?) } else { None };
    let echo = {
        let (ping, pong, failed) = (ping.clone(), pong.clone(), echo_failed.clone());
        std::thread::spawn(move || -> anyhow::Result<()> {
            if pinned {
                if let Err(e) = pin(1) {
                    failed.store(true, Ordering::Release);
                    return Err(e);
                }
            }
            for i in 1..=total {
                while ping.0.load(Ordering::Acquire) != i {
                    std::hint::spin_loop();
                }
                pong.0.store(i, Ordering::Release);
            }
            Ok(())
        })
    };
    let mut rt = Lat::new();
    'exchanges: for i in 1..=total {
        let t0 = monotonic_ns();
        ping.0.store(i, Ordering::Release);
        while pong.0.load(Ordering::Acquire) != i {
            if echo_failed.load(Ordering::Acquire) {
                break 'exchanges;
            }
            std::hint::spin_loop();
        }
        if i > warm_up {
            rt.record(monotonic_ns() - t0);
        }
    }
    if let Some(old) = restore {
        unpin(&old);
    }
    echo.join()
        .map_err(|_| anyhow::anyhow!("the echo thread panicked"))?
        .context("pinning the echo thread to core 1")?;
    Ok(rt.pct())
}
