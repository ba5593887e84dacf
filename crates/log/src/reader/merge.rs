//! The messages of every part of a recording merged by log time: [`MessageCursor`] hands out
//! borrowed [`MessageView`]s, [`Messages`] owned [`LoggedMessage`]s.

use std::collections::VecDeque;

use super::indexed::IndexedCursor;
use super::{LoggedMessage, MessageView};
use crate::LogError;

/// Refills an [`OwnedSource`] with the next batch of messages; an empty batch ends it.
pub(super) type Refill<'a> = Box<dyn FnMut() -> Vec<Result<LoggedMessage, LogError>> + 'a>;

/// Messages of one part that are read into memory (linear walks, SQLite rows).
pub(super) struct OwnedSource<'a> {
    queue: VecDeque<Result<LoggedMessage, LogError>>,
    refill: Option<Refill<'a>>,
    /// The message handed out last as a view.
    current: Option<LoggedMessage>,
}

impl<'a> OwnedSource<'a> {
    pub(super) fn new(
        queue: VecDeque<Result<LoggedMessage, LogError>>,
        refill: Option<Refill<'a>>,
    ) -> Self {
        Self {
            queue,
            refill,
            current: None,
        }
    }

    fn peek_time(&mut self) -> Option<Result<u64, LogError>> {
        if self.queue.is_empty()
            && let Some(refill) = self.refill.as_mut()
        {
            self.queue.extend(refill());
            if self.queue.is_empty() {
                self.refill = None;
            }
        }
        match self.queue.front()? {
            Ok(m) => Some(Ok(m.log_time_ns)),
            Err(_) => {
                self.refill = None;
                self.queue.pop_front().map(|e| e.map(|m| m.log_time_ns))
            }
        }
    }

    fn take(&mut self) -> Option<LoggedMessage> {
        self.queue.pop_front()?.ok()
    }
}

/// The messages of one part, in log-time order.
pub(super) enum PartSource<'a> {
    Indexed(Box<IndexedCursor<'a>>),
    Owned(OwnedSource<'a>),
}

impl PartSource<'_> {
    fn peek_time(&mut self) -> Option<Result<u64, LogError>> {
        match self {
            PartSource::Indexed(c) => c.peek_time(),
            PartSource::Owned(s) => s.peek_time(),
        }
    }

    fn take_view(&mut self) -> Option<MessageView<'_>> {
        match self {
            PartSource::Indexed(c) => c.take(),
            PartSource::Owned(s) => {
                s.current = s.take();
                s.current.as_ref().map(LoggedMessage::view)
            }
        }
    }

    fn take_owned(&mut self) -> Option<LoggedMessage> {
        match self {
            PartSource::Indexed(c) => c.take().map(|v| v.to_logged()),
            PartSource::Owned(s) => s.take(),
        }
    }
}

/// The messages a filter selects across all parts, in log-time order, each borrowed from the
/// reader until the next call: `while let Some(m) = cursor.next() { let m = m?; … }`.
pub struct MessageCursor<'a> {
    parts: Vec<PartSource<'a>>,
}

impl<'a> MessageCursor<'a> {
    pub(super) fn new(parts: Vec<PartSource<'a>>) -> Self {
        Self { parts }
    }

    /// The part holding the earliest next message (the first part among equals); an error as
    /// soon as any part reaches one.
    fn earliest(&mut self) -> Option<Result<usize, LogError>> {
        let mut earliest: Option<(usize, u64)> = None;
        for (i, part) in self.parts.iter_mut().enumerate() {
            match part.peek_time() {
                Some(Err(e)) => return Some(Err(e)),
                Some(Ok(t)) if earliest.is_none_or(|(_, e)| t < e) => earliest = Some((i, t)),
                _ => {}
            }
        }
        earliest.map(|(i, _)| Ok(i))
    }

    /// The next message, borrowed until the next call.
    #[allow(clippy::should_implement_trait)] // a lending iterator: `Iterator` cannot lend
    pub fn next(&mut self) -> Option<Result<MessageView<'_>, LogError>> {
        match self.earliest()? {
            Ok(i) => self.parts.get_mut(i)?.take_view().map(Ok),
            Err(e) => Some(Err(e)),
        }
    }
}

/// The messages a filter selects across all parts, in log-time order, owned; see
/// [`super::LogReader::messages`].
pub struct Messages<'a> {
    cursor: MessageCursor<'a>,
}

impl<'a> Messages<'a> {
    pub(super) fn new(cursor: MessageCursor<'a>) -> Self {
        Self { cursor }
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<LoggedMessage, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        match self.cursor.earliest()? {
            Ok(i) => self.cursor.parts.get_mut(i)?.take_owned().map(Ok),
            Err(e) => Some(Err(e)),
        }
    }
}
