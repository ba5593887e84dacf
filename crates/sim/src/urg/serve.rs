//! Real-time runners: an [`UrgEmulator`] served on a pseudo-terminal (as a USB or RS-232 URG
//! appears) or on TCP (as Ethernet URGs do, port 10940, one client at a time), each on its own
//! thread, with a [`Runner`] handle to query counters, unplug and replug, and stop.
//!
//! The loop is the same for both: poll the emulator at the host time, write what is due, then
//! wait for the host's bytes until the emulator's next due time (at most [`TICK`], so stop and
//! unplug take effect promptly), feed them and write the replies.
//!
//! Unplug closes the device: the pty goes away with its stable link (as a USB device's node
//! does) and reopens behind the same link on replug; the TCP listener closes (connections are
//! refused) and reopens on the same port.

use scanrig_core::clock::TimeSource;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::counters::{Counters, ScanRecord};
use super::emulator::{LinkState, UrgEmulator};
use crate::pty::Pty;

/// Longest wait between two looks at the stop flag and the link.
pub const TICK: Duration = Duration::from_millis(5);
/// The port Ethernet URGs listen on.
pub const DEFAULT_TCP_PORT: u16 = 10940;
/// A client that does not read for this long is dropped.
const TCP_WRITE_TIMEOUT: Duration = Duration::from_secs(1);

/// The host clock the emulator runs on: it must be the one the emulator was created with
/// (its power-on time). The recorder's [`scanrig_core::clock::HostClock`] in end-to-end tests.
pub type HostClock = Arc<dyn TimeSource>;

/// Why a runner could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServeError {
    #[error("cannot open a pseudo-terminal{}: {source}", link_text(.link))]
    Pty {
        link: Option<PathBuf>,
        source: io::Error,
    },
    #[error("cannot listen on {addr}: {source}")]
    Bind { addr: SocketAddr, source: io::Error },
    #[error("cannot start the runner thread: {0}")]
    Thread(io::Error),
    #[error("the runner thread panicked")]
    Panicked,
}

fn link_text(link: &Option<PathBuf>) -> String {
    link.as_ref()
        .map(|l| format!(" at {}", l.display()))
        .unwrap_or_default()
}

/// Where a runner serves the emulator.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// The path a driver opens: the stable link if one was asked for, else `/dev/pts/N`.
    Pty(PathBuf),
    Tcp(SocketAddr),
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::Pty(path) => write!(f, "{}", path.display()),
            Endpoint::Tcp(addr) => write!(f, "{addr}"),
        }
    }
}

/// State shared by the runner thread and its handle.
struct Shared {
    emulator: Mutex<UrgEmulator>,
    clock: HostClock,
    stop: AtomicBool,
    /// Whether the device is there (pty open, TCP listening).
    present: AtomicBool,
}

impl Shared {
    fn emulator(&self) -> MutexGuard<'_, UrgEmulator> {
        lock(&self.emulator)
    }

    fn poll(&self) -> Vec<u8> {
        let now = self.clock.now_ns();
        self.emulator().poll(now)
    }

    fn feed(&self, bytes: &[u8]) -> Vec<u8> {
        let now = self.clock.now_ns();
        self.emulator().feed(bytes, now)
    }

    /// How long to wait for input: until the emulator's next due time, at most a tick.
    fn wait(&self) -> Duration {
        let now = self.clock.now_ns();
        let next = self.emulator().next_due_ns();
        next.map_or(TICK, |due| {
            Duration::from_nanos(u64::try_from(due.saturating_sub(now)).unwrap_or(0)).min(TICK)
        })
    }

    fn link_up(&self) -> bool {
        self.emulator().link() == LinkState::Up
    }
}

/// A running emulator; stops its thread when dropped.
pub struct Runner {
    shared: Arc<Shared>,
    endpoint: Arc<Mutex<Endpoint>>,
    /// The pty's slave device, to unblock a write no driver reads (see `wait_until`).
    slave: Arc<Mutex<Option<PathBuf>>>,
    thread: Option<JoinHandle<()>>,
}

impl Runner {
    /// Where a driver connects (a pty served without a link gets a new path on each replug).
    pub fn endpoint(&self) -> Endpoint {
        lock(&self.endpoint).clone()
    }

    pub fn counters(&self) -> Counters {
        self.shared.emulator().counters()
    }

    /// The newest scans sent.
    pub fn scan_log(&self) -> Vec<ScanRecord> {
        self.shared
            .emulator()
            .scan_log()
            .records()
            .copied()
            .collect()
    }

    /// Unplugs the device until [`replug`](Self::replug); returns once it is gone.
    pub fn unplug(&self) {
        self.unplug_until(None);
    }

    /// Unplugs the device; it comes back by itself after `down`.
    pub fn unplug_for(&self, down: Duration) {
        let now = self.shared.clock.now_ns();
        let down_ns = i64::try_from(down.as_nanos()).unwrap_or(i64::MAX);
        self.unplug_until(Some(now.saturating_add(down_ns)));
    }

    fn unplug_until(&self, until_ns: Option<i64>) {
        let now = self.shared.clock.now_ns();
        self.shared.emulator().unplug(now, until_ns);
        self.wait_until(|| !self.shared.present.load(Ordering::Acquire));
    }

    /// Plugs the device back in; returns once it is there.
    pub fn replug(&self) {
        self.shared.emulator().replug();
        self.wait_until(|| self.shared.present.load(Ordering::Acquire));
    }

    /// Stops the runner (the pty and its link go away) and returns the final counters.
    pub fn stop(mut self) -> Result<Counters, ServeError> {
        self.shutdown()?;
        Ok(self.counters())
    }

    fn shutdown(&mut self) -> Result<(), ServeError> {
        let Some(thread) = self.thread.take() else {
            return Ok(());
        };
        self.shared.stop.store(true, Ordering::Release);
        self.wait_until(|| thread.is_finished());
        thread.join().map_err(|_| ServeError::Panicked)
    }

    /// Waits for `done`. A pty runner can be stuck writing to a terminal nobody reads (the
    /// kernel buffer is full); after a grace period its input queue is flushed, as a reader
    /// would, so it gets on. Those bytes were bound to be lost with the device anyway.
    fn wait_until(&self, done: impl Fn() -> bool) {
        let grace = Instant::now() + 20 * TICK;
        while !done() {
            if self.thread.as_ref().is_some_and(|t| t.is_finished()) {
                return;
            }
            if Instant::now() > grace
                && let Some(slave) = lock(&self.slave).as_deref()
            {
                flush_unread(slave);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

impl Drop for Runner {
    fn drop(&mut self) {
        if let Err(error) = self.shutdown() {
            tracing::error!(%error, "URG emulator runner");
        }
    }
}

/// A panic elsewhere while holding the lock leaves usable data: take it.
fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Discards what the emulator wrote to the pty that no driver has read.
fn flush_unread(slave: &Path) {
    use nix::fcntl::OFlag;
    use nix::sys::termios::{FlushArg, tcflush};
    use std::os::unix::fs::OpenOptionsExt;
    let flags = (OFlag::O_NOCTTY | OFlag::O_NONBLOCK).bits();
    if let Ok(file) = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(flags)
        .open(slave)
        && let Err(error) = tcflush(&file, FlushArg::TCIFLUSH)
    {
        tracing::debug!(%error, "flushing the pty");
    }
}

/// The runner thread's body: the shared state, the endpoint it may update (a reopened pty),
/// and the slave path it keeps current.
type Body = Box<dyn FnOnce(Arc<Shared>, Arc<Mutex<Endpoint>>, Arc<Mutex<Option<PathBuf>>>) + Send>;

fn start(
    emulator: UrgEmulator,
    clock: HostClock,
    endpoint: Endpoint,
    slave: Option<PathBuf>,
    name: &str,
    body: Body,
) -> Result<Runner, ServeError> {
    let shared = Arc::new(Shared {
        emulator: Mutex::new(emulator),
        clock,
        stop: AtomicBool::new(false),
        present: AtomicBool::new(true),
    });
    let endpoint = Arc::new(Mutex::new(endpoint));
    let slave = Arc::new(Mutex::new(slave));
    let thread = {
        let (shared, endpoint, slave) = (shared.clone(), endpoint.clone(), slave.clone());
        std::thread::Builder::new()
            .name(name.into())
            .spawn(move || body(shared, endpoint, slave))
            .map_err(ServeError::Thread)?
    };
    Ok(Runner {
        shared,
        endpoint,
        slave,
        thread: Some(thread),
    })
}

/// Serves `emulator` on a pseudo-terminal, reachable at the symlink `link` if given. The
/// emulator must have been created at `clock.now_ns()`.
pub fn serve_pty(
    emulator: UrgEmulator,
    clock: HostClock,
    link: Option<&Path>,
) -> Result<Runner, ServeError> {
    let link = link.map(Path::to_path_buf);
    let pty = open_pty(link.as_deref())?;
    let endpoint = Endpoint::Pty(pty.path().to_path_buf());
    let slave = Some(pty.slave_path().to_path_buf());
    start(
        emulator,
        clock,
        endpoint,
        slave,
        "urg-emulator-pty",
        Box::new(move |shared, endpoint, slave| run_pty(&shared, pty, link, &endpoint, &slave)),
    )
}

fn open_pty(link: Option<&Path>) -> Result<Pty, ServeError> {
    match link {
        Some(link) => Pty::open_linked(link),
        None => Pty::open(),
    }
    .map_err(|source| ServeError::Pty {
        link: link.map(Path::to_path_buf),
        source,
    })
}

fn run_pty(
    shared: &Shared,
    pty: Pty,
    link: Option<PathBuf>,
    endpoint: &Mutex<Endpoint>,
    slave: &Mutex<Option<PathBuf>>,
) {
    let mut pty = Some(pty);
    let mut buf = [0u8; 4096];
    while !shared.stop.load(Ordering::Acquire) {
        match (shared.link_up(), pty.is_some()) {
            (false, true) => {
                // Dropping the pty removes its link: the device is gone.
                pty = None;
                *lock(slave) = None;
                shared.present.store(false, Ordering::Release);
            }
            (true, false) => match open_pty(link.as_deref()) {
                Ok(new) => {
                    *lock(endpoint) = Endpoint::Pty(new.path().to_path_buf());
                    *lock(slave) = Some(new.slave_path().to_path_buf());
                    pty = Some(new);
                    shared.present.store(true, Ordering::Release);
                }
                Err(error) => tracing::warn!(%error, "URG emulator: replug failed; retrying"),
            },
            _ => {}
        }
        let out = shared.poll();
        let wait = shared.wait();
        let Some(port) = pty.as_mut() else {
            std::thread::sleep(wait);
            continue;
        };
        let result = write_all(port, &out).and_then(|()| {
            let n = port.read_timeout(&mut buf, wait)?;
            if n == 0 {
                return Ok(());
            }
            let reply = shared.feed(buf.get(..n).unwrap_or_default());
            write_all(port, &reply)
        });
        if let Err(error) = result {
            tracing::warn!(%error, "URG emulator: pty I/O failed; reopening");
            pty = None;
        }
    }
}

fn write_all(pty: &mut Pty, bytes: &[u8]) -> io::Result<()> {
    if bytes.is_empty() {
        Ok(())
    } else {
        pty.write_all(bytes)
    }
}

/// Serves `emulator` on TCP at `addr` (port 0 picks a free one; [`Runner::endpoint`] tells
/// which). One client at a time: a second is disconnected at once. When the client goes,
/// the emulator stops any stream ([`UrgEmulator::host_disconnected`]).
pub fn serve_tcp(
    emulator: UrgEmulator,
    clock: HostClock,
    addr: SocketAddr,
) -> Result<Runner, ServeError> {
    let listener = listen(addr)?;
    let bound = listener
        .local_addr()
        .map_err(|source| ServeError::Bind { addr, source })?;
    start(
        emulator,
        clock,
        Endpoint::Tcp(bound),
        None,
        "urg-emulator-tcp",
        Box::new(move |shared, _, _| run_tcp(&shared, listener, bound)),
    )
}

fn listen(addr: SocketAddr) -> Result<TcpListener, ServeError> {
    let listener = TcpListener::bind(addr).map_err(|source| ServeError::Bind { addr, source })?;
    listener
        .set_nonblocking(true)
        .map_err(|source| ServeError::Bind { addr, source })?;
    Ok(listener)
}

fn run_tcp(shared: &Shared, listener: TcpListener, addr: SocketAddr) {
    let mut listener = Some(listener);
    let mut client: Option<TcpStream> = None;
    let mut buf = [0u8; 4096];
    while !shared.stop.load(Ordering::Acquire) {
        match (shared.link_up(), listener.is_some()) {
            (false, true) => {
                listener = None;
                // A pulled cable ends the connection, and with it the stream.
                if client.take().is_some() {
                    shared.emulator().host_disconnected();
                }
                shared.present.store(false, Ordering::Release);
            }
            (true, false) => match listen(addr) {
                Ok(l) => {
                    listener = Some(l);
                    shared.present.store(true, Ordering::Release);
                }
                Err(error) => tracing::warn!(%error, "URG emulator: relisten failed; retrying"),
            },
            _ => {}
        }
        if let Some(l) = listener.as_ref() {
            accept(l, &mut client);
        }
        let out = shared.poll();
        let wait = shared.wait();
        let Some(stream) = client.as_mut() else {
            std::thread::sleep(wait);
            continue;
        };
        let gone = match serve_client(shared, stream, &out, wait, &mut buf) {
            Ok(open) => !open,
            Err(error) => {
                tracing::info!(%error, "URG emulator: TCP client dropped");
                true
            }
        };
        if gone {
            client = None;
            shared.emulator().host_disconnected();
        }
    }
}

/// Takes waiting connections: the first becomes the client, later ones are closed.
fn accept(listener: &TcpListener, client: &mut Option<TcpStream>) {
    while let Ok((stream, peer)) = listener.accept() {
        if client.is_some() {
            tracing::info!(%peer, "URG emulator: busy with another client; closing");
            continue;
        }
        let configured = stream
            .set_nonblocking(false)
            .and_then(|()| stream.set_nodelay(true))
            .and_then(|()| stream.set_write_timeout(Some(TCP_WRITE_TIMEOUT)));
        match configured {
            Ok(()) => *client = Some(stream),
            Err(error) => tracing::warn!(%error, %peer, "URG emulator: cannot set up client"),
        }
    }
}

/// Writes `out`, then waits up to `wait` for a request; `Ok(false)` when the client closed.
fn serve_client(
    shared: &Shared,
    stream: &mut TcpStream,
    out: &[u8],
    wait: Duration,
    buf: &mut [u8],
) -> io::Result<bool> {
    stream.write_all(out)?;
    // A zero timeout is an error for set_read_timeout; wait at least a microsecond.
    stream.set_read_timeout(Some(wait.max(Duration::from_micros(1))))?;
    match stream.read(buf) {
        Ok(0) => Ok(false),
        Ok(n) => {
            let reply = shared.feed(buf.get(..n).unwrap_or_default());
            stream.write_all(&reply)?;
            Ok(true)
        }
        Err(e)
            if matches!(
                e.kind(),
                io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
            ) =>
        {
            Ok(true)
        }
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::urg::{EmulatorConfig, Model};
    use scanrig_urg::scip::{Decoder, Event, Reply};

    fn emulator(clock: &HostClock) -> UrgEmulator {
        UrgEmulator::in_room(EmulatorConfig::default(), clock.now_ns()).expect("valid")
    }

    /// Reads from `port` until `count` replies decoded (or 3 s passed).
    fn read_replies(port: &mut dyn Read, count: usize) -> Vec<Reply> {
        let mut decoder = Decoder::new();
        let mut replies = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(3);
        let mut buf = [0u8; 4096];
        while replies.len() < count && Instant::now() < deadline {
            match port.read(&mut buf) {
                Ok(n) => decoder.push(&buf[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
                    ) => {}
                Err(e) => panic!("{e}"),
            }
            for event in decoder.events() {
                match event {
                    Event::Reply(reply) => replies.push(reply),
                    Event::Error(error) => panic!("{error}"),
                }
            }
        }
        replies
    }

    #[test]
    fn serves_a_serial_port_client_and_survives_unplug() {
        let dir = tempfile::tempdir().expect("tempdir");
        let link = dir.path().join("urg");
        let clock = Arc::new(scanrig_core::clock::HostClock::start()) as HostClock;
        let runner = serve_pty(emulator(&clock), clock, Some(&link)).expect("serves");
        assert_eq!(runner.endpoint(), Endpoint::Pty(link.clone()));
        let open = || {
            serialport::new(link.to_string_lossy(), 115_200)
                .timeout(Duration::from_millis(50))
                .open()
                .expect("opens")
        };
        let mut port = open();
        port.write_all(b"VV\nBM\nMD0044072501005\n")
            .expect("writes");
        let replies = read_replies(&mut port, 8);
        let echoes: Vec<&[u8]> = replies.iter().map(|r| r.echo.line.as_slice()).collect();
        assert_eq!(&echoes[..3], [&b"VV"[..], b"BM", b"MD0044072501005"]);
        assert_eq!(replies[7].remaining_scans(), Some(0));
        drop(port);

        runner.unplug();
        assert!(
            std::fs::symlink_metadata(&link).is_err(),
            "the link is gone"
        );
        runner.replug();
        let mut port = open();
        port.write_all(b"QT\n").expect("writes");
        let replies = read_replies(&mut port, 1);
        assert_eq!(replies[0].echo.line, b"QT");
        let counters = runner.stop().expect("stops");
        assert_eq!(counters.scans, 5);
        assert_eq!(counters.unplugs, 1);
        assert!(!link.exists());
    }

    /// Regression: a stream nobody reads fills the terminal and blocks the runner's write;
    /// stop must still return.
    #[test]
    fn stops_while_nobody_reads_a_stream() {
        let clock = Arc::new(scanrig_core::clock::HostClock::start()) as HostClock;
        let config = EmulatorConfig {
            model: Model::Utm30lx,
            ..EmulatorConfig::default()
        };
        let emu = UrgEmulator::in_room(config, clock.now_ns()).expect("valid");
        let runner = serve_pty(emu, clock, None).expect("serves");
        let Endpoint::Pty(path) = runner.endpoint() else {
            panic!("a pty");
        };
        let mut port = serialport::new(path.to_string_lossy(), 115_200)
            .timeout(Duration::from_millis(50))
            .open()
            .expect("opens");
        port.write_all(b"ME0000108001000\n").expect("writes");
        // ~6.5 KB per scan at 40 Hz fills the terminal's buffer in a few seconds unread.
        std::thread::sleep(Duration::from_millis(2_500));
        let started = Instant::now();
        runner.stop().expect("stops");
        assert!(started.elapsed() < Duration::from_secs(2));
    }

    #[test]
    fn serves_one_tcp_client_at_a_time() {
        let clock = Arc::new(scanrig_core::clock::HostClock::start()) as HostClock;
        let any_port = "127.0.0.1:0".parse().expect("addr");
        let runner = serve_tcp(emulator(&clock), clock, any_port).expect("serves");
        let Endpoint::Tcp(addr) = runner.endpoint() else {
            panic!("TCP");
        };
        let mut first = TcpStream::connect(addr).expect("connects");
        first
            .set_read_timeout(Some(Duration::from_millis(50)))
            .expect("timeout");
        first
            .write_all(b"PP\nBM\nMD0044072501002\n")
            .expect("writes");
        let replies = read_replies(&mut first, 5);
        assert_eq!(replies.len(), 5);
        assert_eq!(replies[0].info().map(<[_]>::len), Some(8));

        let mut second = TcpStream::connect(addr).expect("connects");
        second
            .set_read_timeout(Some(Duration::from_secs(2)))
            .expect("timeout");
        let mut buf = [0u8; 16];
        assert_eq!(second.read(&mut buf).expect("closed, not timed out"), 0);

        runner.unplug();
        assert!(TcpStream::connect(addr).is_err(), "refused while unplugged");
        runner.replug();
        let mut again = TcpStream::connect(addr).expect("connects");
        again
            .set_read_timeout(Some(Duration::from_millis(50)))
            .expect("timeout");
        again.write_all(b"QT\n").expect("writes");
        assert_eq!(read_replies(&mut again, 1)[0].echo.line, b"QT");
        let counters = runner.stop().expect("stops");
        assert_eq!(counters.scans, 2);
    }
}
