//! rosbag2 folders as recordings: a recording of the virtual rig converted by the `rosbags`
//! Python package (`tools/mcap_to_rosbag2.py`, raw CDR passed through) into bags of both
//! storage plugins, `sqlite3` (`.db3`) and `mcap`. Each bag reads back message for message
//! like the MCAP it came from, `scanrig info` reports it, `scanrig process` turns it into
//! the same points as the MCAP, and `scanrig filter` into one MCAP file with every message. Broken bags are refused with the file and the reason.

mod common;
mod sweep_support;

use std::collections::BTreeSet;
use std::path::Path;

use common::{json_of, python, run_python_tool, scanrig};
use scanrig_core::contract::processed_topics;
use scanrig_log::{Filter, LogReader};
use sweep_support::{SessionConfig, record_session};

/// (topic, log time, CDR bytes) of every message, in log-time order.
fn messages(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    messages_with(path, &Filter::default())
}

/// (topic, log time, CDR bytes) of the messages `filter` selects, in log-time order.
fn messages_with(path: &Path, filter: &Filter) -> Vec<(String, u64, Vec<u8>)> {
    LogReader::open(&[path])
        .expect("opens")
        .messages(filter)
        .map(|m| {
            let m = m.expect("readable");
            (m.topic().to_owned(), m.log_time_ns, m.data)
        })
        .collect()
}

/// The bytes of every processed sweep cloud.
fn sweep_clouds(out_dir: &Path) -> Vec<Vec<u8>> {
    let processed = out_dir.join("processed.mcap");
    LogReader::open(&[&processed])
        .expect("processed.mcap opens")
        .messages(&Filter::topics([processed_topics::POINTS]))
        .map(|m| m.expect("readable").data)
        .collect()
}

fn process(input: &Path, calibration: &Path, out_dir: &Path) -> serde_json::Value {
    json_of(&scanrig(&[
        "process",
        input.to_str().unwrap(),
        "-c",
        calibration.to_str().unwrap(),
        "-o",
        out_dir.to_str().unwrap(),
        "--json",
    ]))
}

#[test]
fn bags_of_both_storages_read_and_process_like_the_mcap_they_came_from() {
    let Some(python) = python() else { return };
    let session = record_session(&SessionConfig {
        ideal: false,
        seconds: 8.0,
        poll_hz: 100.0,
        sweep: None,
        scene: None,
    });
    let dir = session.dir.path();
    let calibration = dir.join("calibration.toml");
    session
        .calibration(false)
        .save(&calibration)
        .expect("saved");
    let original = messages(&session.path);
    let original_info = &json_of(&scanrig(&[
        "info",
        "--json",
        session.path.to_str().unwrap(),
    ]))[0];
    let reference = process(&session.path, &calibration, &dir.join("out_reference"));
    let reference_clouds = sweep_clouds(&dir.join("out_reference"));
    assert!(reference["sweeps"].as_u64().unwrap() >= 2, "{reference}");

    for (storage, extension) in [("sqlite3", "db3"), ("mcap", "mcap")] {
        let bag = dir.join(format!("bag_{storage}"));
        run_python_tool(
            &python,
            "mcap_to_rosbag2.py",
            &[&session.path, &bag, Path::new(storage)],
        );
        let storage_files: Vec<_> = std::fs::read_dir(&bag)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == extension))
            .collect();
        assert_eq!(storage_files.len(), 1, "{storage}: {storage_files:?}");

        // Message for message, in the same order.
        let read = messages(&bag);
        assert_eq!(read.len(), original.len(), "{storage}");
        assert!(
            read == original,
            "{storage}: the bag's messages differ from the MCAP's"
        );
        // Picks: of /urg/scip only every 50th log time.
        let scip_times: BTreeSet<u64> = original
            .iter()
            .filter(|(topic, ..)| topic == "/urg/scip")
            .map(|(_, t, _)| *t)
            .step_by(50)
            .collect();
        let picks = Filter {
            picks: [("/urg/scip".to_owned(), scip_times.clone())].into(),
            ..Filter::default()
        };
        let picked: Vec<_> = original
            .iter()
            .filter(|(topic, t, _)| topic != "/urg/scip" || scip_times.contains(t))
            .cloned()
            .collect();
        assert!(scip_times.len() >= 2 && picked.len() < original.len());
        assert!(
            messages_with(&bag, &picks) == picked,
            "{storage}: the bag's picked messages differ from the MCAP's"
        );
        // Only the last frame: the pages before it hold no picked row, yet reading goes on.
        let last = original
            .iter()
            .rfind(|(topic, ..)| topic == "/urg/scip")
            .unwrap();
        let only_last = Filter {
            picks: [("/urg/scip".to_owned(), BTreeSet::from([last.1]))].into(),
            ..Filter::topics(["/urg/scip"])
        };
        assert_eq!(
            messages_with(&bag, &only_last),
            vec![last.clone()],
            "{storage}"
        );

        // `scanrig info` on the folder.
        let info = &json_of(&scanrig(&["info", "--json", bag.to_str().unwrap()]))[0];
        assert_eq!(info["storage"], format!("rosbag2 {storage}"), "{info}");
        assert_eq!(info["complete"], true, "{info}");
        assert_eq!(info["messages"], original_info["messages"], "{storage}");
        let counts = |i: &serde_json::Value| -> Vec<(String, u64)> {
            i["topics"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|t| t["count"].as_u64().unwrap() > 0)
                .map(|t| {
                    (
                        t["topic"].as_str().unwrap().into(),
                        t["count"].as_u64().unwrap(),
                    )
                })
                .collect()
        };
        assert_eq!(counts(info), counts(original_info), "{storage}");
        let metadata: Vec<&str> = info["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["name"].as_str().unwrap())
            .collect();
        assert!(metadata.contains(&"scanrig.urg"), "{storage}: {metadata:?}");

        // `scanrig process` on the folder: the same sweeps, point for point.
        let out = dir.join(format!("out_{storage}"));
        let report = process(&bag, &calibration, &out);
        assert_eq!(report["sweeps"], reference["sweeps"], "{storage}");
        assert_eq!(report["points"], reference["points"], "{storage}");
        let clouds = sweep_clouds(&out);
        assert_eq!(clouds.len(), reference_clouds.len(), "{storage}");
        assert!(
            clouds == reference_clouds,
            "{storage}: the sweep clouds differ"
        );

        // `scanrig filter` on the folder: one MCAP file with every message, naming the bag's
        // files by SHA-256.
        let merged = dir.join(format!("from_{storage}.mcap"));
        let filtered = json_of(&scanrig(&[
            "filter",
            bag.to_str().unwrap(),
            "-o",
            merged.to_str().unwrap(),
            "--json",
        ]));
        let hashed: Vec<&str> = filtered["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|i| i["file"].as_str().unwrap())
            .collect();
        assert_eq!(hashed.len(), 2, "{storage}: {filtered}");
        assert!(
            hashed[0].ends_with("metadata.yaml") && hashed[1].ends_with(extension),
            "{storage}: {hashed:?}"
        );
        assert!(
            messages(&merged) == original,
            "{storage}: the filtered bag's messages differ from the MCAP's"
        );
    }
}

#[test]
fn a_folder_without_metadata_or_a_bag_missing_or_not_sqlite_storage_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    std::fs::create_dir(&bag).unwrap();
    let out = scanrig(&["info", bag.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no metadata.yaml"), "{stderr}");

    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: sqlite3\n  \
         relative_file_paths:\n  - bag_0.db3\n",
    )
    .unwrap();
    let out = scanrig(&["info", bag.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("metadata.yaml") && stderr.contains("bag_0.db3"),
        "{stderr}"
    );

    std::fs::write(bag.join("bag_0.db3"), b"these bytes are not SQLite at all").unwrap();
    let out = scanrig(&["info", bag.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bag_0.db3") && stderr.contains("rosbag2 SQLite"),
        "{stderr}"
    );
}
