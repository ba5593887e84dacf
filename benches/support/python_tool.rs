//! The independent references the benches time scanrig against: a script of `tools/` run by
//! the Python of `SCANRIG_PYTHON` on a case file.

use std::ffi::OsString;
use std::path::Path;

/// The Python with the reference packages, or `None` (the comparison is then skipped).
pub fn python() -> Option<OsString> {
    std::env::var_os("SCANRIG_PYTHON")
}

/// Runs `tools/<tool> CASE --repeat 5` (each script reports the fastest of its five runs)
/// and returns the JSON object it prints.
pub fn run_fastest_of_5(python: &OsString, tool: &str, case: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tools")
        .join(tool);
    let out = std::process::Command::new(python)
        .arg(script)
        .arg(case)
        .args(["--repeat", "5"])
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{tool}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}
