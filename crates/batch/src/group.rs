//! The parts of a rotated recording as one recording. The recorder names them
//! `STEM_0001.mcap`, `STEM_0002.mcap`, … beside each other; every other `.mcap` file is a
//! recording of its own. Pure: names in, groups out.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// One file of a recording.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Part {
    /// A path, or an `s3://` URL.
    pub location: String,
    /// Known already (a dataset's manifest lists it); `None`: hashed when planned.
    pub sha256: Option<String>,
    pub bytes: u64,
    /// Sweeps its summary counts (`/rig/sweep` events), for the progress bar's estimate.
    pub sweeps: u64,
}

/// One recording: its name under `OUT_ROOT` and its parts in order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Recording {
    /// `/`-separated, relative: where its results go under `OUT_ROOT`.
    pub name: String,
    pub parts: Vec<Part>,
}

/// The recording a file named `name` (relative, `/`-separated) belongs to, and its part
/// number: `site/room_0002.mcap` → (`site/room`, `Some(2)`); `site/room.mcap` →
/// (`site/room`, `None`).
pub fn part_of(name: &str) -> (&str, Option<u32>) {
    let stem = name.strip_suffix(".mcap").unwrap_or(name);
    let numbered = stem.rsplit_once('_').and_then(|(head, digits)| {
        let is_part = digits.len() == 4 && digits.bytes().all(|b| b.is_ascii_digit());
        let file_head = head.rsplit('/').next().unwrap_or(head);
        (is_part && !file_head.is_empty())
            .then(|| digits.parse().ok().map(|n| (head, n)))
            .flatten()
    });
    match numbered {
        Some((head, number)) => (head, Some(number)),
        None => (stem, None),
    }
}

/// Groups `files` (relative name, part) into recordings, sorted by name; the parts of each
/// in part order.
pub fn group(files: Vec<(String, Part)>) -> Vec<Recording> {
    let mut by_name: BTreeMap<String, Vec<(Option<u32>, Part)>> = BTreeMap::new();
    for (name, part) in files {
        let (recording, number) = part_of(&name);
        by_name
            .entry(recording.to_owned())
            .or_default()
            .push((number, part));
    }
    by_name
        .into_iter()
        .map(|(name, mut parts)| {
            parts.sort_by_key(|(number, _)| *number);
            Recording {
                name,
                parts: parts.into_iter().map(|(_, part)| part).collect(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn part(location: &str) -> Part {
        Part {
            location: location.into(),
            sha256: None,
            bytes: 0,
            sweeps: 0,
        }
    }

    #[test]
    fn numbered_parts_belong_to_their_stem() {
        assert_eq!(part_of("site/room_0002.mcap"), ("site/room", Some(2)));
        assert_eq!(part_of("room.mcap"), ("room", None));
        assert_eq!(part_of("room_02.mcap"), ("room_02", None));
        assert_eq!(part_of("room_a001.mcap"), ("room_a001", None));
        assert_eq!(part_of("site/_0001.mcap"), ("site/_0001", None));
    }

    #[test]
    fn rotated_parts_group_in_order_and_others_stay_apart() {
        let found = group(vec![
            ("a/room_0002.mcap".into(), part("/x/a/room_0002.mcap")),
            ("b.mcap".into(), part("/x/b.mcap")),
            ("a/room_0001.mcap".into(), part("/x/a/room_0001.mcap")),
            ("a/room_0010.mcap".into(), part("/x/a/room_0010.mcap")),
            ("room_0001.mcap".into(), part("/x/room_0001.mcap")),
        ]);
        let names: Vec<(&str, Vec<&str>)> = found
            .iter()
            .map(|r| {
                (
                    r.name.as_str(),
                    r.parts.iter().map(|p| p.location.as_str()).collect(),
                )
            })
            .collect();
        assert_eq!(
            names,
            vec![
                (
                    "a/room",
                    vec![
                        "/x/a/room_0001.mcap",
                        "/x/a/room_0002.mcap",
                        "/x/a/room_0010.mcap"
                    ]
                ),
                ("b", vec!["/x/b.mcap"]),
                ("room", vec!["/x/room_0001.mcap"]),
            ]
        );
    }
}
