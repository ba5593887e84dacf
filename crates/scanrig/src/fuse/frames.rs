//! Which camera frame colours which scan: pure functions over host-base stamps (ns).
//!
//! The rig stands still while it sweeps, so one frame taken mid-sweep sees what every scan
//! saw ([`FramePolicy::SweepMiddle`], the default). When the scene may move during a sweep,
//! [`FramePolicy::PerScan`] colours each row from the frame nearest that scan's stamp. Either
//! way a frame farther than `max_gap_ns` from the time it should show is not used: those
//! rows stay uncoloured and are counted, never coloured from a stale view.

/// See the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FramePolicy {
    /// One frame for the whole sweep: the one nearest the midpoint of its first and last
    /// scan stamps.
    #[default]
    SweepMiddle,
    /// Each row from the frame nearest its own scan stamp.
    PerScan,
}

/// The frame chosen for each row of a sweep.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct FrameChoice {
    /// Per row: an index into the frames given, or `None` (no frames, or none near enough).
    pub per_row: Vec<Option<usize>>,
}

impl FrameChoice {
    /// The distinct frames used, ascending (each needs rectifying once).
    pub fn used(&self) -> Vec<usize> {
        let mut used: Vec<usize> = self.per_row.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        used
    }

    /// Rows with no frame.
    pub fn rows_without_frame(&self) -> usize {
        self.per_row.iter().filter(|f| f.is_none()).count()
    }
}

/// Picks frames for a sweep whose rows have `scan_stamps_ns`, among frames captured at
/// `frame_stamps_ns` (any order; ties go to the lower index). `max_gap_ns`: the largest
/// allowed |frame stamp − wanted time|; `None` accepts any distance.
pub fn choose_frames(
    frame_stamps_ns: &[i64],
    scan_stamps_ns: &[i64],
    policy: FramePolicy,
    max_gap_ns: Option<u64>,
) -> FrameChoice {
    let per_row = match policy {
        FramePolicy::SweepMiddle => {
            let chosen = sweep_middle_ns(scan_stamps_ns)
                .and_then(|t| nearest_frame(frame_stamps_ns, t, max_gap_ns));
            vec![chosen; scan_stamps_ns.len()]
        }
        FramePolicy::PerScan => scan_stamps_ns
            .iter()
            .map(|&t| nearest_frame(frame_stamps_ns, t, max_gap_ns))
            .collect(),
    };
    FrameChoice { per_row }
}

/// The midpoint of the first and last scan stamps; `None` for a sweep without scans.
pub fn sweep_middle_ns(scan_stamps_ns: &[i64]) -> Option<i64> {
    let first = *scan_stamps_ns.first()?;
    let last = *scan_stamps_ns.last()?;
    // In i128: stamps near the ends of i64 must not overflow; the mean lies between them.
    let middle = (i128::from(first) + i128::from(last)) / 2;
    i64::try_from(middle).ok()
}

/// The frame nearest `t_ns` within `max_gap_ns`, ties to the lower index.
pub fn nearest_frame(frame_stamps_ns: &[i64], t_ns: i64, max_gap_ns: Option<u64>) -> Option<usize> {
    let (index, gap) = frame_stamps_ns
        .iter()
        .enumerate()
        .map(|(i, &stamp)| (i, stamp.abs_diff(t_ns)))
        .min_by_key(|&(i, gap)| (gap, i))?;
    max_gap_ns.is_none_or(|max| gap <= max).then_some(index)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn the_middle_frame_colours_every_row() {
        let scans = [0, 25 * MS, 50 * MS, 75 * MS, 100 * MS];
        let frames = [-10 * MS, 33 * MS, 66 * MS, 99 * MS];
        let choice = choose_frames(&frames, &scans, FramePolicy::SweepMiddle, None);
        assert_eq!(
            choice.per_row,
            vec![Some(2); 5],
            "50 ms: 33 is 17 away, 66 is 16"
        );
        let frames = [-10 * MS, 34 * MS, 66 * MS];
        let choice = choose_frames(&frames, &scans, FramePolicy::SweepMiddle, None);
        assert_eq!(choice.per_row, vec![Some(1); 5], "a tie goes to the first");
        assert_eq!(choice.used(), vec![1]);
    }

    #[test]
    fn per_scan_takes_each_rows_nearest_frame() {
        let scans = [0, 25 * MS, 50 * MS, 75 * MS, 100 * MS];
        let frames = [99 * MS, 33 * MS, 0];
        let choice = choose_frames(&frames, &scans, FramePolicy::PerScan, Some(25 * MS as u64));
        assert_eq!(
            choice.per_row,
            vec![Some(2), Some(1), Some(1), Some(0), Some(0)]
        );
        let choice = choose_frames(&frames, &scans, FramePolicy::PerScan, Some(20 * MS as u64));
        assert_eq!(choice.per_row[3], None, "75 ms is 24 ms from 99 ms");
        assert_eq!(choice.used(), vec![0, 1, 2]);
    }

    #[test]
    fn frames_too_far_away_colour_nothing() {
        let scans = [0, 100 * MS];
        let choice = choose_frames(
            &[200 * MS],
            &scans,
            FramePolicy::SweepMiddle,
            Some(MS as u64),
        );
        assert_eq!(choice.per_row, vec![None, None]);
        assert_eq!(choice.rows_without_frame(), 2);
        let choice = choose_frames(&[], &scans, FramePolicy::PerScan, None);
        assert_eq!(choice.per_row, vec![None, None]);
        let choice = choose_frames(&[0], &[], FramePolicy::SweepMiddle, None);
        assert!(choice.per_row.is_empty());
    }

    #[test]
    fn extreme_stamps_do_not_overflow() {
        assert_eq!(sweep_middle_ns(&[i64::MAX, i64::MAX]), Some(i64::MAX));
        assert_eq!(sweep_middle_ns(&[i64::MIN, i64::MAX]), Some(0));
        assert_eq!(nearest_frame(&[i64::MIN], i64::MAX, None), Some(0));
    }
}
