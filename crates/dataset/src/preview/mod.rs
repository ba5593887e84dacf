//! The pictures of a dataset card, in `preview/`: for each processed result a rendered view
//! of one of its coloured sweeps beside the camera frame that coloured it ([`sweep`]), and
//! for each recording a timeline of its topics' rates with drops and gaps marked
//! ([`timeline`]).

pub mod sweep;
pub mod timeline;

use std::collections::BTreeMap;
use std::path::Path;

use image::RgbImage;

use scanrig_core::contract::processed_topics;
use scanrig_log::msg::sensor_msgs::{Image, PointCloud2};
use scanrig_log::{Filter, LogReader};

use crate::error::{DatasetError, io};
use crate::files;
use crate::manifest::{Manifest, Role};

/// Writes every preview of `manifest` under `dir/preview`; returns their manifest paths.
pub fn write_all(dir: &Path, manifest: &Manifest) -> Result<Vec<(String, Role)>, DatasetError> {
    let mut written = Vec::new();
    for processed in &manifest.processed {
        let name = processed.path.rsplit('/').next().unwrap_or("processed");
        let entry = format!("preview/{name}.png");
        let source = files::resolve(dir, &processed.processed_mcap)?;
        if let Some(picture) = sweep_picture(&source)? {
            let target = files::resolve(dir, &entry)?;
            create_parent(&target)?;
            picture
                .save_with_format(&target, image::ImageFormat::Png)
                .map_err(|e| DatasetError::Preview {
                    path: target.clone(),
                    reason: e.to_string(),
                })?;
            written.push((entry, Role::Preview));
        }
    }
    for recording in &manifest.recordings {
        let name = recording.path.rsplit('/').next().unwrap_or("recording");
        let stem = name.strip_suffix(".mcap").unwrap_or(name);
        let entry = format!("preview/{stem}.timeline.svg");
        let source = files::resolve(dir, &recording.path)?;
        let topics = topic_times(&source)?;
        let (Some(start_ns), Some(end_ns)) = (
            topics
                .iter()
                .filter_map(|t| t.times_ns.first())
                .min()
                .copied(),
            topics
                .iter()
                .filter_map(|t| t.times_ns.last())
                .max()
                .copied(),
        ) else {
            continue;
        };
        let svg = timeline::svg(
            name,
            start_ns,
            end_ns,
            &topics,
            &recording.drops,
            &recording.gaps,
        );
        let target = files::resolve(dir, &entry)?;
        create_parent(&target)?;
        std::fs::write(&target, svg).map_err(io(&target))?;
        written.push((entry, Role::Preview));
    }
    Ok(written)
}

fn create_parent(path: &Path) -> Result<(), DatasetError> {
    match path.parent() {
        Some(parent) => std::fs::create_dir_all(parent).map_err(io(parent)),
        None => Ok(()),
    }
}

/// Every topic's log times, sorted by topic name.
fn topic_times(path: &Path) -> Result<Vec<timeline::TopicTimes>, DatasetError> {
    let mut times: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for message in LogReader::open(&[path])?.messages(&Filter::default()) {
        let message = message?;
        times
            .entry(message.topic().to_owned())
            .or_default()
            .push(message.log_time_ns);
    }
    Ok(times
        .into_iter()
        .map(|(topic, times_ns)| timeline::TopicTimes { topic, times_ns })
        .collect())
}

/// The middle sweep of a processed file rendered beside the frame that coloured it (the
/// `/camera/image_rect` logged during that sweep); None when the file has no sweep with points.
fn sweep_picture(processed_mcap: &Path) -> Result<Option<RgbImage>, DatasetError> {
    let reader = LogReader::open(&[processed_mcap])?;
    let sweep_times: Vec<u64> = reader
        .messages(&Filter::topics([processed_topics::POINTS]))
        .map(|m| m.map(|m| m.log_time_ns))
        .collect::<Result<_, _>>()?;
    let Some(&start_ns) = sweep_times.get(sweep_times.len() / 2) else {
        return Ok(None);
    };
    let end_ns = sweep_times.get(sweep_times.len() / 2 + 1).copied();
    let window = |topic: &str| Filter {
        start_ns: Some(start_ns),
        end_ns,
        ..Filter::topics([topic])
    };
    let bad = |reason: String| DatasetError::Preview {
        path: processed_mcap.to_path_buf(),
        reason,
    };
    let Some(cloud) = reader.messages(&window(processed_topics::POINTS)).next() else {
        return Ok(None);
    };
    let cloud = cloud?.decode::<PointCloud2>()?;
    let cloud = scanrig::export::pointcloud2::from_point_cloud2(&cloud)
        .map_err(|e| bad(format!("{}: {e}", processed_topics::POINTS)))?;
    let Some(render) = sweep::render(&cloud.points_m, cloud.rgb.as_deref()) else {
        return Ok(None);
    };
    let frame = match reader
        .messages(&window(processed_topics::IMAGE_RECT))
        .next()
    {
        Some(message) => rgb_frame(&message?.decode::<Image>()?),
        None => None,
    };
    Ok(Some(sweep::beside(&render, frame.as_ref())))
}

/// An `rgb8` image as pixels (the encoding `process` writes `/camera/image_rect` in).
fn rgb_frame(image: &Image) -> Option<RgbImage> {
    if image.encoding != "rgb8" || image.step != image.width * 3 {
        return None;
    }
    RgbImage::from_raw(image.width, image.height, image.data.clone())
}
