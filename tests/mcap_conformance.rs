//! Every option of the MCAP specification, read record for record: files written
//! independently by Python's `mcap` package (`tools/write_mcap_conformance.py`: chunked and
//! unchunked; zstd, lz4 and uncompressed chunks; with and without summary, summary offsets,
//! statistics, chunk and message indexes, repeated records, CRCs; padding and unknown opcodes;
//! schemaless channels, several channels per schema, messages out of log-time order,
//! attachments and metadata anywhere) and by scanrig's writer. For each file:
//!
//! * `LogReader` (owned messages and the borrowing cursor, unfiltered and filtered) returns
//!   exactly the messages Python's `mcap` reads, in log-time order, and the same metadata
//!   records and attachments;
//! * `scanrig info` reports the right message, attachment and metadata counts and `complete`;
//! * `scanrig recover`'s output, re-read by Python's `mcap`, holds the same messages,
//!   attachments and metadata, and keeps the input's profile and library unless scanrig
//!   wrote the input.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use common::{json_of, python, run_python_tool, scanrig};
use scanrig_log::{
    AttachmentTimes, ChunkCompression, FileHeader, Filter, LogReader, LogWriter, MessageTimes,
    WriterOptions,
};
use serde_json::Value;

/// One message as both sides print it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Row {
    log_time: u64,
    topic: String,
    schema: String,
    message_encoding: String,
    publish_time: u64,
    sequence: u32,
    data: String,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// What Python's `mcap` reads from each file (`tools/dump_mcap.py`), in the order given.
fn python_dumps(python: &Path, files: &[&Path]) -> Vec<Value> {
    let out = run_python_tool(python, "dump_mcap.py", files);
    let parsed: Value = serde_json::from_str(&out).expect("dump_mcap.py prints JSON");
    parsed.as_array().expect("a list").clone()
}

/// The messages of a dump, in log-time order (the file's order among equal times).
fn python_rows(dump: &Value) -> Vec<Row> {
    let mut rows: Vec<Row> = dump["messages"]
        .as_array()
        .expect("messages")
        .iter()
        .map(|m| Row {
            log_time: m["log_time"].as_u64().unwrap(),
            topic: m["topic"].as_str().unwrap().to_owned(),
            schema: m["schema"].as_str().unwrap().to_owned(),
            message_encoding: m["message_encoding"].as_str().unwrap().to_owned(),
            publish_time: m["publish_time"].as_u64().unwrap(),
            sequence: m["sequence"].as_u64().unwrap() as u32,
            data: m["data"].as_str().unwrap().to_owned(),
        })
        .collect();
    rows.sort_by_key(|r| r.log_time);
    rows
}

fn row(m: &scanrig_log::MessageView<'_>) -> Row {
    Row {
        log_time: m.log_time_ns,
        topic: m.topic().to_owned(),
        schema: m.schema_name().unwrap_or("").to_owned(),
        message_encoding: m.channel().message_encoding.clone(),
        publish_time: m.publish_time_ns,
        sequence: m.sequence,
        data: hex(m.data),
    }
}

fn scanrig_rows(paths: &[&Path], filter: &Filter) -> Vec<Row> {
    let reader = LogReader::open(paths).expect("opens");
    let owned: Vec<Row> = reader
        .messages(filter)
        .map(|m| row(&m.expect("readable").view()))
        .collect();
    let mut cursor = reader.cursor(filter);
    let mut borrowed = Vec::new();
    while let Some(m) = cursor.next() {
        borrowed.push(row(&m.expect("readable")));
    }
    assert_eq!(owned, borrowed, "owned and borrowed reads differ");
    owned
}

/// Attachments and metadata of a dump, sorted, for comparing two files.
fn side_records(dump: &Value) -> (Vec<Value>, Vec<Value>) {
    let sorted = |key: &str| {
        let mut v = dump[key].as_array().expect(key).clone();
        v.sort_by_key(|x| x.to_string());
        v
    };
    (sorted("attachments"), sorted("metadata"))
}

struct Expected {
    messages: u64,
    attachments: usize,
    metadata: usize,
    topics: BTreeMap<String, u64>,
}

fn check_file(python: &Path, path: &Path, expected: &Expected, dir: &Path) {
    let name = path.display();
    let dump = python_dumps(python, &[path]).remove(0);
    let rows = python_rows(&dump);
    assert_eq!(
        rows.len() as u64,
        expected.messages,
        "{name}: Python's count"
    );

    // The reader, unfiltered and through a topic and time filter.
    assert_eq!(scanrig_rows(&[path], &Filter::default()), rows, "{name}");
    let (start, end) = (rows[5].log_time, rows[30].log_time);
    let filter = Filter {
        start_ns: Some(start),
        end_ns: Some(end),
        ..Filter::topics(["/conformance/b"])
    };
    let wanted: Vec<Row> = rows
        .iter()
        .filter(|r| r.topic == "/conformance/b" && r.log_time >= start && r.log_time < end)
        .cloned()
        .collect();
    assert!(!wanted.is_empty());
    assert_eq!(scanrig_rows(&[path], &filter), wanted, "{name} filtered");

    // Picks: of /conformance/b only a few of its log times, all of the other topics.
    let picked: BTreeSet<u64> = rows
        .iter()
        .filter(|r| r.topic == "/conformance/b")
        .map(|r| r.log_time)
        .step_by(7)
        .take(3)
        .collect();
    assert!(!picked.is_empty());
    let filter = Filter {
        picks: [("/conformance/b".to_owned(), picked.clone())].into(),
        ..Filter::default()
    };
    let wanted: Vec<Row> = rows
        .iter()
        .filter(|r| r.topic != "/conformance/b" || picked.contains(&r.log_time))
        .cloned()
        .collect();
    assert_eq!(scanrig_rows(&[path], &filter), wanted, "{name} picked");

    // Metadata and attachments through the reader.
    let reader = LogReader::open(&[path]).unwrap();
    let mut metadata: Vec<Value> = reader
        .metadata()
        .unwrap()
        .into_iter()
        .map(|m| serde_json::json!({"name": m.name, "metadata": m.metadata}))
        .collect();
    metadata.sort_by_key(|x| x.to_string());
    let mut attachments: Vec<Value> = reader
        .attachments()
        .unwrap()
        .into_iter()
        .map(|a| {
            serde_json::json!({
                "name": a.name,
                "media_type": a.media_type,
                "log_time": a.log_time,
                "create_time": a.create_time,
                "data": hex(&a.data),
            })
        })
        .collect();
    attachments.sort_by_key(|x| x.to_string());
    assert_eq!((attachments, metadata), side_records(&dump), "{name}");

    // `scanrig info`.
    let info = json_of(&scanrig(&["info", "--json", path.to_str().unwrap()]));
    let info = &info[0];
    assert_eq!(info["complete"], true, "{name}: {info}");
    assert_eq!(info["messages"], expected.messages, "{name}");
    assert_eq!(
        info["attachments"].as_array().unwrap().len(),
        expected.attachments,
        "{name}"
    );
    assert_eq!(
        info["metadata"].as_array().unwrap().len(),
        expected.metadata,
        "{name}"
    );
    assert_eq!(info["profile"], dump["profile"], "{name}");
    let topics: BTreeMap<String, u64> = info["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["topic"].as_str().unwrap().to_owned(),
                t["count"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(topics, expected.topics, "{name}");

    // `scanrig recover` loses nothing, and Python reads the same records from its output.
    let out = dir.join(format!(
        "{}.recovered.mcap",
        path.file_stem().unwrap().to_string_lossy()
    ));
    let report = json_of(&scanrig(&[
        "recover",
        path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(report["messages"], expected.messages, "{name}: {report}");
    let recovered = python_dumps(python, &[&out]).remove(0);
    assert_eq!(python_rows(&recovered), rows, "{name}: recovered messages");
    assert_eq!(side_records(&recovered), side_records(&dump), "{name}");
    let input_header = FileHeader {
        profile: dump["profile"].as_str().unwrap().to_owned(),
        library: dump["library"].as_str().unwrap().to_owned(),
    };
    let kept = if input_header.is_scanrig() {
        FileHeader::default()
    } else {
        input_header
    };
    assert_eq!(recovered["profile"], kept.profile.as_str(), "{name}");
    assert_eq!(recovered["library"], kept.library.as_str(), "{name}");
}

#[test]
fn files_of_every_option_written_by_python_mcap_read_record_for_record() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let manifest = run_python_tool(&python, "write_mcap_conformance.py", &[dir.path()]);
    let manifest: Value = serde_json::from_str(&manifest).expect("a JSON manifest");
    let entries = manifest.as_array().unwrap();
    let compressions: std::collections::BTreeSet<&str> = entries
        .iter()
        .map(|e| e["compression"].as_str().unwrap())
        .collect();
    assert_eq!(compressions, ["lz4", "none", "zstd"].into());
    assert!(entries.len() >= 28, "{} files", entries.len());
    for entry in entries {
        let expected = Expected {
            messages: entry["messages"].as_u64().unwrap(),
            attachments: entry["attachments"].as_u64().unwrap() as usize,
            metadata: entry["metadata"].as_u64().unwrap() as usize,
            topics: entry["topics"]
                .as_object()
                .unwrap()
                .iter()
                .map(|(t, n)| (t.clone(), n.as_u64().unwrap()))
                .collect(),
        };
        let path = PathBuf::from(entry["file"].as_str().unwrap());
        let indexed = LogReader::open(&[&path]).unwrap().all_indexed();
        assert_eq!(
            indexed,
            entry["indexed"],
            "{}: read through its chunk indexes",
            path.display()
        );
        check_file(&python, &path, &expected, dir.path());
    }
}

/// The same kind of content through scanrig's writer: out of log-time order, a schemaless
/// channel, two channels on one schema, attachments and metadata before, between and after.
fn write_with_scanrig(path: &Path, compression: ChunkCompression) -> Expected {
    let options = WriterOptions {
        chunk_size: 700,
        compression,
        ..WriterOptions::default()
    };
    let writer = LogWriter::create(path, options).unwrap();
    let schema = (
        "conformance_msgs/msg/Reading",
        "ros2msg",
        &b"float64 value\n"[..],
    );
    let channels = [
        writer
            .add_raw_channel(
                "/conformance/a",
                Some(schema),
                "cdr",
                [("qos".into(), "reliable".into())].into(),
            )
            .unwrap(),
        writer
            .add_raw_channel("/conformance/b", Some(schema), "cdr", BTreeMap::new())
            .unwrap(),
        writer
            .add_raw_channel("/conformance/raw", None, "json", BTreeMap::new())
            .unwrap(),
    ];
    let t0 = 1_700_000_000_000_000_000u64;
    writer
        .write_metadata("first", [("where".into(), "before".into())].into())
        .unwrap();
    writer
        .attach("before.txt", "text/plain", t0, b"first")
        .unwrap();
    let mut topics = BTreeMap::new();
    for i in 0..48u64 {
        let (block, k) = (i / 6, i % 6);
        let t = t0 + block * 40_000_000 + (5 - k) * 9_000_000;
        let data: Vec<u8> = (0..(i * 13 % 150)).map(|j| (i * 31 + j) as u8).collect();
        let times = MessageTimes {
            log_time_ns: t,
            publish_time_ns: t - 1_000 * i,
        };
        writer
            .write_raw(channels[(i % 3) as usize], Some(i as u32), times, &data)
            .unwrap();
        let topic = ["/conformance/a", "/conformance/b", "/conformance/raw"][(i % 3) as usize];
        *topics.entry(topic.to_owned()).or_default() += 1;
        if i == 24 {
            writer.write_metadata("middle", BTreeMap::new()).unwrap();
            let times = AttachmentTimes {
                log_time_ns: t,
                create_time_ns: 0,
            };
            writer
                .attach_with_times("middle.bin", "application/octet-stream", times, &[1, 2, 3])
                .unwrap();
        }
    }
    writer.write_metadata("last", BTreeMap::new()).unwrap();
    writer
        .attach("after.txt", "text/plain", t0 + 1_000_000_000, b"")
        .unwrap();
    writer.finish().unwrap();
    Expected {
        messages: 48,
        attachments: 3,
        metadata: 3,
        topics,
    }
}

#[test]
fn files_written_by_scanrig_read_the_same_in_python_mcap_and_scanrig() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (name, compression) in [
        ("scanrig-zstd.mcap", ChunkCompression::Zstd(3)),
        ("scanrig-lz4.mcap", ChunkCompression::Lz4),
        ("scanrig-none.mcap", ChunkCompression::None),
    ] {
        let path = dir.path().join(name);
        let expected = write_with_scanrig(&path, compression);
        check_file(&python, &path, &expected, dir.path());
    }
}
