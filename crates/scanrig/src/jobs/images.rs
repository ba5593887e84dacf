//! The camera's image topics, for every job that reads frames: scanrig's own two
//! (`/camera/image_raw`, `/camera/image_raw/compressed`), or the one topic `--camera` names
//! (a ROS camera driver's `sensor_msgs/Image` or `CompressedImage`, told apart by the
//! channel's schema).

use std::path::PathBuf;

use scanrig_core::contract::topics::{CAMERA_COMPRESSED, CAMERA_RAW};
use scanrig_devices::camera::rgb::RecordedImage;
use scanrig_log::msg::RosMessage;
use scanrig_log::msg::sensor_msgs::{CompressedImage, Image};
use scanrig_log::msg::std_msgs::Header;
use scanrig_log::{Filter, LogError, LoggedMessage, MessageView};

/// Why a message is not an image.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImageTopicError {
    #[error(transparent)]
    Log(#[from] LogError),
    #[error(transparent)]
    NotAnImage(Box<NotAnImage>),
}

/// A topic whose schema is no image type.
#[derive(Debug, thiserror::Error)]
#[error(
    "{}: {topic} (--camera) carries {found}, not {} or {}",
    path.display(),
    Image::TYPE_NAME,
    CompressedImage::TYPE_NAME
)]
pub struct NotAnImage {
    pub path: PathBuf,
    pub topic: String,
    pub found: String,
}

/// The topics read: `topic`, or scanrig's two image topics without one.
pub fn image_topics(topic: Option<&str>) -> Vec<&str> {
    match topic {
        Some(t) => vec![t],
        None => vec![CAMERA_RAW, CAMERA_COMPRESSED],
    }
}

/// A filter for [`image_topics`].
pub fn image_filter(topic: Option<&str>) -> Filter {
    Filter::topics(image_topics(topic))
}

/// The message as an image, by its channel's schema.
pub fn recorded_image(message: &LoggedMessage) -> Result<RecordedImage, ImageTopicError> {
    Ok(match message.schema_name() {
        Some(CompressedImage::TYPE_NAME) => RecordedImage::Compressed(message.decode()?),
        Some(Image::TYPE_NAME) => RecordedImage::Raw(message.decode()?),
        _ => return Err(not_an_image(&message.view())),
    })
}

/// An image message's capture stamp (`header.stamp`, ns), read from its header alone: the
/// pixels are neither decoded nor copied. Refused, as [`recorded_image`] refuses it, when
/// the channel's schema is no image type.
pub fn recorded_image_stamp_ns(message: &MessageView) -> Result<i64, ImageTopicError> {
    match message.schema_name() {
        Some(CompressedImage::TYPE_NAME | Image::TYPE_NAME) => {
            Ok(message.decode_leading::<Header>()?.stamp.as_nanos())
        }
        _ => Err(not_an_image(message)),
    }
}

fn not_an_image(message: &MessageView) -> ImageTopicError {
    ImageTopicError::NotAnImage(Box::new(NotAnImage {
        path: message.path().to_path_buf(),
        topic: message.topic().into(),
        found: message.schema_name().unwrap_or("no schema").into(),
    }))
}
