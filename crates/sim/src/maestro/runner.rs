//! Serves a [`MaestroEmulator`] in real time on a pseudo-terminal, so a driver opens it like
//! `/dev/ttyACM0`.
//!
//! One thread reads the pty with a short timeout, feeds what came in at the monotonic time
//! since the runner's epoch, writes the replies, and otherwise keeps advancing the emulator.
//! The [`MaestroRunner`] handle stops it, reads the ground truth, and unplugs and replugs the
//! device: unplugging drops the pty, so its path (and stable link) vanishes and an open driver
//! sees a hang-up; replugging opens a fresh pty behind the same link.
//!
//! The thread writes replies with blocking writes: a driver that never reads its replies
//! would, after some kilobytes, stall it.

use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use crate::pty::Pty;

use super::emulator::MaestroEmulator;

/// How long the thread waits for input before it advances the emulator anyway.
const POLL_PERIOD: Duration = Duration::from_millis(2);

/// State shared between the handle and the serving thread.
struct Shared {
    emulator: Mutex<MaestroEmulator>,
    /// The device side of the port; `None` while unplugged. Lock order: `port`, then
    /// `emulator`.
    port: Mutex<Option<Pty>>,
    /// The stable path the pty is reached through, if any.
    link: Option<PathBuf>,
    epoch: Instant,
    stop: AtomicBool,
}

impl Shared {
    fn emulator(&self) -> MutexGuard<'_, MaestroEmulator> {
        lock(&self.emulator)
    }

    fn port(&self) -> MutexGuard<'_, Option<Pty>> {
        lock(&self.port)
    }

    /// Time since the epoch on the monotonic clock.
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }

    /// The serving loop; returns when asked to stop or on an I/O error of the pty.
    fn serve(&self) -> io::Result<()> {
        let mut buf = [0; 256];
        while !self.stop.load(Ordering::Relaxed) {
            let mut port = self.port();
            let Some(pty) = port.as_mut() else {
                drop(port);
                thread::sleep(POLL_PERIOD);
                self.emulator().advance(self.now());
                continue;
            };
            let received = pty.read_timeout(&mut buf, POLL_PERIOD)?;
            let now = self.now();
            let reply = self
                .emulator()
                .feed(buf.get(..received).unwrap_or_default(), now);
            if !reply.is_empty() {
                pty.write_all(&reply)?;
            }
        }
        Ok(())
    }
}

/// A new pty, behind `link` if given.
fn open_pty(link: Option<&Path>) -> io::Result<Pty> {
    match link {
        Some(link) => Pty::open_linked(link),
        None => Pty::open(),
    }
}

/// A lock that survives a panic of the other side (the data stays consistent: every change
/// is a single call into the emulator).
fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A running emulator on a pseudo-terminal.
pub struct MaestroRunner {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<io::Result<()>>>,
}

impl MaestroRunner {
    /// Serves `emulator` on a new pty, reachable through a symlink at `link` if given (the
    /// stable path a replug keeps). Emulator time zero is `epoch`, so several emulators can
    /// share one time base.
    pub fn spawn(
        emulator: MaestroEmulator,
        link: Option<&Path>,
        epoch: Instant,
    ) -> io::Result<Self> {
        let shared = Arc::new(Shared {
            emulator: Mutex::new(emulator),
            port: Mutex::new(Some(open_pty(link)?)),
            link: link.map(Path::to_path_buf),
            epoch,
            stop: AtomicBool::new(false),
        });
        let thread = thread::Builder::new().name("maestro-sim".into()).spawn({
            let shared = Arc::clone(&shared);
            move || shared.serve()
        })?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// The path a driver opens (the link if there is one); `None` while unplugged.
    pub fn path(&self) -> Option<PathBuf> {
        self.shared
            .port()
            .as_ref()
            .map(|pty| pty.path().to_path_buf())
    }

    /// Emulator time zero.
    pub fn epoch(&self) -> Instant {
        self.shared.epoch
    }

    /// The emulator, run forward to now: for counters, positions and the shaft history (its
    /// times are durations since [`epoch`](Self::epoch)). Hold it briefly: the serving thread
    /// waits while it is held.
    pub fn emulator(&self) -> MutexGuard<'_, MaestroEmulator> {
        let mut emulator = self.shared.emulator();
        emulator.advance(self.shared.now());
        emulator
    }

    /// The true shaft angle of the servo on `channel` at `at` (in the past or now); `None`
    /// without a servo, before the history's span or in the future.
    pub fn shaft_angle_rad_at(&self, channel: u8, at: Instant) -> Option<f64> {
        self.emulator()
            .shaft_angle_rad_at(channel, at.checked_duration_since(self.shared.epoch)?)
    }

    /// Pulls the plug: the pty closes and its path vanishes. The emulator keeps running (as a
    /// Maestro with its own power supply does).
    pub fn unplug(&self) {
        self.shared.port().take();
    }

    /// Plugs the device back in behind the same link (a new pty; without a link the path
    /// changes). The emulator forgets any packet cut short by the unplug. Does nothing if
    /// plugged in.
    pub fn replug(&self) -> io::Result<()> {
        let mut port = self.shared.port();
        if port.is_none() {
            *port = Some(open_pty(self.shared.link.as_deref())?);
            self.shared.emulator().reset_line();
        }
        Ok(())
    }

    /// Stops the serving thread and returns the I/O error that ended it early, if any.
    pub fn stop(mut self) -> io::Result<()> {
        self.join()
    }

    fn join(&mut self) -> io::Result<()> {
        self.shared.stop.store(true, Ordering::Relaxed);
        match self.thread.take().map(JoinHandle::join) {
            None => Ok(()),
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(io::Error::other("the Maestro emulator thread panicked")),
        }
    }
}

impl Drop for MaestroRunner {
    fn drop(&mut self) {
        if let Err(error) = self.join() {
            tracing::warn!("Maestro emulator stopped with an error: {error}");
        }
    }
}
