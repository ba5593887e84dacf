//! The stretch of a recording that `--start` / `--end` need read: from [`LEAD_NS`] before
//! the start to [`crate::jobs::filter::SWEEP_TAIL_NS`] after the END event of the last sweep
//! that starts before the end. Only the chunks of that stretch are loaded, so a window of a
//! long recording (or of one in object storage) reads a fraction of it. The clock is fitted
//! over the stretch, whose clock samples are all a window reads: reading every sample would
//! mean loading every chunk. (A cut made by `scanrig filter` keeps every clock sample, and so
//! is timed as the whole recording is.)

use scanrig_core::contract::topics;
use scanrig_log::msg::scanrig_msgs::SweepEvent;
use scanrig_log::{Filter, LogError, LogReader};

use crate::jobs::filter::SWEEP_TAIL_NS;

/// Read before the window's start: the TM1 bursts and servo polls that time its first
/// sweep's scans.
pub const LEAD_NS: u64 = 5_000_000_000;

/// What a window reads.
pub struct Window {
    /// The messages to read (every topic).
    pub filter: Filter,
    /// Log time of the recording's first scan, the zero of `--start` / `--end`.
    pub first_scan_log_ns: u64,
    /// Log time of the first scan inside the stretch.
    pub first_scan_inside_log_ns: u64,
}

/// The stretch `start_s` / `end_s` need; None without either, in a recording without scans,
/// or when the stretch holds no scan (everything is read, and the sweep selection then says
/// where the recording's sweeps are).
pub fn window(
    reader: &LogReader,
    start_s: Option<f64>,
    end_s: Option<f64>,
) -> Result<Option<Window>, LogError> {
    if start_s.is_none() && end_s.is_none() {
        return Ok(None);
    }
    let Some(first) = reader.messages(&Filter::topics([topics::SCIP])).next() else {
        return Ok(None);
    };
    let first_scan_log_ns = first?.log_time_ns;
    let at = |s: f64| first_scan_log_ns.saturating_add_signed((s * 1e9).round() as i64);
    let start_ns = start_s.map(|s| at(s).saturating_sub(LEAD_NS));
    let end_ns = match end_s {
        None => None,
        Some(end) => last_sweep_end(reader, start_ns, at(end))?
            .map(|sweep_end| sweep_end.max(at(end)).saturating_add(SWEEP_TAIL_NS)),
    };
    let filter = Filter {
        start_ns,
        end_ns,
        ..Filter::default()
    };
    let scans_inside = Filter {
        topics: Filter::topics([topics::SCIP]).topics,
        ..filter.clone()
    };
    let Some(first_inside) = reader.messages(&scans_inside).next() else {
        return Ok(None);
    };
    Ok(Some(Window {
        filter,
        first_scan_log_ns,
        first_scan_inside_log_ns: first_inside?.log_time_ns,
    }))
}

/// Log time of the END of the last sweep that starts before `end_ns`, reading `/rig/sweep`
/// from `from_ns` only as far as that END; None when it never ends (read to the end).
fn last_sweep_end(
    reader: &LogReader,
    from_ns: Option<u64>,
    end_ns: u64,
) -> Result<Option<u64>, LogError> {
    let events = Filter {
        start_ns: from_ns,
        ..Filter::topics([topics::SWEEP])
    };
    let mut open: Option<u32> = None;
    let mut last_end = None;
    for message in reader.messages(&events) {
        let message = message?;
        let event: SweepEvent = message.decode()?;
        let t = message.log_time_ns;
        if event.event == SweepEvent::EVENT_START {
            if t >= end_ns {
                return Ok(Some(last_end.unwrap_or(end_ns)));
            }
            open = Some(event.sweep_index);
        } else if event.event == SweepEvent::EVENT_END && open == Some(event.sweep_index) {
            open = None;
            last_end = Some(t);
            if t >= end_ns {
                return Ok(last_end);
            }
        }
    }
    Ok(open.is_none().then_some(last_end.unwrap_or(end_ns)))
}
