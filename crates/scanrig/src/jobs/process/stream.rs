//! The second pass over the recording: each sweep's `/urg/scip` frames and camera frames
//! gathered as the messages stream by, and handed on in sweep order as soon as a sweep has
//! them all, so memory holds the sweeps between the reader and the writer, not the
//! recording.
//!
//! `/urg/scip` frames are found by their place in their stream (the n-th message, in
//! log-time order), images by their [`FrameKey`], both noted by the first pass; the replay
//! checks every frame is the scan it was ([`scanrig_sweep::Replay::build_from`]) and
//! [`Gatherer`] that every image has the instant it had. Only the chosen images' log times
//! are asked of the reader ([`Filter::picks`]), so the chunks of the others are skipped.

use std::collections::{BTreeMap, BTreeSet};

use super::ProcessError;
use super::frames::{FrameKey, SweepFrames};
use crate::jobs::images::recorded_image;
use scanrig_core::contract::topics::SCIP;
use scanrig_core::rig::CameraModel;
use scanrig_devices::camera::rgb::RecordedImage;
use scanrig_log::msg::scanrig_msgs::ScipFrame;
use scanrig_log::{Filter, LogReader};

/// What one sweep needs from the second pass.
#[derive(Debug, Clone, Default)]
pub struct SweepNeeds {
    /// Its index among the replay's spans.
    pub span: usize,
    /// Places in `/urg/scip` of its rows' frames, in row order.
    pub scip: Vec<usize>,
    /// Its frames' keys, in recorded order, with the instant each had in the first pass.
    pub images: Vec<(FrameKey, i64)>,
}

/// One sweep's messages, read.
#[derive(Debug)]
pub struct SweepInput {
    pub span: usize,
    pub scip: Vec<ScipFrame>,
    pub frames: SweepFrames,
}

/// A sweep whose messages are arriving.
struct Partial {
    scip: Vec<Option<ScipFrame>>,
    images: Vec<Option<(i64, RecordedImage)>>,
    missing: usize,
}

impl Partial {
    fn new(needs: &SweepNeeds) -> Self {
        Partial {
            scip: vec![None; needs.scip.len()],
            images: vec![None; needs.images.len()],
            missing: needs.scip.len() + needs.images.len(),
        }
    }
}

/// Who wants the message at a place of a stream: (place, sweep, slot), sorted by place.
fn wanted<P: Ord + Copy>(
    needs: &[SweepNeeds],
    places: impl Fn(&SweepNeeds) -> Vec<P>,
) -> Vec<(P, usize, usize)> {
    let mut wanted: Vec<(P, usize, usize)> = needs
        .iter()
        .enumerate()
        .flat_map(|(sweep, n)| {
            places(n)
                .into_iter()
                .enumerate()
                .map(move |(slot, place)| (place, sweep, slot))
        })
        .collect();
    wanted.sort_unstable();
    wanted
}

/// The (sweep, slot) pairs that want the message at `place`, moving `at` past them (and past
/// any wanted place the stream skipped, which the checks downstream then refuse).
fn takers<P: Ord + Copy>(
    wanted: &[(P, usize, usize)],
    at: &mut usize,
    place: P,
) -> Vec<(usize, usize)> {
    let mut takers = Vec::new();
    while let Some(&(p, sweep, slot)) = wanted.get(*at) {
        if p > place {
            break;
        }
        *at += 1;
        takers.push((sweep, slot));
    }
    takers
}

/// Gathers the sweeps' messages; see the module docs.
pub struct Gatherer<'a> {
    needs: &'a [SweepNeeds],
    camera: &'a CameraModel,
    image_topics: Vec<String>,
    scip_wanted: Vec<(usize, usize, usize)>,
    image_wanted: Vec<(FrameKey, usize, usize)>,
    partial: BTreeMap<usize, Partial>,
    next_out: usize,
}

impl<'a> Gatherer<'a> {
    pub fn new(
        needs: &'a [SweepNeeds],
        camera: &'a CameraModel,
        image_topics: Vec<String>,
    ) -> Self {
        Gatherer {
            scip_wanted: wanted(needs, |n| n.scip.clone()),
            image_wanted: wanted(needs, |n| n.images.iter().map(|&(key, _)| key).collect()),
            needs,
            camera,
            image_topics,
            partial: BTreeMap::new(),
            next_out: 0,
        }
    }

    /// Reads the messages `reader` logged inside `span`'s times (those the first pass read)
    /// once and hands every sweep's messages to `send`, in the order of `needs`; stops when
    /// `send` returns false (the next stage stopped).
    pub fn run(
        mut self,
        reader: &LogReader,
        span: &Filter,
        mut send: impl FnMut(SweepInput) -> bool,
    ) -> Result<(), ProcessError> {
        let mut topics = self.image_topics.clone();
        if !self.scip_wanted.is_empty() {
            topics.push(SCIP.to_owned());
        }
        let mut scip_seen = 0usize;
        let (mut last_image, mut images_seen): (Option<FrameKey>, usize) = (None, 0);
        let (mut scip_at, mut image_at) = (0usize, 0usize);
        if !self.flush(&mut send) {
            return Ok(());
        }
        let chosen: BTreeSet<u64> = self.image_wanted.iter().map(|(k, ..)| k.log_ns).collect();
        let filter = Filter {
            start_ns: span.start_ns,
            end_ns: span.end_ns,
            picks: self
                .image_topics
                .iter()
                .map(|topic| (topic.clone(), chosen.clone()))
                .collect(),
            ..Filter::topics(topics)
        };
        for message in reader.messages(&filter) {
            if self.next_out == self.needs.len() {
                break;
            }
            let message = message?;
            if message.topic() == SCIP {
                let takers = takers(&self.scip_wanted, &mut scip_at, scip_seen);
                scip_seen += 1;
                if !takers.is_empty() {
                    let frame: ScipFrame = message.decode()?;
                    self.hand_out(&takers, frame, |partial, slot, frame| {
                        partial.scip[slot] = Some(frame)
                    });
                }
            } else if self.image_topics.iter().any(|t| t == message.topic()) {
                let key = FrameKey::after(last_image, message.log_time_ns);
                last_image = Some(key);
                images_seen += 1;
                let takers = takers(&self.image_wanted, &mut image_at, key);
                if let Some(&(sweep, slot)) = takers.first() {
                    let image = recorded_image(&message)?;
                    let at_ns = self.camera.host_ns(image.stamp_ns());
                    let expected_ns = self.needs[sweep].images[slot].1;
                    if at_ns != expected_ns {
                        return Err(ProcessError::RecordingChanged {
                            files: reader.paths(),
                            what: format!(
                                "the image logged at {} ns (number {} at that time) is stamped {at_ns} ns, not {expected_ns} ns as when first read",
                                key.log_ns,
                                key.nth + 1
                            ),
                        });
                    }
                    self.hand_out(&takers, (at_ns, image), |partial, slot, frame| {
                        partial.images[slot] = Some(frame)
                    });
                }
            }
            if !self.flush(&mut send) {
                return Ok(());
            }
        }
        match self.needs.get(self.next_out) {
            None => Ok(()),
            Some(n) => Err(ProcessError::RecordingChanged {
                files: reader.paths(),
                what: format!(
                    "sweep {}'s messages are no longer all there ({SCIP} frames read: {scip_seen}, chosen image messages: {})",
                    n.span, images_seen
                ),
            }),
        }
    }

    /// Puts `value` into every taker's slot: copies for all but the last, which gets it.
    fn hand_out<T: Clone>(
        &mut self,
        takers: &[(usize, usize)],
        value: T,
        put: impl Fn(&mut Partial, usize, T),
    ) {
        let Some((&(last_sweep, last_slot), others)) = takers.split_last() else {
            return;
        };
        for &(sweep, slot) in others {
            put(self.partial_of(sweep), slot, value.clone());
        }
        put(self.partial_of(last_sweep), last_slot, value);
        for &(sweep, _) in takers {
            self.partial_of(sweep).missing -= 1;
        }
    }

    fn partial_of(&mut self, sweep: usize) -> &mut Partial {
        let needs = &self.needs[sweep];
        self.partial
            .entry(sweep)
            .or_insert_with(|| Partial::new(needs))
    }

    /// Hands on the sweeps now complete, in order; false if the next stage stopped.
    fn flush(&mut self, send: &mut impl FnMut(SweepInput) -> bool) -> bool {
        while let Some(needs) = self.needs.get(self.next_out) {
            let complete = match self.partial.get(&self.next_out) {
                Some(p) => p.missing == 0,
                None => needs.scip.is_empty() && needs.images.is_empty(),
            };
            if !complete {
                return true;
            }
            let partial = self
                .partial
                .remove(&self.next_out)
                .unwrap_or_else(|| Partial::new(needs));
            self.next_out += 1;
            let input = SweepInput {
                span: needs.span,
                scip: partial.scip.into_iter().flatten().collect(),
                frames: SweepFrames {
                    frames: partial.images.into_iter().flatten().collect(),
                },
            };
            if !send(input) {
                return false;
            }
        }
        true
    }
}
