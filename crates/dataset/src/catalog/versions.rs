//! How many processed results were made from a loose recording: those whose provenance names
//! the recording's SHA-256 among its inputs. Hashing a recording costs reading it whole, so
//! the size each input carries beside its hash is the filter: a recording is hashed only when
//! some processed result names an input of exactly its size (or one of unknown size), and
//! the hash alone decides (docs/decisions.md, "Datasets").

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::manifest::Manifest;

/// One raw input of a processed result, as its provenance names it.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct Input {
    pub sha256: String,
    /// None when the provenance does not say (then every recording is a candidate).
    pub bytes: Option<u64>,
}

/// The raw inputs of every processed result found, by the result's location.
#[derive(Debug, Clone, Default)]
pub struct ProcessedInputs {
    results: BTreeMap<String, Vec<Input>>,
}

impl ProcessedInputs {
    /// A loose processed file, from its provenance's `inputs` (a JSON array of `file`,
    /// `sha256`, `bytes`); a provenance without a readable list names no input.
    pub fn add_provenance(&mut self, location: String, inputs_json: Option<&str>) {
        let inputs: Vec<Input> = inputs_json
            .and_then(|text| serde_json::from_str(text).ok())
            .unwrap_or_default();
        self.results.insert(location, inputs);
    }

    /// Every processed result of a dataset: its raw files' sizes and hashes, from the
    /// manifest (whose `create` matched them to the provenance). `dir` is the dataset's
    /// location.
    pub fn add_dataset(&mut self, dir: &str, manifest: &Manifest) {
        for processed in &manifest.processed {
            let inputs = processed
                .raw
                .iter()
                .filter_map(|path| manifest.file(path))
                .map(|file| Input {
                    sha256: file.sha256.clone(),
                    bytes: Some(file.bytes),
                })
                .collect();
            self.results
                .insert(format!("{dir}/{}", processed.path), inputs);
        }
    }

    /// Whether a recording of `bytes` bytes could be an input of some result: only then is
    /// it worth hashing.
    pub fn could_name(&self, bytes: u64) -> bool {
        self.results
            .values()
            .flatten()
            .any(|input| input.bytes.is_none_or(|b| b == bytes))
    }

    /// The results that name a recording of `bytes` bytes hashing to `sha256`.
    pub fn naming(&self, bytes: u64, sha256: &str) -> usize {
        self.results
            .values()
            .filter(|inputs| {
                inputs
                    .iter()
                    .any(|i| i.sha256 == sha256 && i.bytes.is_none_or(|b| b == bytes))
            })
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs() -> ProcessedInputs {
        let mut found = ProcessedInputs::default();
        found.add_provenance(
            "a/processed.mcap".into(),
            Some(r#"[{"file":"x.mcap","sha256":"aa","bytes":100}]"#),
        );
        found.add_provenance(
            "b/processed.mcap".into(),
            Some(
                r#"[{"file":"p1.mcap","sha256":"aa","bytes":100},{"file":"p2.mcap","sha256":"bb","bytes":7}]"#,
            ),
        );
        found.add_provenance("c/processed.mcap".into(), Some("not JSON"));
        found
    }

    #[test]
    fn only_a_recording_of_an_inputs_size_is_worth_hashing() {
        let found = inputs();
        assert!(found.could_name(100) && found.could_name(7));
        assert!(!found.could_name(101));
    }

    #[test]
    fn results_are_counted_by_the_hash_they_name_once_each() {
        let found = inputs();
        assert_eq!(found.naming(100, "aa"), 2);
        assert_eq!(found.naming(7, "bb"), 1);
        assert_eq!(found.naming(100, "cc"), 0, "same size, other content");
        assert_eq!(found.naming(8, "bb"), 0, "the size is part of the identity");
    }

    #[test]
    fn an_input_of_unknown_size_makes_every_recording_a_candidate() {
        let mut found = ProcessedInputs::default();
        found.add_provenance(
            "old/processed.mcap".into(),
            Some(r#"[{"file":"x.mcap","sha256":"aa"}]"#),
        );
        assert!(found.could_name(12_345));
        assert_eq!(found.naming(12_345, "aa"), 1);
    }
}
