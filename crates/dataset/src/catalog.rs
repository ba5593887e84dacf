//! `scanrig catalog ROOT...`: one row per dataset (from its manifest) and per loose
//! recording (from its MCAP summary, read with ranged requests, never its data) under local
//! folders or `s3://` prefixes. A loose recording's processed versions are the processed
//! results found under the roots whose provenance names its SHA-256 ([`versions`]).

mod html;
mod versions;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use futures::TryStreamExt;
use object_store::ObjectStoreExt;
use object_store::path::Path as ObjectPath;
use serde::Serialize;

use scanrig_core::contract::{metadata, topics};
use scanrig_log::{FileInfo, LogError};

use crate::error::DatasetError;
use crate::manifest::{Manifest, Role};
use crate::store::{Location, Store, StoreOptions};
use crate::{MANIFEST, describe, remote, transfer};

pub use html::html;
use versions::ProcessedInputs;

/// One dataset or loose recording.
#[derive(Debug, Clone, Serialize)]
pub struct CatalogRow {
    /// `dataset`, `recording`, or `processed` (a loose output of `scanrig process`).
    pub kind: &'static str,
    /// The dataset folder or the file, as a path or `s3://` URL.
    pub location: String,
    pub name: String,
    /// RFC 3339 of the first message.
    pub start: Option<String>,
    pub duration_s: f64,
    pub sweeps: u64,
    pub bytes: u64,
    /// `model serial` of each laser.
    pub devices: Vec<String>,
    pub note: Option<String>,
    /// Manifest paths of the dataset's calibrations (a loose processed file: the one it names).
    pub calibrations: Vec<String>,
    /// A dataset: the processed results it holds. A loose recording: the processed results
    /// under the catalogued roots made from it (their provenance names its SHA-256).
    pub processed: usize,
    /// Locations of the dataset's previews.
    pub previews: Vec<String>,
}

/// The rows, and the previews' bytes by location when asked for (for the HTML page).
#[derive(Debug, Clone, Default)]
pub struct Catalog {
    pub rows: Vec<CatalogRow>,
    pub previews: BTreeMap<String, Vec<u8>>,
}

/// Lists every dataset and loose recording under `roots`.
pub fn catalog(
    roots: &[Location],
    options: &StoreOptions,
    with_previews: bool,
) -> Result<Catalog, DatasetError> {
    let runtime = Arc::new(transfer::runtime()?);
    let mut catalog = Catalog::default();
    let mut found = Found::default();
    for root in roots {
        let store = Store::open(root, options, false)?;
        runtime.block_on(catalog_root(
            &store,
            &runtime,
            with_previews,
            &mut catalog,
            &mut found,
        ))?;
    }
    runtime.block_on(count_processed_versions(&mut catalog.rows, &found))?;
    Ok(catalog)
}

/// What the roots hold beyond their rows: every processed result's inputs, and where each
/// loose recording is (to hash it when a result could name it).
#[derive(Default)]
struct Found {
    processed: ProcessedInputs,
    recordings: BTreeMap<String, (Store, ObjectPath)>,
}

/// Fills in each loose recording's processed versions, hashing only the recordings some
/// result names an input of the same size of.
async fn count_processed_versions(
    rows: &mut [CatalogRow],
    found: &Found,
) -> Result<(), DatasetError> {
    for row in rows.iter_mut() {
        let Some((store, object)) = found.recordings.get(&row.location) else {
            continue;
        };
        if found.processed.could_name(row.bytes) {
            let sha256 = transfer::sha256_of(store, object).await?;
            row.processed = found.processed.naming(row.bytes, &sha256);
        }
    }
    Ok(())
}

/// The manifest of the dataset at `dataset` (a folder or an `s3://` prefix).
pub fn manifest_at(dataset: &Location, options: &StoreOptions) -> Result<Manifest, DatasetError> {
    let store = Store::open(dataset, options, false)?;
    let object = store.object(MANIFEST);
    let bytes = transfer::runtime()?.block_on(get(&store, &object))?;
    Manifest::from_json(&location_of(&store, &object), &bytes)
}

/// `object` of `store` as a user would type it.
fn location_of(store: &Store, object: &ObjectPath) -> String {
    match &store.location {
        Location::Folder(dir) => dir.join(object.as_ref()).display().to_string(),
        Location::S3 { bucket, .. } => format!("s3://{bucket}/{object}"),
    }
}

async fn catalog_root(
    store: &Store,
    runtime: &Arc<tokio::runtime::Runtime>,
    with_previews: bool,
    catalog: &mut Catalog,
    found: &mut Found,
) -> Result<(), DatasetError> {
    transfer::check_reachable(store).await?;
    let objects: Vec<object_store::ObjectMeta> = store
        .store
        .list(Some(&store.prefix))
        .try_collect()
        .await
        .map_err(|e| store.error(None, e))?;
    let dataset_dirs: BTreeSet<String> = objects
        .iter()
        .filter(|o| o.location.filename() == Some(MANIFEST))
        .map(|o| parent(&o.location))
        .collect();
    let inside_dataset = |object: &ObjectPath| {
        let path = object.as_ref();
        dataset_dirs
            .iter()
            .any(|d| d.is_empty() || path.starts_with(&format!("{d}/")))
    };
    let mut rows = Vec::new();
    for object in &objects {
        if object.location.filename() == Some(MANIFEST) {
            let bytes = get(store, &object.location).await?;
            let manifest = Manifest::from_json(&location_of(store, &object.location), &bytes)?;
            let dir = parent(&object.location);
            let row = dataset_row(store, &dir, &manifest);
            found.processed.add_dataset(&row.location, &manifest);
            if with_previews {
                for preview in manifest.files.iter().filter(|f| f.role == Role::Preview) {
                    let object =
                        ObjectPath::from(format!("{dir}/{}", preview.path).trim_start_matches('/'));
                    let bytes = get(store, &object).await?;
                    catalog.previews.insert(location_of(store, &object), bytes);
                }
            }
            rows.push(row);
        } else if object.location.extension() == Some("mcap") && !inside_dataset(&object.location) {
            let summary = read_summary(store, object, runtime).await?;
            let row = recording_row(store, object, &summary);
            if let Some(provenance) = summary.entries(metadata::PROVENANCE) {
                let inputs = provenance.get("inputs").map(String::as_str);
                found.processed.add_provenance(row.location.clone(), inputs);
            } else {
                found.recordings.insert(
                    row.location.clone(),
                    (store.clone(), object.location.clone()),
                );
            }
            rows.push(row);
        }
    }
    rows.sort_by(|a, b| a.location.cmp(&b.location));
    catalog.rows.extend(rows);
    Ok(())
}

fn parent(object: &ObjectPath) -> String {
    let text = object.as_ref();
    text.rsplit_once('/')
        .map_or(String::new(), |(d, _)| d.to_owned())
}

async fn get(store: &Store, object: &ObjectPath) -> Result<Vec<u8>, DatasetError> {
    let result = store
        .store
        .get(object)
        .await
        .map_err(|e| store.error(Some(object.as_ref()), e))?;
    let bytes = result
        .bytes()
        .await
        .map_err(|e| store.error(Some(object.as_ref()), e))?;
    Ok(bytes.to_vec())
}

fn dataset_row(store: &Store, dir: &str, manifest: &Manifest) -> CatalogRow {
    let devices: BTreeSet<String> = manifest
        .recordings
        .iter()
        .flat_map(|r| &r.devices)
        .map(|d| format!("{} {}", d.model, d.serial))
        .collect();
    let notes: Vec<&str> = manifest
        .recordings
        .iter()
        .filter_map(|r| r.note.as_deref())
        .collect();
    let location = location_of(store, &ObjectPath::from(dir));
    CatalogRow {
        kind: "dataset",
        previews: manifest
            .files
            .iter()
            .filter(|f| f.role == Role::Preview)
            .map(|f| {
                location_of(
                    store,
                    &ObjectPath::from(format!("{dir}/{}", f.path).trim_start_matches('/')),
                )
            })
            .collect(),
        location,
        name: manifest.title.clone(),
        start: manifest
            .recordings
            .iter()
            .filter_map(|r| r.start.clone())
            .min(),
        duration_s: manifest.recordings.iter().map(|r| r.duration_s).sum(),
        sweeps: manifest.recordings.iter().map(|r| r.sweeps).sum(),
        bytes: manifest.bytes(),
        devices: devices.into_iter().collect(),
        note: (!notes.is_empty()).then(|| notes.join("; ")),
        calibrations: manifest
            .calibrations
            .iter()
            .map(|c| c.path.clone())
            .collect(),
        processed: manifest.processed.len(),
    }
}

/// What a loose recording's MCAP summary says, or why it says nothing.
enum Summary {
    /// Read; `has_summary` false for a file cut short or written without one.
    Read(Box<FileInfo>),
    /// The object's bytes hold no readable MCAP summary (not MCAP, a damaged summary).
    Unreadable(String),
}

impl Summary {
    /// The entries of the first metadata record named `name`.
    fn entries(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        let Summary::Read(info) = self else {
            return None;
        };
        info.metadata
            .iter()
            .find(|m| m.name == name)
            .map(|m| &m.entries)
    }

    fn messages_on(&self, topic: &str) -> u64 {
        let Summary::Read(info) = self else {
            return 0;
        };
        info.topics
            .iter()
            .filter(|t| t.topic == topic)
            .map(|t| t.count)
            .sum()
    }

    fn span_ns(&self) -> Option<(u64, u64)> {
        match self {
            Summary::Read(info) => info.start_ns.zip(info.end_ns),
            Summary::Unreadable(_) => None,
        }
    }
}

/// Reads `object`'s summary with ranged requests, through the log reader on a blocking task
/// (its byte sources block on the runtime). Fails only when the store does; what the
/// object's bytes are is the catalogue's to report, one row each.
async fn read_summary(
    store: &Store,
    object: &object_store::ObjectMeta,
    runtime: &Arc<tokio::runtime::Runtime>,
) -> Result<Summary, DatasetError> {
    let source = remote::object_source(
        &location_of(store, &object.location),
        store.clone(),
        object.location.clone(),
        object.size,
        Arc::clone(runtime),
    );
    let read = tokio::task::spawn_blocking(move || scanrig_log::info_from_summary(&source))
        .await
        .unwrap_or_else(|e| std::panic::resume_unwind(e.into_panic()));
    match read {
        Ok(info) => Ok(Summary::Read(Box::new(info))),
        Err(e @ LogError::Io { .. }) => Err(e.into()),
        Err(e) => Ok(Summary::Unreadable(e.to_string())),
    }
}

fn recording_row(
    store: &Store,
    object: &object_store::ObjectMeta,
    summary: &Summary,
) -> CatalogRow {
    let urg: BTreeMap<String, String> = summary.entries(metadata::URG).cloned().unwrap_or_default();
    let provenance = summary.entries(metadata::PROVENANCE);
    let note = match summary {
        Summary::Unreadable(reason) => Some(format!("no readable MCAP summary: {reason}")),
        Summary::Read(_) => summary
            .entries(metadata::RECORDING)
            .and_then(|e| e.get("note"))
            .filter(|n| !n.is_empty())
            .cloned(),
    };
    let sweeps = match provenance {
        Some(_) => summary.messages_on(scanrig_core::contract::processed_topics::POINTS),
        // Each sweep has a START and an END event on /rig/sweep.
        None => summary.messages_on(topics::SWEEP).div_ceil(2),
    };
    CatalogRow {
        kind: if provenance.is_some() {
            "processed"
        } else {
            "recording"
        },
        location: location_of(store, &object.location),
        name: object.location.filename().unwrap_or("").to_owned(),
        start: summary
            .span_ns()
            .map(|(start, _)| describe::rfc3339_ns(start)),
        duration_s: summary
            .span_ns()
            .map_or(0.0, |(start, end)| end.saturating_sub(start) as f64 * 1e-9),
        sweeps,
        bytes: object.size,
        devices: describe::laser(&urg)
            .map(|d| format!("{} {}", d.model, d.serial))
            .into_iter()
            .collect(),
        note,
        calibrations: provenance
            .and_then(|p| p.get("calibration"))
            .cloned()
            .into_iter()
            .collect(),
        // Counted once every root is listed (`count_processed_versions`).
        processed: 0,
        previews: Vec::new(),
    }
}

/// The rows as CSV, one header line then one line per row; lists are joined with `; `.
pub fn csv(rows: &[CatalogRow]) -> Result<String, DatasetError> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let failed = |e: csv::Error| DatasetError::Store {
        location: "CSV".into(),
        message: e.to_string(),
    };
    writer
        .write_record([
            "kind",
            "location",
            "name",
            "start",
            "duration_s",
            "sweeps",
            "bytes",
            "devices",
            "note",
            "calibrations",
            "processed",
        ])
        .map_err(failed)?;
    for r in rows {
        writer
            .write_record([
                r.kind.to_owned(),
                r.location.clone(),
                r.name.clone(),
                r.start.clone().unwrap_or_default(),
                format!("{:.3}", r.duration_s),
                r.sweeps.to_string(),
                r.bytes.to_string(),
                r.devices.join("; "),
                r.note.clone().unwrap_or_default(),
                r.calibrations.join("; "),
                r.processed.to_string(),
            ])
            .map_err(failed)?;
    }
    let bytes = writer
        .into_inner()
        .map_err(|e| failed(e.into_error().into()))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}
