//! The camera frames each sweep needs, gathered in one pass over the recording.
//!
//! Frames are large and a recording holds thousands, so they are neither all kept nor read
//! twice: while the image topics stream by, each selected sweep keeps the recorded messages
//! it may use — under [`FramePolicy::SweepMiddle`] only the one nearest its middle so far,
//! under [`FramePolicy::PerScan`] every frame within its time span (widened by the allowed
//! gap). They stay compressed until the sweep is fused.
//!
//! The frames come from scanrig's two image topics, or from the one topic `--camera` names
//! ([`crate::jobs::images`]).

use super::ProcessError;
use crate::fuse::FramePolicy;
use crate::jobs::images::{image_filter, recorded_image};
use scanrig_core::rig::CameraModel;
use scanrig_devices::camera::rgb::RecordedImage;
use scanrig_log::{Filter, LogReader};
use scanrig_sweep::SweepSpan;

/// A frame is logged this long after its stamp at most (its transfer and decoding).
const LOG_DELAY_BOUND_NS: i64 = 1_000_000_000;

/// The log times within which a frame can be used by one of `spans` (start, end; None:
/// unbounded): their extent widened by the allowed gap, the camera's time offset and
/// [`LOG_DELAY_BOUND_NS`].
fn logged_within(
    spans: &[SweepSpan],
    gap_ns: i64,
    camera: &CameraModel,
) -> (Option<u64>, Option<u64>) {
    let offset_ns = (camera.time_offset_s.abs() * 1e9) as i64;
    let margin = gap_ns
        .saturating_add(offset_ns)
        .saturating_add(LOG_DELAY_BOUND_NS);
    let start = spans.iter().map(|s| s.start_ns).min();
    let ends: Option<Vec<i64>> = spans.iter().map(|s| s.end_ns).collect();
    let end = ends.and_then(|e| e.into_iter().max());
    let bound = |t: i64| u64::try_from(t).unwrap_or(0);
    (
        start.map(|t| bound(t.saturating_sub(margin))),
        end.map(|t| bound(t.saturating_add(margin))),
    )
}

/// The frames kept for one sweep, in recorded order, each with its host-base instant.
#[derive(Debug, Clone, Default)]
pub struct SweepFrames {
    pub frames: Vec<(i64, RecordedImage)>,
}

/// Frames recorded on scanrig's image topics, or on `topic` when given, for the `spans`; a
/// frame's instant is its stamp through `camera`'s time offset ([`CameraModel::host_ns`]).
/// A named topic without any image message is refused.
pub fn gather(
    reader: &LogReader,
    spans: &[SweepSpan],
    policy: FramePolicy,
    max_gap_ns: Option<u64>,
    camera: &CameraModel,
    topic: Option<&str>,
) -> Result<Vec<SweepFrames>, ProcessError> {
    let mut kept = vec![SweepFrames::default(); spans.len()];
    let gap_ns = max_gap_ns.map_or(i64::MAX / 4, |g| g.min(i64::MAX as u64 / 4) as i64);
    let middles: Vec<i64> = spans.iter().map(middle_ns).collect();
    let (start_ns, end_ns) = logged_within(spans, gap_ns, camera);
    let filter = Filter {
        start_ns,
        end_ns,
        ..image_filter(topic)
    };
    let mut seen = 0usize;
    for message in reader.messages(&filter) {
        let message = message?;
        let image = recorded_image(&message)?;
        seen += 1;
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
    if let (Some(topic), 0) = (topic, seen) {
        return Err(ProcessError::NoCameraFrames {
            files: reader.paths(),
            topic: topic.into(),
        });
    }
    Ok(kept)
}

/// The middle of a span; an open span (the recording ended inside it) counts from its start.
fn middle_ns(span: &SweepSpan) -> i64 {
    span.end_ns.map_or(span.start_ns, |end| {
        span.start_ns + (end - span.start_ns) / 2
    })
}
