//! Where datasets are pushed to and pulled from: a [`Location`] — an `s3://bucket/prefix` on
//! AWS or any S3-compatible server, or a local or mounted folder — opened as an
//! [`object_store`] store, so push, pull and the catalogue have one code path for both.
//!
//! S3 settings come from the standard AWS environment (`AWS_ACCESS_KEY_ID`,
//! `AWS_SECRET_ACCESS_KEY`, `AWS_SESSION_TOKEN`, `AWS_REGION` / `AWS_DEFAULT_REGION`,
//! `AWS_ENDPOINT_URL`), else from the shared profile files (`AWS_PROFILE`, default
//! `default`, in `~/.aws/credentials` and `~/.aws/config`, or `AWS_SHARED_CREDENTIALS_FILE`
//! and `AWS_CONFIG_FILE`). Credentials are handed to the client only: scanrig never writes,
//! logs or prints them.

mod profile;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use object_store::ObjectStore;
use object_store::aws::AmazonS3Builder;
use object_store::local::LocalFileSystem;
use object_store::path::Path as ObjectPath;

use crate::error::DatasetError;

/// A dataset's place: a folder or an S3 prefix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    Folder(PathBuf),
    S3 { bucket: String, prefix: String },
}

impl Location {
    /// `s3://bucket[/prefix]` or a folder path.
    pub fn parse(text: &str) -> Result<Location, DatasetError> {
        let bad = |reason: &str| DatasetError::BadLocation {
            location: text.to_owned(),
            url: text.to_owned(),
            reason: reason.to_owned(),
        };
        if let Some(rest) = text.strip_prefix("s3://") {
            let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
            if bucket.is_empty() {
                return Err(bad("no bucket name after s3://"));
            }
            let prefix = prefix.trim_matches('/');
            if prefix.split('/').any(|p| p == "..") {
                return Err(bad("`..` in an S3 prefix"));
            }
            return Ok(Location::S3 {
                bucket: bucket.to_owned(),
                prefix: prefix.to_owned(),
            });
        }
        if text.contains("://") {
            return Err(bad("only s3:// URLs and folder paths are supported"));
        }
        Ok(Location::Folder(PathBuf::from(text)))
    }
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Location::Folder(path) => write!(f, "{}", path.display()),
            Location::S3 { bucket, prefix } if prefix.is_empty() => write!(f, "s3://{bucket}"),
            Location::S3 { bucket, prefix } => write!(f, "s3://{bucket}/{prefix}"),
        }
    }
}

/// How to reach an S3 server.
#[derive(Debug, Clone, Default)]
pub struct StoreOptions {
    /// The server (`http://127.0.0.1:8333`); default `AWS_ENDPOINT_URL`, else AWS.
    pub endpoint: Option<String>,
}

/// An opened location: the store and the prefix every object name goes under.
#[derive(Clone)]
pub struct Store {
    pub store: Arc<dyn ObjectStore>,
    pub prefix: ObjectPath,
    pub location: Location,
    /// Where requests go, for error messages (`AWS` when the default).
    pub endpoint: String,
}

impl Store {
    /// Opens `location`; `create` makes a missing folder (for push).
    pub fn open(
        location: &Location,
        options: &StoreOptions,
        create: bool,
    ) -> Result<Store, DatasetError> {
        let failed = |message: String| DatasetError::Store {
            location: location.to_string(),
            message,
        };
        match location {
            Location::Folder(dir) => {
                if create {
                    std::fs::create_dir_all(dir).map_err(crate::error::io(dir))?;
                }
                let store = LocalFileSystem::new_with_prefix(dir)
                    .map_err(|e| failed(format!("not a folder scanrig can use: {e}")))?;
                Ok(Store {
                    store: Arc::new(store),
                    prefix: ObjectPath::default(),
                    location: location.clone(),
                    endpoint: dir.display().to_string(),
                })
            }
            Location::S3 { bucket, prefix } => {
                let (builder, endpoint) = s3_builder(bucket, options);
                let store = builder
                    .build()
                    .map_err(|e| failed(format!("S3 settings: {e}")))?;
                Ok(Store {
                    store: Arc::new(store),
                    prefix: ObjectPath::from(prefix.as_str()),
                    location: location.clone(),
                    endpoint,
                })
            }
        }
    }

    /// The object of manifest path `entry`.
    pub fn object(&self, entry: &str) -> ObjectPath {
        entry
            .split('/')
            .fold(self.prefix.clone(), |path, part| path.join(part))
    }

    /// A store error as a [`DatasetError`] that says what went wrong in a user's words.
    pub fn error(&self, object: Option<&str>, error: object_store::Error) -> DatasetError {
        let on = object.map_or(String::new(), |o| format!("{o}: "));
        let text = error.to_string();
        let refused = matches!(
            error,
            object_store::Error::PermissionDenied { .. }
                | object_store::Error::Unauthenticated { .. }
        ) || [
            "403 Forbidden",
            "401 Unauthorized",
            "InvalidAccessKeyId",
            "SignatureDoesNotMatch",
        ]
        .iter()
        .any(|sign| text.contains(sign));
        let message = if refused {
            format!(
                "{on}{} refused the credentials (check AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY or the AWS profile)",
                self.endpoint
            )
        } else if text.contains("NoSuchBucket")
            || (text.contains("list request") && text.contains("404 Not Found"))
        {
            format!("{on}the bucket does not exist on {}", self.endpoint)
        } else if let object_store::Error::NotFound { .. } = error {
            format!("{on}not found")
        } else if text.contains("error sending request") || text.contains("Connection refused") {
            format!(
                "{on}cannot reach {} (no connection after retrying)",
                self.endpoint
            )
        } else {
            format!("{on}{}", first_line(&text))
        };
        DatasetError::Store {
            location: self.location.to_string(),
            message,
        }
    }
}

fn first_line(text: &str) -> &str {
    text.lines().next().unwrap_or(text)
}

/// The S3 client's settings, and the endpoint they reach (for messages).
fn s3_builder(bucket: &str, options: &StoreOptions) -> (AmazonS3Builder, String) {
    let env = |key: &str| std::env::var(key).ok().filter(|v| !v.is_empty());
    // Client options first: setting them replaces the whole set, `allow_http` included.
    let mut builder = AmazonS3Builder::from_env()
        .with_client_options(
            object_store::ClientOptions::new()
                .with_connect_timeout(Duration::from_secs(5))
                .with_timeout(Duration::from_secs(300)),
        )
        .with_bucket_name(bucket);
    let endpoint = options
        .endpoint
        .clone()
        .or_else(|| env("AWS_ENDPOINT_URL_S3"))
        .or_else(|| env("AWS_ENDPOINT_URL"));
    if let Some(endpoint) = &endpoint {
        builder = builder
            .with_endpoint(endpoint.clone())
            .with_allow_http(endpoint.starts_with("http://"));
    }
    let from_files = profile::Profile::load();
    if env("AWS_ACCESS_KEY_ID").is_none()
        && let Some(credentials) = &from_files.credentials
    {
        builder = builder
            .with_access_key_id(credentials.access_key_id.clone())
            .with_secret_access_key(credentials.secret_access_key.clone());
        if let Some(token) = &credentials.session_token {
            builder = builder.with_token(token.clone());
        }
    }
    let region = env("AWS_REGION")
        .or_else(|| env("AWS_DEFAULT_REGION"))
        .or(from_files.region)
        .unwrap_or_else(|| "us-east-1".into());
    builder = builder
        .with_region(region)
        .with_retry(object_store::RetryConfig {
            max_retries: 3,
            retry_timeout: Duration::from_secs(30),
            ..Default::default()
        });
    (builder, endpoint.unwrap_or_else(|| "AWS S3".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_s3_urls_and_folders() {
        assert_eq!(
            Location::parse("s3://team-scans/site/a/").expect("parsed"),
            Location::S3 {
                bucket: "team-scans".into(),
                prefix: "site/a".into()
            }
        );
        assert_eq!(
            Location::parse("s3://b").expect("parsed").to_string(),
            "s3://b"
        );
        assert_eq!(
            Location::parse("/mnt/share/ds").expect("parsed"),
            Location::Folder("/mnt/share/ds".into())
        );
        for bad in ["s3://", "s3:///x", "gs://b/x", "s3://b/../x"] {
            assert!(Location::parse(bad).is_err(), "{bad} accepted");
        }
    }
}
