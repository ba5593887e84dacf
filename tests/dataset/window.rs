//! A time window cut out of the demo recording with `scanrig filter` processes to the sweeps
//! the whole recording makes over that window: the same sweeps, starting at the same instants,
//! with the same points (the cut keeps every clock sample, so it is timed by the original's
//! clock). `scanrig process --start --end` on the original makes those sweeps too, timed by
//! the clock of the stretch it reads.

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

/// How near a sweep boundary a scan may fall to either sweep: `process --start --end` fits
/// the clock over the stretch it reads, which differs from the whole recording's fit by up to
/// a millisecond near the stretch's edges, so a scan that close to a boundary is in one sweep
/// of the whole and in its neighbour in the window. The window is placed where every
/// boundary has this much room.
const BOUNDARY_ROOM_NS: i64 = 2_000_000;

/// The cut is timed by the original's clock samples; what differs is the scans' envelope the
/// clock's shape rests on (measured: 99 % of points within 0.14 mm of the whole's).
const CUT_P99_M: f32 = 0.5e-3;

/// A window's clock rests on the one or two TM1 bursts of its stretch: a millisecond of clock
/// error moves a point 2.6 mm at 5 m under a 30 °/s nod (measured: within 0.52 mm).
const WINDOW_P99_M: f32 = 2.0e-3;

/// The 99th percentile of the distances between the points both clouds have.
fn p99_distance_m(a: &DecodedCloud, b: &DecodedCloud) -> f32 {
    let mut distances: Vec<f32> = a
        .points_m
        .iter()
        .zip(&b.points_m)
        .filter(|(p, q)| p[0].is_finite() && q[0].is_finite())
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .collect();
    distances.sort_by(f32::total_cmp);
    distances[distances.len() * 99 / 100]
}

/// `made` is `whole`, the sweep of the whole recording: same start, grid and points within
/// `p99_m` (99 % of them), and no more than 1 % of points more or fewer.
fn assert_same_sweep(what: &str, made: &DecodedCloud, whole: &DecodedCloud, p99_m: f32) {
    let (t, t_whole) = (made.header.stamp.as_nanos(), whole.header.stamp.as_nanos());
    assert!(
        t.abs_diff(t_whole) < 1_000_000,
        "{what}: starts at {t}, the whole recording's sweep at {t_whole}"
    );
    assert_eq!(
        (made.height, made.width),
        (whole.height, whole.width),
        "{what}"
    );
    let valid = |c: &DecodedCloud| c.points_m.iter().filter(|p| p[0].is_finite()).count();
    let (n, n_whole) = (valid(made), valid(whole));
    assert!(
        n.abs_diff(n_whole) * 100 <= n_whole,
        "{what}: {n} points, the whole recording's sweep {n_whole}"
    );
    let p99 = p99_distance_m(made, whole);
    assert!(
        p99 < p99_m,
        "{what}: 99 % of points within {p99} m of the whole recording's"
    );
}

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
fn a_filtered_window_processes_to_the_whole_recordings_sweeps_of_that_window() {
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
    // Three sweeps whose boundaries are clear of the scans, the nearest such to the
    // recording's middle (the scans' phase against the sweeps drifts, so clear runs come and
    // go along a recording); the window's edges lie half a sweep before the first and after
    // the last one's start.
    let clear = boundaries_with_room(&raw);
    assert_eq!(
        clear.len(),
        all.len(),
        "sweeps of raw.mcap and processed.mcap"
    );
    let mut candidates: Vec<usize> = (1..all.len() - 3).collect();
    candidates.sort_by_key(|&k| k.abs_diff(all.len() / 2));
    let k = candidates
        .into_iter()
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

    let window = clouds(&tmp.path().join("a/processed.mcap"));
    let cut = clouds(&tmp.path().join("b/processed.mcap"));
    for (i, whole) in all[k..k + 3].iter().enumerate() {
        assert_same_sweep(&format!("sweep {i} of the cut"), &cut[i], whole, CUT_P99_M);
        assert_same_sweep(
            &format!("sweep {i} of the window"),
            &window[i],
            whole,
            WINDOW_P99_M,
        );
    }
}
