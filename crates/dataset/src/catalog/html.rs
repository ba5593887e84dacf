//! The catalogue as one static HTML page: the table, and each dataset's previews embedded
//! (as `data:` URLs), so the page opens anywhere without the bucket or the folders.

use std::collections::BTreeMap;
use std::fmt::Write;

use base64::Engine;

use super::CatalogRow;
use crate::files::media_type;

/// The page for `rows`, with the previews found in `previews` (bytes by location).
pub fn html(rows: &[CatalogRow], previews: &BTreeMap<String, Vec<u8>>) -> String {
    let mut out = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>scanrig catalogue</title>\n\
         <style>body{font-family:sans-serif;margin:1.5em}table{border-collapse:collapse}\
         td,th{border:1px solid #ccc;padding:4px 8px;vertical-align:top}th{background:#eee}\
         img{max-height:160px;margin:2px}</style></head><body>\n<h1>scanrig catalogue</h1>\n<table>\n\
         <tr><th>kind</th><th>name</th><th>start</th><th>duration</th><th>sweeps</th><th>size</th>\
         <th>devices</th><th>note</th><th>calibrations</th><th>processed</th><th>previews</th></tr>\n",
    );
    for r in rows {
        let mut pictures = String::new();
        for location in &r.previews {
            if let Some(bytes) = previews.get(location) {
                let data = base64::engine::general_purpose::STANDARD.encode(bytes);
                let _ = write!(
                    pictures,
                    "<img src=\"data:{};base64,{data}\" alt=\"{}\">",
                    media_type(location),
                    escape(location)
                );
            }
        }
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td title=\"{}\">{}</td><td>{}</td><td>{:.1} s</td><td>{}</td><td>{:.1} MB</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{pictures}</td></tr>",
            r.kind,
            escape(&r.location),
            escape(&r.name),
            escape(r.start.as_deref().unwrap_or("")),
            r.duration_s,
            r.sweeps,
            r.bytes as f64 / 1e6,
            escape(&r.devices.join(", ")),
            escape(r.note.as_deref().unwrap_or("")),
            escape(&r.calibrations.join(", ")),
            r.processed,
        );
    }
    out.push_str("</table>\n</body></html>\n");
    out
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
