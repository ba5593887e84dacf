//! The checkerboard in a recording's camera frames (on scanrig's image topics or the one
//! `--camera` names, [`super::images`]): every frame (at most one per
//! `frame_step_s`) decoded to grey and searched for the board, a batch at a time in parallel,
//! so memory does not grow with the recording. Intrinsics pick their views from these
//! ([`scanrig_calib::select_views`]); target-based extrinsics pair them with sweeps.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use image::GrayImage;
use rayon::prelude::*;

use super::images::{ImageTopicError, image_filter, image_topics, recorded_image};
use scanrig_calib::{self as calib, BoardSize, FrameDetection, Rejection};
use scanrig_devices::camera::encode::EncodeError;
use scanrig_devices::camera::rgb::RecordedImage;
use scanrig_log::{Filter, LogError, LogReader, LoggedMessage};

/// Frames decoded and searched at once.
const BATCH: usize = 32;

/// One frame the board was looked for in.
#[derive(Debug, Clone)]
pub struct SeenFrame {
    /// The message's log time (identifies it in the recording).
    pub log_time_ns: u64,
    /// The capture stamp (`header.stamp`), host base.
    pub stamp_ns: i64,
    /// `tS.SSSs` after the first frame, for messages and overlay names.
    pub name: String,
    pub detection: FrameDetection,
    /// Why no board was taken from the frame (`None` when it was found).
    pub rejection: Option<Rejection>,
}

/// Every frame looked at, in recorded order, the image size they share, and the topic they
/// were read from (`None`: scanrig's image topics), to read chosen frames again.
#[derive(Debug, Clone)]
pub struct BoardFrames {
    pub frames: Vec<SeenFrame>,
    pub image_size: [u32; 2],
    pub topic: Option<String>,
}

/// Why the frames could not be searched.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BoardFramesError {
    #[error(transparent)]
    Log(#[from] LogError),
    #[error(transparent)]
    Image(#[from] Box<ImageTopicError>),
    #[error("{files}: frame {name}: {source}", files = scanrig_sweep::Files(.files.clone()))]
    Frame {
        files: Vec<PathBuf>,
        name: String,
        source: Box<EncodeError>,
    },
    #[error(
        "{files}: frames differ in size: {first} is {}x{}, {other} is {}x{}",
        first_size[0], first_size[1], other_size[0], other_size[1],
        files = scanrig_sweep::Files(.files.clone())
    )]
    MismatchedSizes {
        files: Vec<PathBuf>,
        first: String,
        first_size: [u32; 2],
        other: String,
        other_size: [u32; 2],
    },
    #[error("{files}: no messages on {}", topics.join(" or "), files = scanrig_sweep::Files(.files.clone()))]
    NoFrames {
        files: Vec<PathBuf>,
        topics: Vec<String>,
    },
}

/// Looks for `board` in the frames of `reader` on `topic` (scanrig's image topics without
/// one), at most one per `frame_step_s`.
pub fn look_for_board(
    reader: &LogReader,
    topic: Option<&str>,
    board: BoardSize,
    frame_step_s: f64,
) -> Result<BoardFrames, BoardFramesError> {
    look(reader, topic, board, frame_step_s, image_filter(topic))
}

/// Looks for `board` in every frame on `topic` logged in `[start_ns, end_ns)`.
pub fn look_for_board_between(
    reader: &LogReader,
    topic: Option<&str>,
    board: BoardSize,
    start_ns: u64,
    end_ns: u64,
) -> Result<BoardFrames, BoardFramesError> {
    let filter = Filter {
        start_ns: Some(start_ns),
        end_ns: Some(end_ns),
        ..image_filter(topic)
    };
    look(reader, topic, board, 0.0, filter)
}

fn look(
    reader: &LogReader,
    topic: Option<&str>,
    board: BoardSize,
    frame_step_s: f64,
    filter: Filter,
) -> Result<BoardFrames, BoardFramesError> {
    let step_ns = (frame_step_s.max(0.0) * 1e9) as u64;
    let mut last: Option<u64> = None;
    let mut t0: Option<u64> = None;
    let mut batch: Vec<LoggedMessage> = Vec::with_capacity(BATCH);
    let mut seen = Seen {
        files: reader.paths(),
        frames: Vec::new(),
        size: None,
    };
    for message in reader.messages(&filter) {
        let message = message?;
        let t = message.log_time_ns;
        if last.is_some_and(|l| t < l.saturating_add(step_ns)) {
            continue;
        }
        last = Some(t);
        let t0 = *t0.get_or_insert(t);
        batch.push(message);
        if batch.len() == BATCH {
            seen.look_at(std::mem::take(&mut batch), t0, board)?;
        }
    }
    seen.look_at(batch, t0.unwrap_or(0), board)?;
    match seen.size {
        Some((_, image_size)) => Ok(BoardFrames {
            frames: seen.frames,
            image_size,
            topic: topic.map(str::to_owned),
        }),
        None => Err(BoardFramesError::NoFrames {
            files: seen.files,
            topics: image_topics(topic).into_iter().map(String::from).collect(),
        }),
    }
}

/// The frames on `topic` with these log times, as grey images (for overlays), by log time.
pub fn gray_frames(
    reader: &LogReader,
    topic: Option<&str>,
    log_times: &BTreeSet<u64>,
) -> Result<BTreeMap<u64, GrayImage>, BoardFramesError> {
    let mut out = BTreeMap::new();
    for message in reader.messages(&image_filter(topic)) {
        let message = message?;
        if log_times.contains(&message.log_time_ns) && !out.contains_key(&message.log_time_ns) {
            let name = format!("logged at {} ns", message.log_time_ns);
            let gray = to_gray(&recorded_image(&message).map_err(Box::new)?).map_err(|source| {
                BoardFramesError::Frame {
                    files: reader.paths(),
                    name,
                    source: Box::new(source),
                }
            })?;
            out.insert(message.log_time_ns, gray);
        }
    }
    Ok(out)
}

/// Grey levels of a frame (decoded, debayered, luma).
fn to_gray(image: &RecordedImage) -> Result<GrayImage, EncodeError> {
    Ok(image::DynamicImage::ImageRgb8(image.to_rgb()?).to_luma8())
}

struct Seen {
    files: Vec<PathBuf>,
    frames: Vec<SeenFrame>,
    size: Option<(String, [u32; 2])>,
}

impl Seen {
    /// Decodes `batch` in parallel, looks for the board in each frame and appends what was
    /// seen; every frame must have the size of the first.
    fn look_at(
        &mut self,
        batch: Vec<LoggedMessage>,
        t0: u64,
        board: BoardSize,
    ) -> Result<(), BoardFramesError> {
        let results: Vec<Result<(SeenFrame, [u32; 2]), BoardFramesError>> = batch
            .into_par_iter()
            .map(|message| {
                let t = message.log_time_ns;
                let name = format!("t{:.3}s", t.saturating_sub(t0) as f64 * 1e-9);
                let frame_error = |source| BoardFramesError::Frame {
                    files: self.files.clone(),
                    name: name.clone(),
                    source: Box::new(source),
                };
                let image = recorded_image(&message).map_err(Box::new)?;
                let stamp_ns = image.stamp_ns();
                let gray = to_gray(&image).map_err(frame_error)?;
                let (corners, rejection) = match calib::detect(&gray, board).corners {
                    Ok(corners) => (Some(corners), None),
                    Err(rejection) => (None, Some(rejection)),
                };
                let detection = FrameDetection {
                    sharpness: corners
                        .as_ref()
                        .map_or(0.0, |c| calib::board_sharpness(&gray, c)),
                    corners_px: corners,
                };
                let frame = SeenFrame {
                    log_time_ns: t,
                    stamp_ns,
                    name,
                    detection,
                    rejection,
                };
                Ok((frame, [gray.width(), gray.height()]))
            })
            .collect();
        for result in results {
            let (frame, this) = result?;
            match &self.size {
                Some((first, first_size)) if *first_size != this => {
                    return Err(BoardFramesError::MismatchedSizes {
                        files: self.files.clone(),
                        first: first.clone(),
                        first_size: *first_size,
                        other: frame.name,
                        other_size: this,
                    });
                }
                Some(_) => {}
                None => self.size = Some((frame.name.clone(), this)),
            }
            self.frames.push(frame);
        }
        Ok(())
    }
}
