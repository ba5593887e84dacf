//! Recordings read straight from object storage: an `s3://bucket/key` opened as a
//! [`ByteSource`] whose reads are ranged GET requests, so `info`, `process` and `calibrate`
//! fetch the summary and the chunks they need rather than the whole file.
//!
//! * Reads the reader announces ([`ByteSource::plan`]: the chunks a cursor will load, in
//!   order) are coalesced: a read fetches its range and the planned ranges that follow it
//!   closely and are not held yet. How far ahead grows as the plan is followed, as a disk's
//!   readahead does: the first read of a plan fetches its own range, each next one twice what
//!   the last request fetched, up to [`FETCH_BYTES`]; so a look-up that stops at its first
//!   message (where the first scan lies, where a window's last sweep ends) costs one chunk,
//!   and a pass through many chunks soon asks for 8 MiB at a time.
//! * What was fetched is kept ([`CACHE_BYTES`], the oldest dropped first), and a URL opened
//!   again gets the same source, so a chunk read by two passes (the first keeps the tables,
//!   the second gathers each sweep's scans and frames) is fetched once.
//! * The first read that reaches the file's end fetches its last [`TAIL_BYTES`]: the footer
//!   and, in most files, the whole summary section in one request.
//! * Every byte fetched is counted ([`RemoteRecordings::fetched_bytes`]).
//!
//! A URL ending in `/` stands for the `.mcap` objects directly under that prefix, in name
//! order: the parts of a rotated recording.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use bytes::Bytes;
use object_store::ObjectStoreExt;
use object_store::path::Path as ObjectPath;
use scanrig_log::{ByteSource, LogError, RemoteOpener};

use crate::error::DatasetError;
use crate::store::{Location, Store, StoreOptions};
use crate::transfer;

/// The most one request fetches when it takes planned neighbours along.
pub const FETCH_BYTES: u64 = 8 << 20;
/// Planned ranges this close after a read are fetched with it (the message indexes between
/// two chunks are smaller).
const NEIGHBOUR_GAP_BYTES: u64 = 1 << 20;
/// What a source keeps of the bytes it fetched.
pub const CACHE_BYTES: u64 = 512 << 20;
/// Fetched by the first read that reaches the end of the file.
pub const TAIL_BYTES: u64 = 32 << 10;

/// Opens `s3://` URLs for the log reader, counting what its sources fetch.
pub struct RemoteRecordings {
    options: StoreOptions,
    runtime: Arc<tokio::runtime::Runtime>,
    stores: Mutex<HashMap<String, Store>>,
    /// Every object opened, by URL: opened again, it keeps what it fetched.
    sources: Mutex<HashMap<String, Arc<ObjectSource>>>,
    fetched: Arc<AtomicU64>,
}

impl RemoteRecordings {
    pub fn new(options: StoreOptions) -> Result<Self, DatasetError> {
        Ok(RemoteRecordings {
            options,
            runtime: Arc::new(transfer::runtime()?),
            stores: Mutex::new(HashMap::new()),
            sources: Mutex::new(HashMap::new()),
            fetched: Arc::new(AtomicU64::new(0)),
        })
    }

    /// Bytes fetched by every source opened so far.
    pub fn fetched_bytes(&self) -> u64 {
        self.fetched.load(Ordering::Relaxed)
    }

    /// The store of `url`'s bucket and the object it names.
    fn locate(&self, url: &str) -> Result<(Store, ObjectPath), LogError> {
        let failed = |e: DatasetError| log_error(url, e.to_string());
        let Location::S3 { bucket, prefix } = Location::parse(url).map_err(failed)? else {
            return Err(log_error(url, "not an s3:// URL".into()));
        };
        let mut stores = self.stores.lock().unwrap_or_else(|p| p.into_inner());
        let store = match stores.get(&bucket) {
            Some(store) => store.clone(),
            None => {
                let bucket_root = Location::S3 {
                    bucket: bucket.clone(),
                    prefix: String::new(),
                };
                let store = Store::open(&bucket_root, &self.options, false).map_err(failed)?;
                stores.insert(bucket, store.clone());
                store
            }
        };
        Ok((store, ObjectPath::from(prefix)))
    }

    /// The object at `url`, its size and stored SHA-256 asked of the server.
    fn open_object(&self, url: &str) -> Result<ObjectSource, LogError> {
        let (store, object) = self.locate(url)?;
        let identity = self
            .runtime
            .block_on(transfer::remote_identity(&store, &object))
            .map_err(|e| log_error(url, store_message(e)))?;
        let Some((size, sha256)) = identity else {
            return Err(log_error(
                url,
                format!("no such object on {}", store.endpoint),
            ));
        };
        Ok(ObjectSource {
            sha256,
            fetched: Arc::clone(&self.fetched),
            ..ObjectSource::new(url, store, object, size, Arc::clone(&self.runtime))
        })
    }
}

/// `object` of `store`, `size` bytes long, as a byte source read through `runtime` (from
/// outside its tasks: a plain thread, or one of its blocking tasks) and named `name` in
/// errors.
pub(crate) fn object_source(
    name: &str,
    store: Store,
    object: ObjectPath,
    size: u64,
    runtime: Arc<tokio::runtime::Runtime>,
) -> impl ByteSource + 'static {
    ObjectSource::new(name, store, object, size, runtime)
}

impl RemoteOpener for RemoteRecordings {
    fn open(&self, url: &str) -> Result<Box<dyn ByteSource>, LogError> {
        let mut sources = self.sources.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(source) = sources.get(url) {
            return Ok(Box::new(Arc::clone(source)));
        }
        let source = Arc::new(self.open_object(url)?);
        sources.insert(url.to_owned(), Arc::clone(&source));
        Ok(Box::new(source))
    }

    fn expand(&self, url: &str) -> Result<Vec<String>, LogError> {
        if !url.ends_with('/') {
            return Ok(vec![url.to_owned()]);
        }
        let (store, prefix) = self.locate(url)?;
        let listing = self
            .runtime
            .block_on(store.store.list_with_delimiter(Some(&prefix)))
            .map_err(|e| log_error(url, store_message(store.error(None, e))))?;
        let Location::S3 { bucket, .. } = &store.location else {
            return Ok(Vec::new());
        };
        let mut parts: Vec<String> = listing
            .objects
            .iter()
            .filter(|o| o.location.extension() == Some("mcap"))
            .map(|o| format!("s3://{bucket}/{}", o.location))
            .collect();
        parts.sort();
        if parts.is_empty() {
            return Err(log_error(url, "no .mcap object under this prefix".into()));
        }
        Ok(parts)
    }
}

/// A store error's message without the location prefix (the URL is named by the caller).
fn store_message(error: DatasetError) -> String {
    match error {
        DatasetError::Store { message, .. } => message,
        other => other.to_string(),
    }
}

fn log_error(url: &str, message: String) -> LogError {
    LogError::Io {
        path: PathBuf::from(url),
        source: std::io::Error::other(message),
    }
}

/// One object, read with ranged requests.
struct ObjectSource {
    name: PathBuf,
    store: Store,
    object: ObjectPath,
    size: u64,
    sha256: Option<String>,
    runtime: Arc<tokio::runtime::Runtime>,
    fetched: Arc<AtomicU64>,
    cache: Mutex<Cache>,
}

/// Fetched stretches of the object by start offset, and the reads announced next.
#[derive(Default)]
struct Cache {
    pieces: BTreeMap<u64, Bytes>,
    /// Piece starts, oldest first.
    age: VecDeque<u64>,
    held_bytes: u64,
    /// Announced ranges, by start.
    planned: Vec<Range<u64>>,
    /// What the last request for the current plan fetched: the next may take twice as much.
    last_fetch_bytes: u64,
}

impl Cache {
    /// The bytes `range` covers, if one piece holds them all.
    fn get(&self, range: &Range<u64>) -> Option<Vec<u8>> {
        self.piece_of(range).map(<[u8]>::to_vec)
    }

    fn piece_of(&self, range: &Range<u64>) -> Option<&[u8]> {
        let (&start, piece) = self.pieces.range(..=range.start).next_back()?;
        let from = usize::try_from(range.start - start).ok()?;
        let to = usize::try_from(range.end - start).ok()?;
        piece.get(from..to)
    }

    /// What to fetch for a read of `range` of an object of `size` bytes: the range, grown to
    /// the file's tail when it reaches an end not fetched yet, and the planned ranges not held
    /// yet that follow closely, within this request's readahead.
    fn fetch_for(&self, range: &Range<u64>, size: u64) -> Range<u64> {
        let mut fetch = range.clone();
        if fetch.end == size && self.piece_of(&(size.saturating_sub(1)..size)).is_none() {
            fetch.start = fetch.start.min(size.saturating_sub(TAIL_BYTES));
        }
        let readahead = (2 * self.last_fetch_bytes).min(FETCH_BYTES);
        let first = self.planned.partition_point(|p| p.start < range.start);
        for next in &self.planned[first..] {
            if next.start > fetch.end + NEIGHBOUR_GAP_BYTES
                || next.end - fetch.start > readahead.max(range.end - range.start)
                || self.piece_of(next).is_some()
            {
                break;
            }
            fetch.end = fetch.end.max(next.end.min(size));
        }
        fetch
    }

    fn keep(&mut self, start: u64, bytes: Bytes) {
        self.held_bytes += bytes.len() as u64;
        if let Some(old) = self.pieces.insert(start, bytes) {
            self.held_bytes -= old.len() as u64;
        } else {
            self.age.push_back(start);
        }
        while self.held_bytes > CACHE_BYTES && self.age.len() > 1 {
            if let Some(oldest) = self.age.pop_front()
                && let Some(dropped) = self.pieces.remove(&oldest)
            {
                self.held_bytes -= dropped.len() as u64;
            }
        }
    }
}

impl ObjectSource {
    fn new(
        name: &str,
        store: Store,
        object: ObjectPath,
        size: u64,
        runtime: Arc<tokio::runtime::Runtime>,
    ) -> Self {
        ObjectSource {
            name: PathBuf::from(name),
            store,
            object,
            size,
            sha256: None,
            runtime,
            fetched: Arc::default(),
            cache: Mutex::new(Cache::default()),
        }
    }

    fn fetch(&self, range: Range<u64>) -> Result<Bytes, LogError> {
        let bytes = self
            .runtime
            .block_on(self.store.store.get_range(&self.object, range.clone()))
            .map_err(|e| {
                let message = store_message(self.store.error(None, e));
                log_error(
                    &self.name.display().to_string(),
                    format!("reading bytes {}..{}: {message}", range.start, range.end),
                )
            })?;
        self.fetched
            .fetch_add(bytes.len() as u64, Ordering::Relaxed);
        tracing::debug!(
            object = %self.name.display(),
            start = range.start,
            end = range.end,
            "fetched"
        );
        Ok(bytes)
    }
}

impl ByteSource for ObjectSource {
    fn name(&self) -> &Path {
        &self.name
    }

    fn len(&self) -> u64 {
        self.size
    }

    fn read(&self, offset: u64, len: u64) -> Result<Cow<'_, [u8]>, LogError> {
        let range = offset..offset.saturating_add(len);
        if range.end > self.size {
            return Err(log_error(
                &self.name.display().to_string(),
                format!(
                    "{len} bytes at offset {offset} lie beyond its {} bytes",
                    self.size
                ),
            ));
        }
        let mut cache = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(bytes) = cache.get(&range) {
            return Ok(Cow::Owned(bytes));
        }
        let fetch = cache.fetch_for(&range, self.size);
        let bytes = self.fetch(fetch.clone())?;
        cache.last_fetch_bytes = fetch.end - fetch.start;
        cache.keep(fetch.start, bytes);
        cache.get(&range).map(Cow::Owned).ok_or_else(|| {
            log_error(
                &self.name.display().to_string(),
                format!(
                    "the server sent fewer bytes than bytes {}..{}",
                    fetch.start, fetch.end
                ),
            )
        })
    }

    fn plan(&self, ranges: &[Range<u64>]) {
        let mut cache = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        cache.planned = ranges.to_vec();
        cache.planned.sort_by_key(|r| r.start);
        cache.last_fetch_bytes = 0;
    }

    fn stored_sha256(&self) -> Option<String> {
        self.sha256.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_read_takes_the_planned_ranges_that_follow_it_closely_within_its_readahead() {
        let mut cache = Cache {
            planned: vec![0..100, 110..200, 5_000_000..5_000_100],
            ..Cache::default()
        };
        assert_eq!(
            cache.fetch_for(&(0..100), 1 << 30),
            0..100,
            "the first read of a plan fetches its own range"
        );
        cache.last_fetch_bytes = 100;
        assert_eq!(cache.fetch_for(&(0..100), 1 << 30), 0..200);
        assert_eq!(cache.fetch_for(&(300..400), 1 << 30), 300..400);
        cache.last_fetch_bytes = FETCH_BYTES;
        let far = 2 * NEIGHBOUR_GAP_BYTES;
        cache.planned = vec![0..10, far..far + 10];
        assert_eq!(cache.fetch_for(&(0..10), 1 << 30), 0..10);
        cache.planned = vec![0..10, 20..FETCH_BYTES + 20];
        assert_eq!(
            cache.fetch_for(&(0..10), 1 << 30),
            0..10,
            "too much at once"
        );
    }

    #[test]
    fn the_readahead_doubles_up_to_its_limit_and_stops_at_what_is_held() {
        let chunk = 1 << 20;
        let mut cache = Cache {
            planned: (0..20).map(|i| i * chunk..(i + 1) * chunk).collect(),
            ..Cache::default()
        };
        let mut fetched = Vec::new();
        let mut at = 0;
        while at < 20 * chunk {
            let fetch = cache.fetch_for(&(at..at + chunk), 1 << 30);
            fetched.push((fetch.end - fetch.start) / chunk);
            cache.last_fetch_bytes = fetch.end - fetch.start;
            at = fetch.end;
        }
        assert_eq!(fetched, [1, 2, 4, 8, 5]);

        cache.last_fetch_bytes = FETCH_BYTES;
        cache.keep(3 * chunk, Bytes::from(vec![0u8; chunk as usize]));
        assert_eq!(
            cache.fetch_for(&(0..chunk), 1 << 30),
            0..3 * chunk,
            "a held chunk is not fetched again"
        );
    }

    #[test]
    fn the_first_read_at_the_end_fetches_the_tail() {
        let mut cache = Cache::default();
        let size = 10 * TAIL_BYTES;
        cache.keep(0, Bytes::from_static(b"\x89MCAP0\r\n"));
        assert_eq!(
            cache.fetch_for(&(size - 8..size), size),
            size - TAIL_BYTES..size,
            "after the magic at the start"
        );
        cache.keep(
            size - TAIL_BYTES,
            Bytes::from(vec![0u8; TAIL_BYTES as usize]),
        );
        assert_eq!(
            cache.fetch_for(&(size - 3 * TAIL_BYTES..size), size),
            size - 3 * TAIL_BYTES..size,
            "the tail is held: a longer read at the end fetches its own range"
        );
    }

    #[test]
    fn a_piece_serves_every_read_inside_it_and_the_oldest_go_first() {
        let mut cache = Cache::default();
        cache.keep(100, Bytes::from_static(b"abcdef"));
        assert_eq!(cache.get(&(101..104)).unwrap(), b"bcd");
        assert!(cache.get(&(104..108)).is_none());
        assert!(cache.get(&(50..60)).is_none());
        let big = Bytes::from(vec![0u8; CACHE_BYTES as usize]);
        cache.keep(1_000, big);
        assert!(
            cache.get(&(101..104)).is_none(),
            "the oldest piece was dropped"
        );
        assert!(cache.get(&(1_000..1_010)).is_some());
    }
}
