//! The camera frames each sweep needs, gathered in one pass over the recording.
//!
//! Frames are large and a recording holds thousands, so they are neither all kept nor read
//! twice: while the image topics stream by, each selected sweep keeps the recorded messages
//! it may use — under [`FramePolicy::SweepMiddle`] only the one nearest its middle so far,
//! under [`FramePolicy::PerScan`] every frame within its time span (widened by the allowed
//! gap). They stay compressed until the sweep is fused.

use crate::fuse::FramePolicy;
use scanrig_core::contract::topics::{CAMERA_COMPRESSED, CAMERA_RAW};
use scanrig_core::rig::CameraModel;
use scanrig_devices::camera::rgb::RecordedImage;
use scanrig_log::{Filter, LogError, LogReader};
use scanrig_sweep::SweepSpan;

/// The frames kept for one sweep, in recorded order, each with its host-base instant.
#[derive(Debug, Clone, Default)]
pub struct SweepFrames {
    pub frames: Vec<(i64, RecordedImage)>,
}

/// Frames recorded on either image topic, for the `spans`; a frame's instant is its stamp
/// through `camera`'s time offset ([`CameraModel::host_ns`]).
pub fn gather(
    reader: &LogReader,
    spans: &[SweepSpan],
    policy: FramePolicy,
    max_gap_ns: Option<u64>,
    camera: &CameraModel,
) -> Result<Vec<SweepFrames>, LogError> {
    let mut kept = vec![SweepFrames::default(); spans.len()];
    let gap_ns = max_gap_ns.map_or(i64::MAX / 4, |g| g.min(i64::MAX as u64 / 4) as i64);
    let middles: Vec<i64> = spans.iter().map(middle_ns).collect();
    for message in reader.messages(&Filter::topics([CAMERA_RAW, CAMERA_COMPRESSED])) {
        let message = message?;
        let image = if message.topic() == CAMERA_RAW {
            RecordedImage::Raw(message.decode()?)
        } else {
            RecordedImage::Compressed(message.decode()?)
        };
        let at_ns = camera.host_ns(image.stamp_ns());
        for (i, span) in spans.iter().enumerate() {
            let slot = &mut kept[i].frames;
            match policy {
                FramePolicy::SweepMiddle => {
                    let distance = |t: i64| (t - middles[i]).unsigned_abs();
                    let nearer = slot
                        .first()
                        .is_none_or(|&(best_ns, _)| distance(at_ns) < distance(best_ns));
                    if nearer && distance(at_ns) <= gap_ns as u64 {
                        *slot = vec![(at_ns, image.clone())];
                    }
                }
                FramePolicy::PerScan => {
                    let end_ns = span.end_ns.unwrap_or(i64::MAX / 2);
                    if at_ns >= span.start_ns - gap_ns && at_ns <= end_ns + gap_ns {
                        slot.push((at_ns, image.clone()));
                    }
                }
            }
        }
    }
    Ok(kept)
}

/// The middle of a span; an open span (the recording ended inside it) counts from its start.
fn middle_ns(span: &SweepSpan) -> i64 {
    span.end_ns.map_or(span.start_ns, |end| {
        span.start_ns + (end - span.start_ns) / 2
    })
}
