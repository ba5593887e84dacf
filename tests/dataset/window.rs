//! A time window cut out of the demo recording with `scanrig filter` processes to exactly
//! the sweeps `scanrig process --start --end` makes of that window of the original: the same
//! sweeps, starting at the same instants, with the same points.

use std::path::Path;

use scanrig::export::pointcloud2::{DecodedCloud, from_point_cloud2};
use scanrig_core::rig::Calibration;
use scanrig_log::msg::sensor_msgs::PointCloud2;
use scanrig_log::{Filter, LogReader};
use scanrig_sweep::{Replay, SweepOptions};

use crate::common::{json_of, scanrig};
use crate::{demo, path};

fn clouds(processed: &Path) -> Vec<DecodedCloud> {
    LogReader::open(&[processed])
        .unwrap()
        .read_topic::<PointCloud2>("/sweep/points")
        .unwrap()
        .iter()
        .map(|(_, m)| from_point_cloud2(m).unwrap())
        .collect()
}

/// How near a sweep boundary a scan may fall to either sweep: the clock fitted over a cut
/// differs from the one fitted over the whole recording near the cut's edges (by 0.3 ms on
/// the demo), so a scan that close to a boundary is in one sweep of the original and in its
/// neighbour in the cut. The window is placed where every boundary has this much room.
const BOUNDARY_ROOM_NS: i64 = 2_000_000;

/// For each sweep of `raw`, whether both its boundaries are farther than
/// [`BOUNDARY_ROOM_NS`] from every scan.
fn boundaries_with_room(raw: &Path) -> Vec<bool> {
    let calibration = Calibration::load(&demo().dir.join("calibration.toml")).unwrap();
    let reader = LogReader::open(&[raw]).unwrap();
    let replay = Replay::prepare(&reader, &calibration, &SweepOptions::default()).unwrap();
    let scans: Vec<i64> = replay.scan_clock_residuals().map(|(t, _)| t).collect();
    let room = |t: i64| {
        let after = scans.partition_point(|&s| s < t);
        let nearest = [after.checked_sub(1), Some(after)]
            .into_iter()
            .flatten()
            .filter_map(|i| scans.get(i))
            .map(|s| s.abs_diff(t))
            .min();
        nearest.is_none_or(|d| d > BOUNDARY_ROOM_NS as u64)
    };
    replay
        .spans()
        .iter()
        .map(|span| room(span.start_ns) && span.end_ns.is_none_or(room))
        .collect()
}

fn process(raw: &Path, out: &Path, window: &[&str]) -> serde_json::Value {
    let calibration = demo().dir.join("calibration.toml");
    let mut args = vec![
        "process",
        path(raw),
        "-c",
        path(&calibration),
        "-o",
        path(out),
        "--json",
    ];
    args.extend_from_slice(window);
    json_of(&scanrig(&args))
}

#[test]
fn a_filtered_window_processes_to_the_sweeps_of_that_window_within_1_mm() {
    let raw = demo().dir.join("raw.mcap");
    let all = clouds(&demo().dir.join("processed.mcap"));
    assert!(all.len() >= 6, "{} sweeps", all.len());
    let starts: Vec<i64> = all.iter().map(|c| c.header.stamp.as_nanos()).collect();
    let first_scan = LogReader::open(&[&raw])
        .unwrap()
        .messages(&Filter::topics(["/urg/scip"]))
        .next()
        .unwrap()
        .unwrap()
        .log_time_ns as i64;
    // Three sweeps from the middle of the recording whose boundaries are clear of the scans;
    // the window's edges lie half a sweep before the first and after the last one's start.
    let clear = boundaries_with_room(&raw);
    assert_eq!(
        clear.len(),
        all.len(),
        "sweeps of raw.mcap and processed.mcap"
    );
    let k = (all.len() / 3..all.len() - 3)
        .find(|&k| clear[k..k + 3].iter().all(|&c| c))
        .unwrap_or_else(|| panic!("no three sweeps in a row with clear boundaries: {clear:?}"));
    let half_period = (starts[k + 1] - starts[k]) / 2;
    let seconds = |ns: i64| format!("{:.3}", ns as f64 * 1e-9);
    let start = seconds(starts[k] - first_scan - half_period);
    let end = seconds(starts[k + 2] - first_scan + half_period);

    let tmp = tempfile::tempdir().unwrap();
    let of_original = process(
        &raw,
        &tmp.path().join("a"),
        &["--start", &start, "--end", &end],
    );
    let cut = tmp.path().join("window.mcap");
    let filtered = json_of(&scanrig(&[
        "filter",
        path(&raw),
        "-o",
        path(&cut),
        "--start",
        &start,
        "--end",
        &end,
        "--json",
    ]));
    assert!(filtered["output_bytes"].as_u64().unwrap() < std::fs::metadata(&raw).unwrap().len());
    let of_cut = process(&cut, &tmp.path().join("b"), &[]);
    assert_eq!(of_original["sweeps"], 3, "{of_original}");
    assert_eq!(of_cut["sweeps"], 3, "{of_cut}");

    let a = clouds(&tmp.path().join("a/processed.mcap"));
    let b = clouds(&tmp.path().join("b/processed.mcap"));
    for (i, (a, b)) in a.iter().zip(&b).enumerate() {
        let (ta, tb) = (a.header.stamp.as_nanos(), b.header.stamp.as_nanos());
        assert!(
            ta.abs_diff(tb) < 1_000_000,
            "sweep {i}: starts {ta} and {tb}"
        );
        assert!(
            ta.abs_diff(starts[k + i]) < 1_000_000,
            "sweep {i} is sweep {} of the whole",
            k + i
        );
        assert_eq!((a.height, a.width), (b.height, b.width), "sweep {i}");
        let mut distances: Vec<f32> = a
            .points_m
            .iter()
            .zip(&b.points_m)
            .filter(|(p, q)| p[0].is_finite() && q[0].is_finite())
            .map(|(p, q)| {
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
            })
            .collect();
        let valid_a = a.points_m.iter().filter(|p| p[0].is_finite()).count();
        let valid_b = b.points_m.iter().filter(|p| p[0].is_finite()).count();
        assert!(
            valid_a.abs_diff(valid_b) * 100 <= valid_a,
            "sweep {i}: {valid_a} and {valid_b} points"
        );
        distances.sort_by(f32::total_cmp);
        let p99 = distances[distances.len() * 99 / 100];
        assert!(p99 < 1e-3, "sweep {i}: 99 % of points within {p99} m");
    }
}
