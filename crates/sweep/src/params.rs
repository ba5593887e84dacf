//! The sensor's PP geometry from the `scanrig.urg` metadata record, for recordings whose
//! `/urg/scip` lost the PP reply (a file cut short at its start, a recorder that did not store
//! start-up replies). The recorder writes PP's fields as `parameters.<field>` keys, numbers as
//! decimal text.

use std::collections::BTreeMap;

use scanrig_urg::scip::Parameters;

/// Why the metadata does not describe the sensor.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct MetadataError {
    pub key: String,
    pub reason: String,
}

/// Reads PP from the `scanrig.urg` entries; `Ok(None)` when they hold no `parameters.*` key.
pub fn parameters_from_metadata(
    entries: &BTreeMap<String, String>,
) -> Result<Option<Parameters>, MetadataError> {
    if !entries.keys().any(|k| k.starts_with("parameters.")) {
        return Ok(None);
    }
    let text = |field: &str| {
        let key = format!("parameters.{field}");
        entries.get(&key).cloned().ok_or(MetadataError {
            key,
            reason: "missing".into(),
        })
    };
    let number = |field: &str| {
        let value = text(field)?;
        value.trim().parse::<u32>().map_err(|_| MetadataError {
            key: format!("parameters.{field}"),
            reason: format!("{value:?} is not a whole number"),
        })
    };
    let parameters = Parameters {
        model: text("model")?,
        dmin_mm: number("dmin_mm")?,
        dmax_mm: number("dmax_mm")?,
        ares: number("ares")?,
        amin: number("amin")?,
        amax: number("amax")?,
        afrt: number("afrt")?,
        scan_rpm: number("scan_rpm")?,
        other: Vec::new(),
    };
    if parameters.ares == 0 || parameters.amax < parameters.amin {
        return Err(MetadataError {
            key: "parameters.ares".into(),
            reason: "ARES must be positive and AMIN ≤ AMAX".into(),
        });
    }
    Ok(Some(parameters))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs
            .iter()
            .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
            .collect()
    }

    #[test]
    fn reads_what_the_recorder_writes() {
        let e = entries(&[
            ("parameters.model", "UBG-04LX-F01"),
            ("parameters.dmin_mm", "20"),
            ("parameters.dmax_mm", "5600"),
            ("parameters.ares", "1024"),
            ("parameters.amin", "44"),
            ("parameters.amax", "725"),
            ("parameters.afrt", "384"),
            ("parameters.scan_rpm", "2400"),
            ("parameters.other", "[]"),
            ("version.vendor", "Hokuyo"),
        ]);
        let p = parameters_from_metadata(&e)
            .expect("valid")
            .expect("present");
        assert_eq!(
            (p.dmin_mm, p.ares, p.amin, p.amax, p.afrt),
            (20, 1024, 44, 725, 384)
        );
        assert_eq!(
            parameters_from_metadata(&entries(&[("version.vendor", "Hokuyo")])),
            Ok(None)
        );
        let mut broken = e.clone();
        broken.insert("parameters.ares".into(), "many".into());
        let error = parameters_from_metadata(&broken).expect_err("bad number");
        assert_eq!(error.key, "parameters.ares");
        broken.remove("parameters.ares");
        assert_eq!(
            parameters_from_metadata(&broken).map_err(|e| e.reason),
            Err("missing".into())
        );
    }
}
