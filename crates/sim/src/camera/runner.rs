//! Serves a [`SimCamera`] in real time on the camera socket, so the recorder's
//! [`scanrig_devices::camera::socket::SocketCamera`] reads it like any camera.
//!
//! One thread renders frame i ahead of time, waits until its delivery time (mid-exposure +
//! latency, mapped to the host base by the instant scene time 0 is given), and sends it with
//! its camera-clock stamp. A frame whose delivery time has already passed by a period when
//! its turn comes is skipped, as a camera that keeps its rate drops frames: the sequence
//! numbers then show the gap. Nobody connected drops frames too (counted as unread). The
//! [`CameraRunner`] handle stops the thread, counts, and answers "when was frame i really
//! exposed" on the host base.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::{self, JoinHandle};
use std::time::Duration;

use scanrig_core::clock::TimeSource;
use scanrig_devices::camera::socket::{Delivery, FrameServer};

use super::timing::seconds_to_ns;
use super::{FrameClock, SimCamera, SimCameraError};

/// The longest the thread sleeps between looks at the stop flag.
const STOP_POLL: Duration = Duration::from_millis(10);

/// What the runner did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunnerReport {
    /// Frames rendered and exposed.
    pub frames_produced: u64,
    /// Frames a client received.
    pub frames_sent: u64,
    /// Frames dropped because no client was connected (or it left during the frame).
    pub frames_unread: u64,
    /// Frame numbers skipped because the thread had fallen a period behind.
    pub frames_skipped: u64,
}

#[derive(Default)]
struct Shared {
    stop: AtomicBool,
    produced: AtomicU64,
    sent: AtomicU64,
    unread: AtomicU64,
    skipped: AtomicU64,
}

impl Shared {
    fn report(&self) -> RunnerReport {
        RunnerReport {
            frames_produced: self.produced.load(Ordering::Relaxed),
            frames_sent: self.sent.load(Ordering::Relaxed),
            frames_unread: self.unread.load(Ordering::Relaxed),
            frames_skipped: self.skipped.load(Ordering::Relaxed),
        }
    }

    fn count(counter: &AtomicU64) {
        counter.fetch_add(1, Ordering::Relaxed);
    }
}

/// A running camera on a socket.
pub struct CameraRunner {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<(), SimCameraError>>>,
    clock: FrameClock,
    start_host_ns: i64,
    path: PathBuf,
}

impl CameraRunner {
    /// Serves `camera` on `server`; scene time 0 is host-base instant `start_host_ns` of
    /// `time` (the recorder's clock, so frames and ground truth share its base).
    pub fn spawn(
        camera: SimCamera,
        server: FrameServer,
        time: Arc<dyn TimeSource>,
        start_host_ns: i64,
    ) -> Result<Self, SimCameraError> {
        let shared = Arc::new(Shared::default());
        let clock = *camera.clock();
        let path = server.path().to_path_buf();
        let thread = thread::Builder::new()
            .name("camera-sim".into())
            .spawn({
                let shared = Arc::clone(&shared);
                move || serve(&shared, camera, server, &*time, start_host_ns)
            })
            .map_err(SimCameraError::Thread)?;
        Ok(CameraRunner {
            shared,
            thread: Some(thread),
            clock,
            start_host_ns,
            path,
        })
    }

    /// The socket clients connect to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Counts so far.
    pub fn report(&self) -> RunnerReport {
        self.shared.report()
    }

    /// Frames a client received so far.
    pub fn frames_sent(&self) -> u64 {
        self.shared.sent.load(Ordering::Relaxed)
    }

    /// Ground truth: frame `frame`'s true mid-exposure on the host base, ns.
    pub fn exposure_host_ns(&self, frame: u64) -> i64 {
        self.start_host_ns + seconds_to_ns(self.clock.exposure_time_s(frame))
    }

    /// The capture stamp frame `frame` carries on the wire (the camera's clock), ns.
    pub fn stamp_ns(&self, frame: u64) -> i64 {
        self.start_host_ns + self.clock.stamp_ns(frame)
    }

    /// Stops the thread; the counts, or the error that ended it early.
    pub fn stop(mut self) -> Result<RunnerReport, SimCameraError> {
        self.join()?;
        Ok(self.shared.report())
    }

    fn join(&mut self) -> Result<(), SimCameraError> {
        self.shared.stop.store(true, Ordering::Relaxed);
        match self.thread.take().map(JoinHandle::join) {
            None => Ok(()),
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(SimCameraError::Panicked),
        }
    }
}

impl Drop for CameraRunner {
    fn drop(&mut self) {
        if let Err(error) = self.join() {
            tracing::warn!("camera simulator stopped with an error: {error}");
        }
    }
}

/// The serving loop; returns when asked to stop or on a render or server error.
fn serve(
    shared: &Shared,
    mut camera: SimCamera,
    mut server: FrameServer,
    time: &dyn TimeSource,
    start_host_ns: i64,
) -> Result<(), SimCameraError> {
    let clock = *camera.clock();
    let period_ns = seconds_to_ns(clock.timing().period_s());
    let due_ns = |index: u64| start_host_ns + seconds_to_ns(clock.delivery_time_s(index));
    let mut index = 0u64;
    while !shared.stop.load(Ordering::Relaxed) {
        if time.now_ns() > due_ns(index) + period_ns {
            Shared::count(&shared.skipped);
            index += 1;
            continue;
        }
        let mut frame = camera.frame(index)?;
        frame.capture_stamp_ns = frame.capture_stamp_ns.saturating_add(start_host_ns);
        Shared::count(&shared.produced);
        if !wait_until(time, due_ns(index), &shared.stop) {
            break;
        }
        match server.send(&frame)? {
            Delivery::Sent => Shared::count(&shared.sent),
            Delivery::NoClient | Delivery::ClientLeft => Shared::count(&shared.unread),
        }
        index += 1;
    }
    Ok(())
}

/// Sleeps until `time` reaches `due_ns`; `false` if asked to stop first.
fn wait_until(time: &dyn TimeSource, due_ns: i64, stop: &AtomicBool) -> bool {
    loop {
        if stop.load(Ordering::Relaxed) {
            return false;
        }
        let left_ns = due_ns - time.now_ns();
        if left_ns <= 0 {
            return true;
        }
        let left = Duration::from_nanos(u64::try_from(left_ns).unwrap_or(0));
        thread::sleep(left.min(STOP_POLL));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::SimCameraConfig;
    use crate::camera::tests::scaled_camera;
    use crate::scene::Scene;
    use scanrig_core::clock::HostClock;
    use scanrig_devices::camera::CameraSource;
    use scanrig_devices::camera::socket::{SocketCamera, SocketCameraConfig};

    #[test]
    fn the_socket_camera_reads_what_the_runner_renders_with_true_stamps() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("camera.sock");
        let mut cam = scaled_camera(0.125);
        cam.model.time_offset_s = 0.75;
        let mut config = SimCameraConfig::new(cam);
        config.timing.rate_hz = 50.0;
        config.seed = 11;
        let scene = Scene::calibration_area();
        let camera = SimCamera::new(&config, scene.clone()).expect("valid");
        let clock = HostClock::start();
        let server = FrameServer::bind(&path).expect("binds");
        let runner =
            CameraRunner::spawn(camera, server, Arc::new(clock), clock.now_ns()).expect("starts");
        let mut client = SocketCamera::connect(SocketCameraConfig {
            path: path.clone(),
            camera_minus_host_ns: 750_000_000,
        })
        .expect("connects");
        let mut reference = SimCamera::new(&config, scene).expect("valid");
        let mut last = None;
        for _ in 0..5 {
            let frame = client
                .next_frame(Duration::from_secs(5))
                .expect("reads")
                .expect("a frame in time");
            let index = frame.sequence;
            assert!(last.is_none_or(|l| index > l), "{index} after {last:?}");
            last = Some(index);
            assert_eq!(frame.device_stamp_ns, Some(runner.stamp_ns(index)));
            // The client takes the offset off again (whole ns, so within 1 ns of rounding).
            assert!((frame.capture_stamp_ns - runner.exposure_host_ns(index)).abs() <= 1);
            assert!(clock.now_ns() >= runner.exposure_host_ns(index));
            let expected = reference.frame(index).expect("renders");
            assert_eq!(
                frame.data, expected.data,
                "frame {index}: same seed, same pixels"
            );
        }
        // The fifth may still be counting as it arrives.
        assert!(runner.frames_sent() >= 4);
        let report = runner.stop().expect("stops cleanly");
        assert!(report.frames_produced >= report.frames_sent + report.frames_unread);
        assert!(report.frames_sent >= 5, "{report:?}");
        assert!(!path.exists(), "the socket goes with the runner");
    }
}
