//! [`FuseError`]: what fusion refuses, and why, naming the sizes and fields involved.

/// Why a sweep could not be fused. Frames that are missing or too far away in time are *not*
/// errors (they leave points uncoloured and are counted); inputs that contradict each other
/// are.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FuseError {
    /// A frame's pixel size differs from the camera model's: it was taken by another camera,
    /// or scaled, and the calibration does not describe it.
    #[error(
        "frame {frame}: the image is {width}×{height} px but the camera model is \
         {expected_width}×{expected_height} px"
    )]
    ImageSize {
        frame: usize,
        width: u32,
        height: u32,
        expected_width: u32,
        expected_height: u32,
    },
    /// An image given to a [`super::Rectifier`] is not the size of its camera model.
    #[error(
        "the raw image is {width}×{height} px but the camera model is \
         {expected_width}×{expected_height} px"
    )]
    RawImageSize {
        width: u32,
        height: u32,
        expected_width: u32,
        expected_height: u32,
    },
    /// The sweep's arrays disagree with its grid (rows × width).
    #[error(
        "sweep {sweep}: {field} holds {len} entries, but the grid is {rows} rows × {width} beams"
    )]
    SweepShape {
        sweep: u32,
        field: &'static str,
        len: usize,
        rows: usize,
        width: usize,
    },
    /// A fusion option is out of its range.
    #[error("option {field}: {reason}")]
    Option { field: &'static str, reason: String },
    /// The image size cannot hold an image (zero, or too large to index).
    #[error("the camera's image size {width}×{height} px is not usable: {reason}")]
    ImageGeometry {
        width: u32,
        height: u32,
        reason: &'static str,
    },
}
