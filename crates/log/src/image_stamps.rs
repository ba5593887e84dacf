//! The `scanrig.image_stamps` metadata record: every camera image's log time and capture
//! stamp, written by [`crate::LogWriter`] when it closes a file, so that a reader wanting
//! only the stamps (to choose frames by time) reads none of the images' chunks.
//!
//! One record per file, one entry per image topic: the topic's images in the order they
//! were written, each `LOG_NS:STAMP_NS`, separated by spaces. A reader trusts the record
//! only where it agrees with the file's own message indexes (the same log times for each
//! topic), so a record copied from another file, or a file whose images were changed after,
//! is ignored.

use std::collections::BTreeMap;

/// The metadata record's name.
pub const RECORD: &str = "scanrig.image_stamps";

/// `(log time, header stamp)` of each image of one topic, ns, in written order.
pub type Stamps = Vec<(u64, i64)>;

/// The record's entries for `topics`.
pub fn encode(topics: &BTreeMap<String, Stamps>) -> BTreeMap<String, String> {
    topics
        .iter()
        .map(|(topic, stamps)| {
            let text: Vec<String> = stamps
                .iter()
                .map(|(log_ns, stamp_ns)| format!("{log_ns}:{stamp_ns}"))
                .collect();
            (topic.clone(), text.join(" "))
        })
        .collect()
}

/// One entry's stamps; `None` if it is not a list of `LOG_NS:STAMP_NS`.
pub fn decode(text: &str) -> Option<Stamps> {
    text.split_ascii_whitespace()
        .map(|pair| {
            let (log_ns, stamp_ns) = pair.split_once(':')?;
            Some((log_ns.parse().ok()?, stamp_ns.parse().ok()?))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_read_back_as_written() {
        let topics = BTreeMap::from([
            ("/a".to_owned(), vec![(5, -3), (5, 7), (u64::MAX, i64::MIN)]),
            ("/b".to_owned(), Vec::new()),
        ]);
        let record = encode(&topics);
        for (topic, stamps) in &topics {
            assert_eq!(decode(&record[topic]).as_ref(), Some(stamps));
        }
    }

    #[test]
    fn anything_else_is_refused() {
        for text in ["5", "5:", ":5", "5:x", "-1:2", "1:2 3"] {
            assert_eq!(decode(text), None, "{text:?}");
        }
    }
}
