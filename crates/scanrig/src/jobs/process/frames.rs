//! The camera frames each sweep is coloured from, chosen before any is decoded.
//!
//! Frames are large and a recording holds thousands, so none is kept while the recording is
//! first read: [`FrameIndex`] notes each image message's capture instant and [`FrameKey`] as
//! the replay's pass streams by, [`select`] then picks each selected sweep's frames among
//! them — under [`FramePolicy::SweepMiddle`] the one nearest its middle,
//! under [`FramePolicy::PerScan`] every frame within its time span (widened by the allowed
//! gap) — and the second pass ([`super::stream`]) reads just those, by their keys, when
//! their sweep is built; the chunks holding no chosen frame are not even decompressed.
//!
//! The frames come from scanrig's two image topics, or from the one topic `--camera` names
//! ([`crate::jobs::images`]). Under `--start` / `--end`, from the stretch the replay reads.

use super::ProcessError;
use crate::fuse::FramePolicy;
use crate::jobs::images::recorded_image_stamp_ns;
use scanrig_core::rig::CameraModel;
use scanrig_devices::camera::rgb::RecordedImage;
use scanrig_log::{LogReader, MessageView};
use scanrig_sweep::SweepSpan;

/// The frames read for one sweep, in recorded order, each with its host-base instant.
#[derive(Debug, Clone, Default)]
pub struct SweepFrames {
    pub frames: Vec<(i64, RecordedImage)>,
}

/// Where an image message lies in the recording, found again without reading the others:
/// its log time, and its place among the image messages logged at that same time (0 for
/// all but duplicates).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct FrameKey {
    pub log_ns: u64,
    pub nth: u32,
}

impl FrameKey {
    /// The key of an image message logged at `log_ns` that follows the one keyed `previous`
    /// (in log-time order).
    pub fn after(previous: Option<FrameKey>, log_ns: u64) -> Self {
        match previous {
            Some(last) if last.log_ns == log_ns => FrameKey {
                log_ns,
                nth: last.nth.saturating_add(1),
            },
            _ => FrameKey { log_ns, nth: 0 },
        }
    }
}

/// The capture instant of every image message and where it lies, in log-time order.
#[derive(Debug, Clone, Default)]
pub struct FrameInstants {
    /// Host-base instants, the frames' stamps through the camera's time offset.
    pub at_ns: Vec<i64>,
    /// Each frame's [`FrameKey`], in the same order.
    pub keys: Vec<FrameKey>,
}

/// Notes every image message's capture instant and key as the replay's pass streams by.
pub struct FrameIndex<'a> {
    camera: &'a CameraModel,
    instants: FrameInstants,
    /// The first message that was not an image; the index is refused with it.
    error: Option<ProcessError>,
}

impl<'a> FrameIndex<'a> {
    /// An empty index whose instants are stamps through `camera`'s time offset
    /// ([`CameraModel::host_ns`]).
    pub fn new(camera: &'a CameraModel) -> Self {
        FrameIndex {
            camera,
            instants: FrameInstants::default(),
            error: None,
        }
    }

    /// Notes the next image message.
    pub fn observe(&mut self, message: &MessageView) {
        if self.error.is_some() {
            return;
        }
        match recorded_image_stamp_ns(message) {
            Ok(stamp_ns) => self.note(message.log_time_ns, stamp_ns),
            Err(e) => self.error = Some(e.into()),
        }
    }

    /// Notes the next image, logged at `log_ns` and stamped `stamp_ns`.
    pub fn note(&mut self, log_ns: u64, stamp_ns: i64) {
        let key = FrameKey::after(self.instants.keys.last().copied(), log_ns);
        self.instants.at_ns.push(self.camera.host_ns(stamp_ns));
        self.instants.keys.push(key);
    }

    /// The instants noted; refused if a message was not an image, or if the topic `--camera`
    /// named held none.
    pub fn finish(
        self,
        reader: &LogReader,
        topic: Option<&str>,
    ) -> Result<FrameInstants, ProcessError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        if let (Some(topic), true) = (topic, self.instants.at_ns.is_empty()) {
            return Err(ProcessError::NoCameraFrames {
                files: reader.paths(),
                topic: topic.into(),
            });
        }
        Ok(self.instants)
    }
}

/// Each of `spans`' frames by `policy` (each frame's place in `at_ns`, in recorded order),
/// none further than `max_gap_ns` from the sweep.
pub fn select(
    at_ns: &[i64],
    spans: &[SweepSpan],
    policy: FramePolicy,
    max_gap_ns: Option<u64>,
) -> Vec<Vec<usize>> {
    let gap_ns = max_gap_ns.map_or(i64::MAX / 4, |g| g.min(i64::MAX as u64 / 4) as i64);
    spans
        .iter()
        .map(|span| match policy {
            FramePolicy::SweepMiddle => {
                let middle = middle_ns(span);
                let distance = |t: i64| (t - middle).unsigned_abs();
                // The first of the nearest frames, as recorded.
                let mut best: Option<usize> = None;
                for (i, &t) in at_ns.iter().enumerate() {
                    let nearer = best.is_none_or(|b| distance(t) < distance(at_ns[b]));
                    if nearer && distance(t) <= gap_ns as u64 {
                        best = Some(i);
                    }
                }
                best.into_iter().collect()
            }
            FramePolicy::PerScan => {
                let end_ns = span.end_ns.unwrap_or(i64::MAX / 2);
                let inside = |t: i64| t >= span.start_ns - gap_ns && t <= end_ns + gap_ns;
                (0..at_ns.len()).filter(|&i| inside(at_ns[i])).collect()
            }
        })
        .collect()
}

/// The middle of a span; an open span (the recording ended inside it) counts from its start.
fn middle_ns(span: &SweepSpan) -> i64 {
    span.end_ns.map_or(span.start_ns, |end| {
        span.start_ns + (end - span.start_ns) / 2
    })
}
