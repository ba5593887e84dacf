//! Recordings named by `s3://` URLs: the log reader opens them through
//! [`RemoteRecordings`], installed once the command line names one.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use scanrig_dataset::remote::RemoteRecordings;
use scanrig_log::source::is_url;

use super::dataset::EndpointArgs;

/// Installs the opener of `s3://` URLs when one of `inputs` is a URL; returns it, for the
/// bytes it fetched.
pub fn open_urls<'a>(
    inputs: impl IntoIterator<Item = &'a PathBuf>,
    endpoint: &EndpointArgs,
) -> anyhow::Result<Option<Arc<RemoteRecordings>>> {
    if !inputs.into_iter().any(|p| is_url(Path::new(p))) {
        return Ok(None);
    }
    let opener = Arc::new(RemoteRecordings::new(endpoint.options())?);
    scanrig_log::set_remote_opener(opener.clone());
    Ok(Some(opener))
}
