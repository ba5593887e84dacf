//! What each input of a dataset is, for the manifest: a recording from its records and
//! metadata, a calibration from its estimation sections, a processed result from its
//! provenance.

use std::collections::BTreeMap;
use std::path::Path;

use scanrig_core::contract::{metadata, processed_topics, topics};
use scanrig_core::rig::Calibration;
use scanrig_log::msg::scanrig_msgs::SweepEvent;

use crate::error::DatasetError;
use crate::manifest::{CalibrationFile, Device, Estimated, Gap, Recording, Topic};

/// A recording at `path`, stored in the dataset as `entry` with hash `sha256`.
pub fn recording(path: &Path, entry: &str, sha256: &str) -> Result<Recording, DatasetError> {
    let info = scanrig_log::info(path)?;
    let entries = |name: &'static str| {
        info.metadata
            .iter()
            .filter(move |m| m.name == name)
            .flat_map(|m| m.entries.iter())
    };
    let note = entries(metadata::RECORDING)
        .find(|(k, _)| *k == "note")
        .map(|(_, v)| v.clone())
        .filter(|n| !n.is_empty());
    let urg: BTreeMap<String, String> = entries(metadata::URG)
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let gaps = entries(metadata::GAPS)
        .filter_map(|(k, v)| gap(k, v))
        .collect();
    let sweeps = if info.topics.iter().any(|t| t.topic == topics::SWEEP) {
        let reader = scanrig_log::LogReader::open(&[path])?;
        reader
            .read_topic::<SweepEvent>(topics::SWEEP)?
            .iter()
            .filter(|(_, e)| e.event == SweepEvent::EVENT_START)
            .count() as u64
    } else {
        0
    };
    Ok(Recording {
        path: entry.to_owned(),
        sha256: sha256.to_owned(),
        start: info.start_ns.map(rfc3339_ns),
        start_ns: info.start_ns,
        duration_s: info.duration_s,
        messages: info.messages,
        topics: info
            .topics
            .iter()
            .map(|t| Topic {
                topic: t.topic.clone(),
                schema: t.schema.clone(),
                count: t.count,
                rate_hz: t.rate_hz,
                largest_gap_s: t.largest_gap_s,
            })
            .collect(),
        sweeps,
        devices: laser(&urg).into_iter().collect(),
        note,
        drops: info.drops.clone(),
        gaps,
        complete: info.complete,
    })
}

/// The laser a `scanrig.urg` record describes, if it has any identity field.
pub fn laser(urg: &BTreeMap<String, String>) -> Option<Device> {
    let field = |key: &str| urg.get(key).cloned().unwrap_or_default();
    let device = Device {
        kind: "laser".into(),
        model: field("version.product"),
        serial: field("version.serial"),
        firmware: field("version.firmware"),
    };
    (!device.model.is_empty() || !device.serial.is_empty()).then_some(device)
}

/// A `scanrig.gaps` entry: `NNN.device` → `from_ns to_ns reason`.
pub fn gap(key: &str, value: &str) -> Option<Gap> {
    let device = key.split_once('.').map_or(key, |(_, d)| d);
    let mut parts = value.splitn(3, ' ');
    let from_ns = parts.next()?.parse().ok()?;
    let to_ns = parts.next()?.parse().ok()?;
    Some(Gap {
        device: device.to_owned(),
        from_ns,
        to_ns,
        reason: parts.next().unwrap_or("").to_owned(),
    })
}

/// A calibration at `path`, stored as `entry`.
pub fn calibration(
    path: &Path,
    entry: &str,
    sha256: &str,
) -> Result<CalibrationFile, DatasetError> {
    let calibration = Calibration::load(path).map_err(|source| DatasetError::Calibration {
        path: path.to_path_buf(),
        source,
    })?;
    let estimated = calibration
        .estimation
        .iter()
        .map(|(section, e)| Estimated {
            section: section.to_string(),
            method: e.method.clone(),
            date: e.date.clone(),
            residual_rms: e.residuals.rms,
            residual_max: e.residuals.max,
            residual_unit: e.residuals.unit.clone(),
            inputs: e.inputs.iter().map(|i| i.sha256.clone()).collect(),
        })
        .collect();
    Ok(CalibrationFile {
        path: entry.to_owned(),
        sha256: sha256.to_owned(),
        estimated,
    })
}

/// A processed file's `scanrig.provenance` record and its sweep count.
pub struct Provenance {
    pub entries: BTreeMap<String, String>,
    /// (file, sha256) of each raw input.
    pub inputs: Vec<(String, String)>,
    pub sweeps: u64,
}

/// Reads the provenance of `processed_mcap`.
pub fn provenance(processed_mcap: &Path) -> Result<Provenance, DatasetError> {
    let reader = scanrig_log::LogReader::open(&[processed_mcap])?;
    let Some(record) = reader
        .metadata()?
        .into_iter()
        .find(|m| m.name == metadata::PROVENANCE)
    else {
        return Err(DatasetError::NoProvenance {
            path: processed_mcap.to_path_buf(),
        });
    };
    #[derive(serde::Deserialize)]
    struct Input {
        file: String,
        sha256: String,
    }
    let inputs: Vec<Input> = record
        .metadata
        .get("inputs")
        .and_then(|text| serde_json::from_str(text).ok())
        .unwrap_or_default();
    let sweeps = reader
        .messages(&scanrig_log::Filter::topics([processed_topics::POINTS]))
        .try_fold(0u64, |n, m| m.map(|_| n + 1))?;
    Ok(Provenance {
        entries: record.metadata,
        inputs: inputs.into_iter().map(|i| (i.file, i.sha256)).collect(),
        sweeps,
    })
}

/// A host-base time as RFC 3339, UTC, to the second.
pub fn rfc3339_ns(ns: u64) -> String {
    scanrig_core::rig::rfc3339_utc(std::time::UNIX_EPOCH + std::time::Duration::from_nanos(ns))
}
