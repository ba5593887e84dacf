//! The camera frames each sweep is coloured from, chosen before any is decoded.
//!
//! Frames are large and a recording holds thousands, so none is kept while the recording is
//! first read: [`FrameIndex`] notes each image message's capture instant as the replay's pass
//! streams by, [`FrameIndex::select`] then picks each selected sweep's frames by their place
//! among the image messages — under [`FramePolicy::SweepMiddle`] the one nearest its middle,
//! under [`FramePolicy::PerScan`] every frame within its time span (widened by the allowed
//! gap) — and the second pass ([`super::stream`]) reads just those, when their sweep is built.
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

/// The capture instant of every image message, in log-time order: a message's place in
/// `at_ns` is its place among the image topics' messages, where the second pass finds it.
pub struct FrameIndex<'a> {
    camera: &'a CameraModel,
    at_ns: Vec<i64>,
    /// The first message that was not an image; the index is refused with it.
    error: Option<ProcessError>,
}

impl<'a> FrameIndex<'a> {
    /// An empty index whose instants are stamps through `camera`'s time offset
    /// ([`CameraModel::host_ns`]).
    pub fn new(camera: &'a CameraModel) -> Self {
        FrameIndex {
            camera,
            at_ns: Vec::new(),
            error: None,
        }
    }

    /// Notes the next image message.
    pub fn observe(&mut self, message: &MessageView) {
        if self.error.is_some() {
            return;
        }
        match recorded_image_stamp_ns(message) {
            Ok(stamp_ns) => self.at_ns.push(self.camera.host_ns(stamp_ns)),
            Err(e) => self.error = Some(e.into()),
        }
    }

    /// The instants noted; refused if a message was not an image, or if the topic `--camera`
    /// named held none.
    pub fn finish(self, reader: &LogReader, topic: Option<&str>) -> Result<Vec<i64>, ProcessError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        if let (Some(topic), true) = (topic, self.at_ns.is_empty()) {
            return Err(ProcessError::NoCameraFrames {
                files: reader.paths(),
                topic: topic.into(),
            });
        }
        Ok(self.at_ns)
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
