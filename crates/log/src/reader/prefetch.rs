//! Chunks decompressed ahead of the cursor that reads them, on threads of their own.
//!
//! Decompressing and CRC-checking a chunk costs about as much as everything a reader then does
//! with its messages, so [`Prefetch`] moves it off the reading thread: its workers take the
//! cursor's chunks in the order the cursor will load them (worker `w` of `n` the chunks `w`,
//! `w + n`, …), each worker at most one chunk ahead of the one it has handed over, so a
//! cursor holds at most `2 n` chunks besides its own, however long the file. The cursor takes
//! them back in the same order; decompression buffers it releases go back to the workers.
//!
//! Workers stop when the cursor drops its end: a worker waiting to hand over a chunk sees it
//! at once, one decompressing finishes that chunk first; [`Prefetch`]'s drop waits for them.

use std::borrow::Cow;
use std::sync::Arc;
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender};

use super::indexed::{ChunkPlace, LoadError, chunk_bytes};
use crate::source::ByteSource;

/// A chunk decompressed by a worker, or why it could not be.
type Fetched = Result<Vec<u8>, LoadError>;

/// The workers decompressing a cursor's next chunks; see the module docs.
pub(super) struct Prefetch {
    /// One per worker, in the order the workers take turns.
    fetched: Vec<Receiver<Fetched>>,
    /// Which worker holds the next chunk.
    next: usize,
    /// Released buffers, for the workers to decompress into.
    spare: Sender<Vec<u8>>,
    workers: Vec<JoinHandle<()>>,
}

impl Prefetch {
    /// Starts `threads` workers (at least one) on `chunks`, the cursor's next chunks in the
    /// order it loads them. `None` when a thread cannot be started: the cursor then
    /// decompresses its chunks itself.
    pub(super) fn start(
        source: &Arc<dyn ByteSource>,
        chunks: Vec<ChunkPlace>,
        threads: usize,
    ) -> Option<Self> {
        let threads = threads.clamp(1, chunks.len().max(1));
        let chunks: Arc<[ChunkPlace]> = chunks.into();
        let (spare, spare_buffers) = crossbeam_channel::bounded::<Vec<u8>>(threads);
        let mut prefetch = Prefetch {
            fetched: Vec::with_capacity(threads),
            next: 0,
            spare,
            workers: Vec::with_capacity(threads),
        };
        for worker in 0..threads {
            let (send, receive) = crossbeam_channel::bounded(1);
            let source = Arc::clone(source);
            let chunks = Arc::clone(&chunks);
            let spare_buffers = spare_buffers.clone();
            let handle = std::thread::Builder::new()
                .name(format!("mcap-unzip-{worker}"))
                .spawn(move || {
                    for place in chunks.iter().skip(worker).step_by(threads) {
                        let buffer = spare_buffers.try_recv().unwrap_or_default();
                        let bytes =
                            chunk_bytes(source.as_ref(), place, buffer).map(Cow::into_owned);
                        let failed = bytes.is_err();
                        if send.send(bytes).is_err() || failed {
                            return;
                        }
                    }
                })
                // The workers started so far stop and are joined as `prefetch` drops.
                .ok()?;
            prefetch.workers.push(handle);
            prefetch.fetched.push(receive);
        }
        Some(prefetch)
    }

    /// The next chunk's records, decompressed and checked; `None` past the last chunk given.
    pub(super) fn take(&mut self) -> Option<Fetched> {
        let receiver = self.fetched.get(self.next)?;
        self.next = (self.next + 1) % self.fetched.len();
        receiver.recv().ok()
    }

    /// Gives a released decompression buffer to the workers (dropped when they have enough).
    pub(super) fn recycle(&self, buffer: Vec<u8>) {
        let _ = self.spare.try_send(buffer);
    }
}

impl Drop for Prefetch {
    fn drop(&mut self) {
        self.fetched.clear();
        for worker in self.workers.drain(..) {
            // A worker only returns; a panic there has already lost nothing the cursor holds.
            let _ = worker.join();
        }
    }
}
