//! `scanrig info`'s report: the file report of [`scanrig_log::info()`], plus the clock-sync
//! quality of recordings that carry `/urg/clock` TM1 samples.

use std::path::Path;

use serde::Serialize;

use scanrig_core::clock::{self, ClockSummary, OfflineConfig};
use scanrig_log::msg::scanrig_msgs::ClockSample;
use scanrig_log::{self as log, FileInfo, LogError, LogReader};

/// One file's report.
#[derive(Debug, Clone, Serialize)]
pub struct Inspection {
    #[serde(flatten)]
    pub file: FileInfo,
    /// Clock-sync quality from `/urg/clock`, when the file has TM1 samples.
    pub clock: Option<ClockSummary>,
    /// Why there is no clock summary although the file has `/urg/clock`.
    pub clock_problem: Option<String>,
}

/// Reports on `path`.
pub fn inspect(path: &Path) -> Result<Inspection, LogError> {
    let file = log::info(path)?;
    let mut inspection = Inspection {
        file,
        clock: None,
        clock_problem: None,
    };
    if !inspection
        .file
        .topics
        .iter()
        .any(|t| t.topic == scanrig_core::contract::topics::CLOCK && t.count > 0)
    {
        return Ok(inspection);
    }
    if inspection.file.from_summary {
        // The samples lie in every chunk: estimating would read the whole file.
        inspection.clock_problem =
            Some("not estimated from the summary alone (run info on a local copy)".into());
        return Ok(inspection);
    }
    let samples: Vec<clock::ClockSample> = match LogReader::open(&[path])
        .and_then(|reader| reader.read_topic::<ClockSample>(scanrig_core::contract::topics::CLOCK))
    {
        Ok(samples) => samples
            .iter()
            .map(|(_, s)| scanrig_sweep::clock_sample(s))
            .collect(),
        Err(e) => {
            inspection.clock_problem = Some(e.to_string());
            return Ok(inspection);
        }
    };
    match clock::summarize(&samples, &OfflineConfig::default()) {
        Ok(summary) => inspection.clock = Some(summary),
        Err(e) => inspection.clock_problem = Some(e.to_string()),
    }
    Ok(inspection)
}
