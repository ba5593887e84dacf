//! The AWS shared profile files: `credentials` and `config` (INI), the profile named by
//! `AWS_PROFILE` (default `default`). In `config` a profile's section is `[profile NAME]`,
//! except `[default]`.

use std::path::PathBuf;

/// A key pair (and session token) from a profile.
pub struct Credentials {
    pub access_key_id: String,
    pub secret_access_key: String,
    pub session_token: Option<String>,
}

/// What the profile files say for the chosen profile.
#[derive(Default)]
pub struct Profile {
    pub credentials: Option<Credentials>,
    pub region: Option<String>,
}

impl Profile {
    /// Reads the files; missing or unreadable files give nothing.
    pub fn load() -> Profile {
        let env = |key: &str| std::env::var_os(key).filter(|v| !v.is_empty());
        let home = env("HOME").map(PathBuf::from);
        let file = |var: &str, name: &str| {
            env(var)
                .map(PathBuf::from)
                .or_else(|| home.as_ref().map(|h| h.join(".aws").join(name)))
        };
        let name = std::env::var("AWS_PROFILE").unwrap_or_else(|_| "default".into());
        let config_section = if name == "default" {
            name.clone()
        } else {
            format!("profile {name}")
        };
        let read = |path: Option<PathBuf>| path.and_then(|p| ini::Ini::load_from_file(p).ok());
        let credentials_file = read(file("AWS_SHARED_CREDENTIALS_FILE", "credentials"));
        let config_file = read(file("AWS_CONFIG_FILE", "config"));
        let get = |ini: &Option<ini::Ini>, section: &str, key: &str| {
            ini.as_ref()
                .and_then(|i| i.section(Some(section)))
                .and_then(|s| s.get(key))
                .map(str::to_owned)
        };
        let key = |k: &str| {
            get(&credentials_file, &name, k).or_else(|| get(&config_file, &config_section, k))
        };
        let credentials = match (key("aws_access_key_id"), key("aws_secret_access_key")) {
            (Some(access_key_id), Some(secret_access_key)) => Some(Credentials {
                access_key_id,
                secret_access_key,
                session_token: key("aws_session_token"),
            }),
            _ => None,
        };
        Profile {
            credentials,
            region: get(&config_file, &config_section, "region"),
        }
    }
}
