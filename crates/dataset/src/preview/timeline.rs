//! A recording's timeline as SVG: one row per topic with its message rate over time, the
//! stretches a device fell silent (`scanrig.gaps`) in red, the topic's own silences longer
//! than ten of its median intervals in orange, and drop counts beside the topic's name.

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::manifest::Gap;

const WIDTH: f64 = 760.0;
const LABEL: f64 = 230.0;
const ROW: f64 = 34.0;
const TOP: f64 = 30.0;
const BINS: usize = 120;

/// One topic's log times (ns, sorted).
pub struct TopicTimes {
    pub topic: String,
    pub times_ns: Vec<u64>,
}

/// The SVG of a timeline from `start_ns` to `end_ns`.
pub fn svg(
    title: &str,
    start_ns: u64,
    end_ns: u64,
    topics: &[TopicTimes],
    drops: &BTreeMap<String, u64>,
    gaps: &[Gap],
) -> String {
    let span_ns = end_ns.saturating_sub(start_ns).max(1) as f64;
    let plot = WIDTH - LABEL - 10.0;
    let x = |t_ns: u64| LABEL + plot * (t_ns.saturating_sub(start_ns) as f64 / span_ns).min(1.0);
    let height = TOP + ROW * topics.len() as f64 + 30.0;
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        out,
        r#"<text x="6" y="16" font-size="13" font-weight="bold">{}</text>"#,
        escape(title)
    );
    for gap in gaps {
        let (a, b) = (x(gap.from_ns), x(gap.to_ns));
        let _ = writeln!(
            out,
            r#"<rect class="gap" x="{a:.1}" y="{TOP}" width="{:.1}" height="{:.1}" fill="red" fill-opacity="0.25"><title>{} silent: {}</title></rect>"#,
            (b - a).max(1.0),
            ROW * topics.len() as f64,
            escape(&gap.device),
            escape(&gap.reason)
        );
    }
    for (row, topic) in topics.iter().enumerate() {
        let y0 = TOP + ROW * row as f64;
        let dropped = drops.get(&topic.topic).copied().unwrap_or(0);
        let _ = writeln!(
            out,
            r#"<text x="6" y="{:.1}">{}</text>"#,
            y0 + 14.0,
            escape(&topic.topic)
        );
        let rate = rates_hz(&topic.times_ns, start_ns, end_ns);
        let peak = rate.iter().copied().fold(0.0, f64::max);
        let mean = mean_rate_hz(&topic.times_ns);
        let _ = write!(
            out,
            r##"<text x="6" y="{:.1}" fill="#555">{mean:.1} Hz"##,
            y0 + 27.0
        );
        if dropped > 0 {
            let _ = write!(
                out,
                r#"<tspan class="drops" fill="red" font-weight="bold">, {dropped} dropped</tspan>"#
            );
        }
        let _ = writeln!(out, "</text>");
        let _ = writeln!(
            out,
            r##"<line x1="{LABEL}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#ccc"/>"##,
            y0 + ROW - 4.0,
            LABEL + plot,
            y0 + ROW - 4.0
        );
        let points: Vec<String> = rate
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let px = LABEL + plot * (i as f64 + 0.5) / BINS as f64;
                let py = y0 + ROW - 4.0 - (ROW - 10.0) * r / peak.max(1e-9);
                format!("{px:.1},{py:.1}")
            })
            .collect();
        let _ = writeln!(
            out,
            r##"<polyline class="rate" points="{}" fill="none" stroke="#1f5fbf" stroke-width="1.5"/>"##,
            points.join(" ")
        );
        for (from, to) in silences(&topic.times_ns) {
            let (a, b) = (x(from), x(to));
            let _ = writeln!(
                out,
                r#"<rect class="silence" x="{a:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="orange" fill-opacity="0.6"/>"#,
                y0 + 2.0,
                (b - a).max(1.5),
                ROW - 8.0
            );
        }
    }
    let axis_y = TOP + ROW * topics.len() as f64 + 14.0;
    let span_s = span_ns * 1e-9;
    let step_s = tick_step_s(span_s);
    let mut t = 0.0;
    while t <= span_s + 1e-9 {
        let px = LABEL + plot * t / span_s.max(1e-9);
        let _ = writeln!(
            out,
            r#"<text x="{px:.1}" y="{axis_y:.1}" text-anchor="middle">{t:.0} s</text>"#
        );
        t += step_s;
    }
    out.push_str("</svg>\n");
    out
}

/// Messages per second in each of [`BINS`] equal bins.
fn rates_hz(times_ns: &[u64], start_ns: u64, end_ns: u64) -> Vec<f64> {
    let span_ns = end_ns.saturating_sub(start_ns).max(1);
    let mut counts = vec![0u64; BINS];
    for &t in times_ns {
        let bin = (t.saturating_sub(start_ns) as u128 * BINS as u128 / span_ns as u128) as usize;
        counts[bin.min(BINS - 1)] += 1;
    }
    let bin_s = span_ns as f64 * 1e-9 / BINS as f64;
    counts.iter().map(|&c| c as f64 / bin_s).collect()
}

fn mean_rate_hz(times_ns: &[u64]) -> f64 {
    match (times_ns.first(), times_ns.last()) {
        (Some(a), Some(b)) if b > a => (times_ns.len() - 1) as f64 / ((b - a) as f64 * 1e-9),
        _ => 0.0,
    }
}

/// Intervals longer than ten median intervals and 0.5 s: where the topic fell silent.
fn silences(times_ns: &[u64]) -> Vec<(u64, u64)> {
    let mut intervals: Vec<u64> = times_ns.windows(2).map(|w| w[1] - w[0]).collect();
    if intervals.len() < 3 {
        return Vec::new();
    }
    let mid = intervals.len() / 2;
    let median = *intervals.select_nth_unstable(mid).1;
    let limit = (median * 10).max(500_000_000);
    times_ns
        .windows(2)
        .filter(|w| w[1] - w[0] > limit)
        .map(|w| (w[0], w[1]))
        .collect()
}

/// A round tick spacing giving 4–10 ticks over `span_s`.
fn tick_step_s(span_s: f64) -> f64 {
    [
        1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0,
    ]
    .into_iter()
    .find(|step| span_s / step <= 10.0)
    .unwrap_or(7200.0)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_gaps_silences_and_drops() {
        // 10 Hz for 10 s with a 3 s hole from 4 s to 7 s.
        let times: Vec<u64> = (0..100u64)
            .map(|i| i * 100_000_000)
            .filter(|t| *t < 4_000_000_000 || *t >= 7_000_000_000)
            .collect();
        let topics = [TopicTimes {
            topic: "/urg/scan".into(),
            times_ns: times,
        }];
        let drops = BTreeMap::from([("/urg/scan".to_owned(), 12)]);
        let gaps = [Gap {
            device: "urg".into(),
            from_ns: 4_000_000_000,
            to_ns: 7_000_000_000,
            reason: "unplugged".into(),
        }];
        let svg = svg("a <test>", 0, 10_000_000_000, &topics, &drops, &gaps);
        assert!(svg.contains("a &lt;test&gt;"));
        assert_eq!(svg.matches(r#"class="gap""#).count(), 1);
        assert_eq!(svg.matches(r#"class="silence""#).count(), 1);
        assert!(svg.contains("12 dropped"));
        assert!(svg.contains("0 s") && svg.contains("10 s"));
    }
}
