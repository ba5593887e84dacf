//! Names of the data contract that more than one crate must agree on.

use std::path::PathBuf;

/// The directory of the virtual rig's stable device paths: `$XDG_RUNTIME_DIR/scanrig-sim/`,
/// else `scanrig-sim/` in the temp dir. The recorder resolves `sim:` device names there.
pub fn virtual_rig_dir() -> PathBuf {
    std::env::var_os("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir)
        .join("scanrig-sim")
}
