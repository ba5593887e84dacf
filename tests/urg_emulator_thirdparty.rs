//! Third-party check of the URG emulator: the PyPI `hokuyolx` client (an independent SCIP 2.0
//! implementation) talks to the TCP runner through `tools/check_hokuyolx.py`.

mod common;

use std::path::Path;

use scanrig_sim::urg::serve::{Endpoint, HostClock, serve_tcp};
use scanrig_sim::urg::{EmulatorConfig, UrgEmulator};

#[test]
fn hokuyolx_reads_the_tcp_emulator() {
    let Some(python) = common::python() else {
        return;
    };
    let clock: HostClock = std::sync::Arc::new(scanrig_core::clock::HostClock::start());
    let emulator = UrgEmulator::in_room(EmulatorConfig::default(), clock.now_ns()).unwrap();
    let runner = serve_tcp(emulator, clock, "127.0.0.1:0".parse().unwrap()).unwrap();
    let Endpoint::Tcp(addr) = runner.endpoint() else {
        panic!("a TCP runner serves on TCP");
    };
    let (host, port) = (addr.ip().to_string(), addr.port().to_string());
    let stdout = common::run_python_tool(
        &python,
        "check_hokuyolx.py",
        &[Path::new(&host), Path::new(&port)],
    );
    let report: serde_json::Value =
        serde_json::from_str(stdout.lines().last().unwrap_or_default()).unwrap();
    assert_eq!(report["failures"], serde_json::json!([]), "{report}");
    assert_eq!(
        report["model"],
        "UBG-04LX-F01[Rapid-URG](Hokuyo Automatic Co., Ltd.)"
    );
    assert_eq!(report["amin"], 44);
    assert_eq!(report["amax"], 725);
    assert_eq!(report["scan_rpm"], 2400);
    assert_eq!(report["bm"], serde_json::json!([0, 2]));
    assert_eq!(report["md"].as_array().map(Vec::len), Some(3));

    let counters = runner.stop().unwrap();
    assert_eq!(counters.scans, 4, "one GD and three MD scans: {counters:?}");
    assert_eq!(
        counters.refusals, 1,
        "only the second BM (02): {counters:?}"
    );
}
