//! [`DepthView`]: a dense depth map aligned to the rectified image, and its
//! `/camera/depth` message (`sensor_msgs/Image`, `32FC1`, REP 118).

use super::ExportError;
use scanrig_core::contract::frames;
use scanrig_log::msg::sensor_msgs::Image;
use scanrig_log::msg::std_msgs::Header;

/// Depth along the optical axis (camera_optical z), metres, row-major `height × width`,
/// NaN where unknown — as fusion produces it, one per sweep.
#[derive(Debug, Clone, Copy)]
pub struct DepthView<'a> {
    width: u32,
    height: u32,
    depth_m: &'a [f32],
}

impl<'a> DepthView<'a> {
    /// Checks that `depth_m` holds `width × height` values.
    pub fn new(width: u32, height: u32, depth_m: &'a [f32]) -> Result<Self, ExportError> {
        let cells = width as usize * height as usize;
        ExportError::check_len(
            || format!("{width}x{height} depth map"),
            cells,
            depth_m.len(),
        )?;
        Ok(DepthView {
            width,
            height,
            depth_m,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// Metres per pixel, row-major; NaN unknown.
    pub fn depth_m(&self) -> &'a [f32] {
        self.depth_m
    }

    /// The `/camera/depth` message: `32FC1`, little-endian, rows packed (`step` = 4 × width),
    /// frame `camera_optical`, stamped like the image it is aligned to.
    pub fn to_image_msg(&self, stamp_ns: i64) -> Image {
        Image {
            header: Header::new(stamp_ns, frames::CAMERA_OPTICAL),
            height: self.height,
            width: self.width,
            encoding: "32FC1".into(),
            is_bigendian: 0,
            step: 4 * self.width,
            data: self.depth_m.iter().flat_map(|d| d.to_le_bytes()).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_is_32fc1_little_endian_in_camera_optical() {
        let depth = [1.5f32, f32::NAN, 0.25, 4.0, 5.0, 6.0];
        let msg = DepthView::new(3, 2, &depth).unwrap().to_image_msg(42);
        assert_eq!(msg.header, Header::new(42, "camera_optical"));
        assert_eq!((msg.width, msg.height, msg.step), (3, 2, 12));
        assert_eq!((msg.encoding.as_str(), msg.is_bigendian), ("32FC1", 0));
        assert_eq!(msg.data[0..4], 1.5f32.to_le_bytes());
        assert!(f32::from_le_bytes([msg.data[4], msg.data[5], msg.data[6], msg.data[7]]).is_nan());
        assert_eq!(msg.data.len(), 24);
    }

    #[test]
    fn a_map_of_the_wrong_size_is_refused() {
        let e = DepthView::new(3, 2, &[0.0; 5]).expect_err("short");
        assert_eq!(e.to_string(), "3x2 depth map: 5 values, expected 6");
    }
}
