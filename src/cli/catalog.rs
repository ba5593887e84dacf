//! `scanrig catalog ROOT...`: runs [`scanrig_dataset::catalog()`] and prints a table, JSON or
//! CSV, and optionally writes the HTML page.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use scanrig_dataset::Location;
use scanrig_dataset::catalog::{self, CatalogRow};

use super::dataset::EndpointArgs;

#[derive(Debug, Args)]
pub struct CatalogArgs {
    /// Folders or s3://BUCKET/PREFIX URLs to list.
    #[arg(required = true)]
    pub roots: Vec<String>,
    #[command(flatten)]
    pub endpoint: EndpointArgs,
    /// Print the rows as a JSON array.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,
    /// Print the rows as CSV.
    #[arg(long)]
    pub csv: bool,
    /// Also write one static HTML page with the table and the previews.
    #[arg(long, value_name = "FILE")]
    pub html: Option<PathBuf>,
}

pub fn run(args: &CatalogArgs) -> anyhow::Result<ExitCode> {
    let roots = args
        .roots
        .iter()
        .map(|r| Location::parse(r))
        .collect::<Result<Vec<_>, _>>()?;
    let found = catalog::catalog(&roots, &args.endpoint.options(), args.html.is_some())?;
    if let Some(path) = &args.html {
        std::fs::write(path, catalog::html(&found.rows, &found.previews))
            .with_context(|| format!("{}: writing the catalogue page", path.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&found.rows)?);
    } else if args.csv {
        print!("{}", catalog::csv(&found.rows)?);
    } else {
        print!("{}", table(&found.rows));
    }
    Ok(ExitCode::SUCCESS)
}

/// The rows as aligned text.
fn table(rows: &[CatalogRow]) -> String {
    let mut out = format!(
        "{:<9} {:<28} {:<20} {:>9} {:>6} {:>9}  {:<24} {}\n",
        "kind", "name", "start", "duration", "sweeps", "size", "devices", "note"
    );
    for r in rows {
        out += &format!(
            "{:<9} {:<28} {:<20} {:>7.1} s {:>6} {:>6.1} MB  {:<24} {}\n",
            r.kind,
            r.name,
            r.start.as_deref().unwrap_or("-"),
            r.duration_s,
            r.sweeps,
            r.bytes as f64 / 1e6,
            r.devices.join(", "),
            r.note.as_deref().unwrap_or("")
        );
        out += &format!(
            "          {}  calibrations: {}  processed: {}\n",
            r.location,
            if r.calibrations.is_empty() {
                "-".to_owned()
            } else {
                r.calibrations.join(", ")
            },
            r.processed
        );
    }
    out
}
