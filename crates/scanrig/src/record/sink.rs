//! The one writer thread and the queues that feed it.
//!
//! Device threads send [`Item`]s. Laser, servo and clock data go through a large queue whose
//! sender blocks when it is full — they are never dropped; camera frames go through a short
//! queue that drops (and counts) a frame when the writer falls behind, so a slow disk costs
//! images, never geometry.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender, TrySendError};

use scanrig_core::contract::topics;
use scanrig_devices::camera::encode::Storage;
use scanrig_log::msg::scanrig_msgs::{
    ClockSample, ScipFrame, ServoCommand, ServoState, SweepEvent,
};
use scanrig_log::msg::sensor_msgs::{CompressedImage, Image, JointState, LaserScan};
use scanrig_log::msg::tf2_msgs::TfMessage;
use scanrig_log::{Channel, LogError, LogWriter, MessageTimes};

/// What the writer writes.
#[derive(Debug)]
pub enum Item {
    Scip(ScipFrame),
    Scan(LaserScan),
    Clock(ClockSample),
    ServoCommand(ServoCommand),
    ServoState(ServoState),
    Joints(JointState),
    Tf(TfMessage),
    Sweep(SweepEvent),
    Image(Image),
    CompressedImage(CompressedImage),
    Metadata(String, BTreeMap<String, String>),
}

impl Item {
    /// The topic the item is written to (or the metadata record name).
    pub fn topic(&self) -> &str {
        match self {
            Item::Scip(_) => topics::SCIP,
            Item::Scan(_) => topics::SCAN,
            Item::Clock(_) => topics::CLOCK,
            Item::ServoCommand(_) => topics::SERVO_COMMAND,
            Item::ServoState(_) => topics::SERVO_STATE,
            Item::Joints(_) => topics::JOINT_STATES,
            Item::Tf(_) => topics::TF,
            Item::Sweep(_) => topics::SWEEP,
            Item::Image(_) => topics::CAMERA_RAW,
            Item::CompressedImage(_) => topics::CAMERA_COMPRESSED,
            Item::Metadata(name, _) => name,
        }
    }
}

/// An item and when the host received what it holds (log time, host base ns).
#[derive(Debug)]
pub struct Stamped {
    pub log_time_ns: i64,
    pub item: Item,
}

/// Running counts, read for the status and the summary.
#[derive(Debug, Default)]
pub struct Counters {
    pub bytes_written: AtomicU64,
    /// Device errors: disconnects, bad or torn replies, garbage, failed frames.
    pub errors: AtomicU64,
    per_topic: std::sync::Mutex<BTreeMap<String, (u64, u64)>>,
}

impl Counters {
    fn written(&self, topic: &str) {
        let mut map = self.per_topic.lock().unwrap_or_else(|p| p.into_inner());
        map.entry(topic.to_owned()).or_default().0 += 1;
    }

    fn dropped(&self, topic: &str) {
        let mut map = self.per_topic.lock().unwrap_or_else(|p| p.into_inner());
        map.entry(topic.to_owned()).or_default().1 += 1;
    }

    /// `topic → (written, dropped)`, sorted by topic.
    pub fn snapshot(&self) -> BTreeMap<String, (u64, u64)> {
        self.per_topic
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Dropped messages per topic, only topics that dropped any.
    pub fn drops(&self) -> BTreeMap<String, u64> {
        self.snapshot()
            .into_iter()
            .filter(|(_, (_, d))| *d > 0)
            .map(|(t, (_, d))| (t, d))
            .collect()
    }
}

/// The device threads' side of the writer.
#[derive(Clone)]
pub struct SinkHandle {
    lossless: Sender<Stamped>,
    frames: Sender<Stamped>,
    counters: Arc<Counters>,
}

impl SinkHandle {
    /// Queues laser, servo, clock data or metadata; blocks rather than drop it. Returns false
    /// once the writer has stopped.
    pub fn send(&self, log_time_ns: i64, item: Item) -> bool {
        self.lossless.send(Stamped { log_time_ns, item }).is_ok()
    }

    /// Counts `n` device errors for the status line.
    pub fn count_errors(&self, n: u64) {
        self.counters.errors.fetch_add(n, Ordering::Relaxed);
    }

    /// Queues a camera frame, or drops and counts it if the writer is behind.
    pub fn send_frame(&self, log_time_ns: i64, item: Item) -> bool {
        let topic = item.topic().to_owned();
        match self.frames.try_send(Stamped { log_time_ns, item }) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.counters.dropped(&topic);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        }
    }
}

/// Typed channels of every raw topic.
struct Channels {
    scip: Channel<ScipFrame>,
    scan: Channel<LaserScan>,
    clock: Channel<ClockSample>,
    servo_command: Channel<ServoCommand>,
    servo_state: Channel<ServoState>,
    joints: Channel<JointState>,
    tf: Channel<TfMessage>,
    sweep: Channel<SweepEvent>,
    image: Option<Channel<Image>>,
    compressed: Option<Channel<CompressedImage>>,
}

/// Creates the queues; `frame_queue` is how many camera frames may wait.
pub fn queues(
    frame_queue: usize,
    counters: Arc<Counters>,
) -> (SinkHandle, Receiver<Stamped>, Receiver<Stamped>) {
    // Deep enough for minutes of laser and servo data while the disk stalls.
    let (lossless, lossless_rx) = crossbeam_channel::bounded(1 << 16);
    let (frames, frames_rx) = crossbeam_channel::bounded(frame_queue);
    (
        SinkHandle {
            lossless,
            frames,
            counters,
        },
        lossless_rx,
        frames_rx,
    )
}

/// Writes everything queued until every sender is gone, showing each item to `view` (the
/// live viewer, or nothing); returns the writer for finishing.
pub fn write_all(
    writer: LogWriter,
    camera_storage: Option<scanrig_devices::camera::encode::Storage>,
    lossless: Receiver<Stamped>,
    frames: Receiver<Stamped>,
    counters: &Counters,
    mut view: impl FnMut(&Item),
) -> Result<LogWriter, LogError> {
    let channels = Channels {
        scip: writer.add_channel(topics::SCIP)?,
        scan: writer.add_channel(topics::SCAN)?,
        clock: writer.add_channel(topics::CLOCK)?,
        servo_command: writer.add_channel(topics::SERVO_COMMAND)?,
        servo_state: writer.add_channel(topics::SERVO_STATE)?,
        joints: writer.add_channel(topics::JOINT_STATES)?,
        tf: writer.add_channel(topics::TF)?,
        sweep: writer.add_channel(topics::SWEEP)?,
        image: match camera_storage {
            Some(Storage::Raw) => Some(writer.add_channel(Storage::Raw.topic())?),
            _ => None,
        },
        compressed: match camera_storage {
            Some(storage @ (Storage::Png | Storage::Jpeg { .. })) => {
                Some(writer.add_channel(storage.topic())?)
            }
            _ => None,
        },
    };
    let mut lossless_open = true;
    let mut frames_open = true;
    while lossless_open || frames_open {
        // Laser and servo data first: drain it before taking a frame.
        let next = match lossless.try_recv() {
            Ok(stamped) => Some(stamped),
            Err(_) => crossbeam_channel::select! {
                recv(lossless) -> m => m.map_err(|_| lossless_open = false).ok(),
                recv(frames) -> m => m.map_err(|_| frames_open = false).ok(),
                default(Duration::from_millis(100)) => None,
            },
        };
        if let Some(stamped) = next {
            view(&stamped.item);
            write_one(&writer, &channels, stamped, counters)?;
            counters
                .bytes_written
                .store(writer.bytes_written(), Ordering::Relaxed);
        }
    }
    Ok(writer)
}

fn write_one(
    writer: &LogWriter,
    ch: &Channels,
    stamped: Stamped,
    counters: &Counters,
) -> Result<(), LogError> {
    let log_time_ns = u64::try_from(stamped.log_time_ns).unwrap_or(0);
    let times = MessageTimes {
        log_time_ns,
        publish_time_ns: log_time_ns,
    };
    let topic = stamped.item.topic().to_owned();
    match stamped.item {
        Item::Scip(m) => writer.write(ch.scip, times, &m)?,
        Item::Scan(m) => writer.write(ch.scan, times, &m)?,
        Item::Clock(m) => writer.write(ch.clock, times, &m)?,
        Item::ServoCommand(m) => writer.write(ch.servo_command, times, &m)?,
        Item::ServoState(m) => writer.write(ch.servo_state, times, &m)?,
        Item::Joints(m) => writer.write(ch.joints, times, &m)?,
        Item::Tf(m) => writer.write(ch.tf, times, &m)?,
        Item::Sweep(m) => writer.write(ch.sweep, times, &m)?,
        Item::Image(m) => match ch.image {
            Some(c) => writer.write(c, times, &m)?,
            None => return Ok(()),
        },
        Item::CompressedImage(m) => match ch.compressed {
            Some(c) => writer.write(c, times, &m)?,
            None => return Ok(()),
        },
        Item::Metadata(name, entries) => return writer.write_metadata(&name, entries),
    }
    counters.written(&topic);
    Ok(())
}
