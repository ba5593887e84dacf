//! The crate graph is the architecture (`docs/architecture.md`, "Crates"): each library crate
//! depends on exactly the scanrig crates the table there names, and none on the simulator.
//! Adding an edge is a design change: make it here and in the table together.

use std::collections::BTreeSet;
use std::path::Path;

/// Each library crate's folder and the scanrig crates its `[dependencies]` name.
const GRAPH: &[(&str, &[&str])] = &[
    ("core", &[]),
    ("log", &["scanrig-core"]),
    ("urg", &["scanrig-core"]),
    ("devices", &["scanrig-core", "scanrig-log"]),
    (
        "sweep",
        &[
            "scanrig-core",
            "scanrig-log",
            "scanrig-urg",
            "scanrig-devices",
        ],
    ),
    (
        "calib",
        &["scanrig-core", "scanrig-devices", "scanrig-sweep"],
    ),
    (
        "sim",
        &[
            "scanrig-core",
            "scanrig-log",
            "scanrig-urg",
            "scanrig-devices",
        ],
    ),
    (
        "scanrig",
        &[
            "scanrig-core",
            "scanrig-log",
            "scanrig-urg",
            "scanrig-devices",
            "scanrig-sweep",
            "scanrig-calib",
        ],
    ),
    ("dataset", &["scanrig-core", "scanrig-log", "scanrig"]),
    (
        "batch",
        &[
            "scanrig-core",
            "scanrig-log",
            "scanrig-sweep",
            "scanrig",
            "scanrig-dataset",
        ],
    ),
];

fn scanrig_dependencies(manifest: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(manifest).unwrap_or_else(|e| panic!("{manifest:?}: {e}"));
    let value: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{manifest:?}: {e}"));
    value
        .get("dependencies")
        .and_then(toml::Value::as_table)
        .map(|deps| {
            deps.keys()
                .filter(|name| name.starts_with("scanrig"))
                .cloned()
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn each_library_crate_depends_on_the_crates_the_architecture_names() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates");
    for (folder, expected) in GRAPH {
        let found = scanrig_dependencies(&crates.join(folder).join("Cargo.toml"));
        let expected: BTreeSet<String> = expected.iter().map(|s| s.to_string()).collect();
        assert_eq!(found, expected, "crates/{folder}/Cargo.toml [dependencies]");
        assert!(
            !found.contains("scanrig-sim"),
            "crates/{folder} depends on the simulator"
        );
    }
}

#[test]
fn every_library_crate_is_in_the_graph() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates");
    let folders: BTreeSet<String> = std::fs::read_dir(&crates)
        .expect("crates/")
        .map(|entry| {
            entry
                .expect("an entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let listed: BTreeSet<String> = GRAPH.iter().map(|(f, _)| f.to_string()).collect();
    assert_eq!(folders, listed, "crates/ against the graph of this test");
}
