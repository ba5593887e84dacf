//! A folder of stills (PNG / JPEG) replayed as a camera: for bench tests of the recorder and
//! for recording a calibration set shot with another camera.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use image::ImageReader;

use super::pixels::Decoded;
use super::{CameraError, CameraSource, Frame, SourceDescription};
use scanrig_core::clock::TimeSource;

/// Which folder and how fast.
#[derive(Debug, Clone, PartialEq)]
pub struct FolderConfig {
    pub dir: PathBuf,
    /// Frames per second, `> 0`.
    pub rate_hz: f64,
    /// Start again after the last image instead of ending.
    pub repeat: bool,
}

/// Delivers the folder's `.png`, `.jpg` and `.jpeg` files (case-insensitive; other files are
/// ignored), sorted by name, one every `1 / rate_hz` s, as `rgb8` or `mono8` as they decode.
/// The capture stamp is the host clock at delivery (a still has no capture time the rig
/// knows); `device_stamp_ns` is `None`.
///
/// Opening reads only each file's header: every file must be an image and all must have
/// one size, or opening fails naming the file. Pixels are decoded at delivery, so memory
/// holds one image, not the folder.
pub struct FolderCamera {
    config: FolderConfig,
    host: Arc<dyn TimeSource>,
    files: Vec<PathBuf>,
    size: (u32, u32),
    period: Duration,
    next_index: usize,
    next_due: Option<Instant>,
    sequence: u64,
}

impl std::fmt::Debug for FolderCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FolderCamera")
            .field("config", &self.config)
            .field("files", &self.files.len())
            .field("next_index", &self.next_index)
            .finish_non_exhaustive()
    }
}

impl FolderCamera {
    pub fn open(config: FolderConfig, host: Arc<dyn TimeSource>) -> Result<Self, CameraError> {
        let camera = describe(&config).to_string();
        let period = rate_period(config.rate_hz).ok_or_else(|| CameraError::Config {
            camera: camera.clone(),
            reason: format!(
                "rate {} Hz: must be a positive number of frames per second",
                config.rate_hz
            ),
        })?;
        let files = image_files(&config.dir, &camera)?;
        let Some(first) = files.first() else {
            return Err(CameraError::Config {
                camera,
                reason: "no .png, .jpg or .jpeg files in the folder".into(),
            });
        };
        let size = dimensions(first, &camera)?;
        for path in &files[1..] {
            check_size(path, dimensions(path, &camera)?, first, size, &camera)?;
        }
        Ok(Self {
            config,
            host,
            files,
            size,
            period,
            next_index: 0,
            next_due: None,
            sequence: 0,
        })
    }

    /// Decodes the file at `next_index` into a frame stamped now. A file that fails is an
    /// error once; the next call goes on with the next file.
    fn deliver(&mut self, capture_stamp_ns: i64) -> Result<Frame, CameraError> {
        let camera = self.describe().to_string();
        let path = &self.files[self.next_index];
        self.next_index += 1;
        let image_error = |source| CameraError::ImageFile {
            camera: camera.clone(),
            path: path.clone(),
            source,
        };
        let decoded: Decoded = ImageReader::open(path)
            .map_err(|e| image_error(e.into()))?
            .with_guessed_format()
            .map_err(|e| image_error(e.into()))?
            .decode()
            .map_err(image_error)?
            .into();
        // The file may have changed since it was opened.
        check_size(
            path,
            (decoded.width, decoded.height),
            &self.files[0],
            self.size,
            &camera,
        )?;
        let frame = Frame {
            width: decoded.width,
            height: decoded.height,
            encoding: decoded.encoding,
            step: decoded.width * decoded.encoding.bytes_per_pixel() as u32,
            data: decoded.data,
            capture_stamp_ns,
            device_stamp_ns: None,
            sequence: self.sequence,
        };
        self.sequence += 1;
        Ok(frame)
    }
}

impl CameraSource for FolderCamera {
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<Frame>, CameraError> {
        if self.next_index == self.files.len() {
            if !self.config.repeat {
                return Err(CameraError::Ended {
                    camera: self.describe().to_string(),
                });
            }
            self.next_index = 0;
        }
        let now = Instant::now();
        let due = *self.next_due.get_or_insert(now);
        if due > now {
            let wait = due - now;
            if wait > timeout {
                std::thread::sleep(timeout);
                return Ok(None);
            }
            std::thread::sleep(wait);
        }
        // A replayed file has no exposure: its capture instant is the one the rate schedules
        // (the wake-up after the sleep may be late under load; decoding takes its own time).
        let late = Instant::now().saturating_duration_since(due);
        let stamp_ns = self.host.now_ns() - i64::try_from(late.as_nanos()).unwrap_or(i64::MAX);
        let frame = self.deliver(stamp_ns)?;
        // Keep the rate, but after a stall (a slow consumer) do not burst to catch up.
        self.next_due = Some((due + self.period).max(Instant::now()));
        Ok(Some(frame))
    }

    fn describe(&self) -> SourceDescription {
        describe(&self.config)
    }
}

fn describe(config: &FolderConfig) -> SourceDescription {
    SourceDescription {
        kind: "folder",
        location: config.dir.display().to_string(),
        model: None,
    }
}

fn rate_period(rate_hz: f64) -> Option<Duration> {
    (rate_hz.is_finite() && rate_hz > 0.0)
        .then(|| Duration::try_from_secs_f64(1.0 / rate_hz).ok())
        .flatten()
}

/// The folder's image files, sorted by name.
fn image_files(dir: &Path, camera: &str) -> Result<Vec<PathBuf>, CameraError> {
    let io_error = |source| CameraError::Io {
        camera: camera.to_owned(),
        action: "list the folder".into(),
        source,
    };
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io_error)? {
        let path = entry.map_err(io_error)?.path();
        let is_image = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| ["png", "jpg", "jpeg"].contains(&e.to_ascii_lowercase().as_str()));
        if is_image && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// An image's size from its header alone.
fn dimensions(path: &Path, camera: &str) -> Result<(u32, u32), CameraError> {
    let image_error = |source| CameraError::ImageFile {
        camera: camera.to_owned(),
        path: path.to_owned(),
        source,
    };
    ImageReader::open(path)
        .map_err(|e| image_error(e.into()))?
        .with_guessed_format()
        .map_err(|e| image_error(e.into()))?
        .into_dimensions()
        .map_err(image_error)
}

fn check_size(
    path: &Path,
    size: (u32, u32),
    first_path: &Path,
    first_size: (u32, u32),
    camera: &str,
) -> Result<(), CameraError> {
    if size == first_size {
        return Ok(());
    }
    Err(CameraError::MixedSizes {
        camera: camera.to_owned(),
        path: path.to_owned(),
        width: size.0,
        height: size.1,
        first_path: first_path.to_owned(),
        first_width: first_size.0,
        first_height: first_size.1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PixelEncoding;
    use image::{GrayImage, RgbImage};

    fn fake_clock() -> Arc<dyn TimeSource> {
        let start = Instant::now();
        Arc::new(move || 1_000_000_000_000 + start.elapsed().as_nanos() as i64)
    }

    fn config(dir: &Path, rate_hz: f64, repeat: bool) -> FolderConfig {
        FolderConfig {
            dir: dir.to_owned(),
            rate_hz,
            repeat,
        }
    }

    fn rgb(width: u32, height: u32, seed: u8) -> RgbImage {
        RgbImage::from_fn(width, height, |x, y| {
            image::Rgb([seed, (x * 3) as u8, (y * 2) as u8])
        })
    }

    #[test]
    fn replays_png_and_jpeg_in_name_order_at_the_rate() {
        let dir = tempfile::tempdir().unwrap();
        rgb(8, 6, 1).save(dir.path().join("b.png")).unwrap();
        GrayImage::from_fn(8, 6, |x, _| image::Luma([x as u8]))
            .save(dir.path().join("a.PNG"))
            .unwrap();
        rgb(8, 6, 200).save(dir.path().join("c.jpg")).unwrap();
        std::fs::write(dir.path().join("README.txt"), "not an image").unwrap();

        let mut camera = FolderCamera::open(config(dir.path(), 50.0, false), fake_clock()).unwrap();
        let timeout = Duration::from_secs(1);
        let frames: Vec<Frame> = (0..3)
            .map(|_| camera.next_frame(timeout).unwrap().unwrap())
            .collect();
        assert_eq!(frames[0].encoding, PixelEncoding::Mono8);
        assert_eq!(frames[0].data[..8], [0, 1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(frames[1].encoding, PixelEncoding::Rgb8);
        assert_eq!(frames[1].data, rgb(8, 6, 1).into_raw(), "PNG is exact");
        assert_eq!(frames[2].encoding, PixelEncoding::Rgb8);
        assert_eq!(
            (frames[2].width, frames[2].height, frames[2].step),
            (8, 6, 24)
        );
        for (i, frame) in frames.iter().enumerate() {
            assert_eq!(frame.sequence, i as u64);
            assert_eq!(frame.device_stamp_ns, None);
            frame.check_layout().unwrap();
        }
        for pair in frames.windows(2) {
            // 50 Hz: 20 ms apart (a sleep never returns early).
            let gap_ns = pair[1].capture_stamp_ns - pair[0].capture_stamp_ns;
            assert!(gap_ns >= 19_000_000, "{gap_ns}");
        }
        let err = camera.next_frame(timeout).unwrap_err();
        assert!(matches!(err, CameraError::Ended { .. }), "{err}");
    }

    #[test]
    fn repeat_loops_and_a_short_timeout_gives_none() {
        let dir = tempfile::tempdir().unwrap();
        rgb(4, 4, 0).save(dir.path().join("only.png")).unwrap();
        let mut camera = FolderCamera::open(config(dir.path(), 2.0, true), fake_clock()).unwrap();
        let first = camera.next_frame(Duration::from_secs(1)).unwrap().unwrap();
        assert_eq!(camera.next_frame(Duration::from_millis(10)).unwrap(), None);
        let again = camera.next_frame(Duration::from_secs(2)).unwrap().unwrap();
        assert_eq!((first.sequence, again.sequence), (0, 1));
        assert_eq!(first.data, again.data);
    }

    #[test]
    fn mixed_sizes_name_both_files() {
        let dir = tempfile::tempdir().unwrap();
        rgb(8, 6, 0).save(dir.path().join("a.png")).unwrap();
        rgb(8, 7, 0).save(dir.path().join("b.png")).unwrap();
        let err = FolderCamera::open(config(dir.path(), 1.0, false), fake_clock()).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("b.png is 8×7, but"), "{text}");
        assert!(text.contains("a.png is 8×6"), "{text}");
    }

    #[test]
    fn an_undecodable_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("broken.png"),
            b"\x89PNG\r\n\x1a\nnot really",
        )
        .unwrap();
        let err = FolderCamera::open(config(dir.path(), 1.0, false), fake_clock()).unwrap_err();
        assert!(matches!(err, CameraError::ImageFile { .. }), "{err}");
        assert!(err.to_string().contains("broken.png"), "{err}");
    }

    #[test]
    fn a_truncated_file_is_named_at_delivery() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cut.png");
        rgb(64, 64, 9).save(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let mut camera = FolderCamera::open(config(dir.path(), 1.0, false), fake_clock()).unwrap();
        let err = camera.next_frame(Duration::from_secs(1)).unwrap_err();
        assert!(err.to_string().contains("cut.png"), "{err}");
        let err = camera.next_frame(Duration::from_secs(1)).unwrap_err();
        assert!(matches!(err, CameraError::Ended { .. }), "moves on: {err}");
    }

    #[test]
    fn bad_configs_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let err = FolderCamera::open(config(dir.path(), 1.0, false), fake_clock()).unwrap_err();
        assert!(err.to_string().contains("no .png, .jpg or .jpeg"), "{err}");
        rgb(2, 2, 0).save(dir.path().join("a.png")).unwrap();
        for rate_hz in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err =
                FolderCamera::open(config(dir.path(), rate_hz, false), fake_clock()).unwrap_err();
            assert!(err.to_string().contains("rate"), "{err}");
        }
        let err = FolderCamera::open(config(&dir.path().join("nope"), 1.0, false), fake_clock())
            .unwrap_err();
        assert!(err.to_string().contains("list the folder"), "{err}");
    }
}
