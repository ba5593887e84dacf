//! The Ray driver (`tools/ray`, `python -m scanrig_ray`) on a local cluster the test starts
//! on loopback: a head and a second node, one CPU each, small object stores, ended by their
//! process groups. The plan runs to the local batch's results, and a worker killed during a
//! task is survived: the task is retried, nothing duplicated or lost. A plan from and into
//! object storage runs there too, to the local batch's results.

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use super::archive::{GOOD, archive, expected_statuses};
use super::object_storage::{Endpoint, SOURCE, batch_command, serve_archive};
use super::{batch, path, result_dirs, results_read_from, statuses};
use crate::common::python;
use crate::s3_support::{ACCESS_KEY, SECRET_KEY};

/// A free TCP port on loopback (taken by the OS, released for Ray to bind).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// One `ray start --block` node in its own process group; dropping it ends the group.
struct Node {
    child: Child,
    log: PathBuf,
}

impl Node {
    fn start(ray: &Path, args: &[String], env: &[(&str, &str)], log: PathBuf) -> Node {
        use std::os::unix::process::CommandExt;
        let file = std::fs::File::create(&log).unwrap();
        let mut command = Command::new(ray);
        command
            .arg("start")
            .arg("--block")
            .args(args)
            .env("RAY_USAGE_STATS_ENABLED", "0")
            .stdout(file.try_clone().unwrap())
            .stderr(file)
            .process_group(0);
        for (key, value) in env {
            command.env(key, value);
        }
        let child = command.spawn().expect("ray start runs");
        let node = Node { child, log };
        node.wait_started();
        node
    }

    fn wait_started(&self) {
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            let text = std::fs::read_to_string(&self.log).unwrap_or_default();
            if text.contains("Ray runtime started") {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "ray start did not start:\n{text}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        let group = format!("-{}", self.child.id());
        let _ = Command::new("kill").args(["-TERM", "--", &group]).status();
        let deadline = Instant::now() + Duration::from_secs(15);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        // Whatever of the group outlives its leader's grace period.
        let _ = Command::new("kill")
            .args(["-KILL", "--", &group])
            .stderr(Stdio::null())
            .status();
        let _ = self.child.wait();
    }
}

/// The pid of a `scanrig process` writing under `out_root`, and of its parent.
fn scanrig_process_under(out_root: &Path) -> Option<(u32, u32)> {
    let needle = out_root.display().to_string();
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let cmdline = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
        let args: Vec<String> = cmdline
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if args.get(1).map(String::as_str) == Some("process")
            && args.iter().any(|a| a.contains(&needle))
        {
            let status = std::fs::read_to_string(entry.path().join("status")).unwrap_or_default();
            let ppid = status
                .lines()
                .find_map(|l| l.strip_prefix("PPid:"))
                .and_then(|p| p.trim().parse().ok())?;
            return Some((pid, ppid));
        }
    }
    None
}

fn cmdline(pid: u32) -> String {
    String::from_utf8_lossy(&std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default())
        .replace('\0', " ")
}

/// A head and a second node on loopback, one CPU each, small object stores; one cluster at
/// a time (each wants a core of the machine's two).
struct Cluster {
    // Dropped in this order: the second node, then the head, then the turn is passed on.
    _node: Node,
    _head: Node,
    _one_at_a_time: MutexGuard<'static, ()>,
    address: String,
    token: PathBuf,
}

impl Cluster {
    /// Starts it in `dir`, `env` in every node's (and so every worker's) environment.
    fn start(python: &Path, dir: &Path, env: &[(&str, &str)]) -> Cluster {
        static ONE_CLUSTER: Mutex<()> = Mutex::new(());
        let one_at_a_time = ONE_CLUSTER.lock().unwrap_or_else(PoisonError::into_inner);
        std::fs::create_dir_all(dir).unwrap();
        let ray = python.with_file_name("ray");
        let token = dir.join("token");
        std::fs::write(
            &token,
            "0f1e2d3c4b5a69788796a5b4c3d2e1f00f1e2d3c4b5a69788796a5b4c3d2e1f0\n",
        )
        .unwrap();
        let mut env = env.to_vec();
        env.push(("RAY_AUTH_TOKEN_PATH", path(&token)));
        let temp = dir.join("t");
        let gcs = free_port();
        let common = |agent: u16| {
            vec![
                "--num-cpus".into(),
                "1".into(),
                "--object-store-memory".into(),
                "80000000".into(),
                "--node-ip-address".into(),
                "127.0.0.1".into(),
                "--dashboard-agent-listen-port".into(),
                agent.to_string(),
                "--disable-usage-stats".into(),
            ]
        };
        let mut head_args: Vec<String> = vec![
            "--head".into(),
            "--port".into(),
            gcs.to_string(),
            "--temp-dir".into(),
            path(&temp).into(),
            "--include-dashboard=false".into(),
        ];
        head_args.extend(common(free_port()));
        let head = Node::start(&ray, &head_args, &env, dir.join("head.log"));
        let mut node_args: Vec<String> = vec!["--address".into(), format!("127.0.0.1:{gcs}")];
        node_args.extend(common(free_port()));
        let node = Node::start(&ray, &node_args, &env, dir.join("node.log"));
        Cluster {
            _node: node,
            _head: head,
            _one_at_a_time: one_at_a_time,
            address: format!("127.0.0.1:{gcs}"),
            token,
        }
    }

    /// `python -m scanrig_ray PLAN --address … --scanrig … EXTRA… --json`, its output
    /// piped.
    fn driver(&self, python: &Path, plan: &Path, extra: &[&str]) -> Command {
        let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/ray");
        let mut command = Command::new(python);
        command
            .args([
                "-m",
                "scanrig_ray",
                path(plan),
                "--address",
                &self.address,
                "--scanrig",
                env!("CARGO_BIN_EXE_scanrig"),
                "--memory-per-task-mb",
                "512",
                "--json",
            ])
            .args(extra)
            .current_dir(&tools)
            .env("RAY_AUTH_TOKEN_PATH", &self.token)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        command
    }
}

/// A driver's standard output and error once it ended, and its exit status.
fn finish(mut driver: Child) -> (String, String, Option<i32>) {
    let mut stdout = String::new();
    driver
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    let mut stderr = String::new();
    driver
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    let status = driver.wait().unwrap();
    (stdout, stderr, status.code())
}

#[test]
fn ray_runs_the_plan_to_the_local_results_and_survives_a_killed_worker() {
    let Some(python) = python() else { return };
    let a = archive();
    let dir = a.scratch.join("ray");
    let cluster = Cluster::start(&python, &dir, &[]);
    let ray_out = dir.join("out");
    let plan_file = dir.join("plan.json");
    std::fs::write(
        &plan_file,
        super::plan(&a.dir, &a.calibration, &ray_out, &[]),
    )
    .unwrap();

    let mut driver = cluster
        .driver(&python, &plan_file, &[])
        .spawn()
        .expect("the driver starts");
    // Kill the Ray worker running the first task, mid-task.
    let deadline = Instant::now() + Duration::from_secs(300);
    let (victim, worker) = loop {
        if let Some(found) = scanrig_process_under(&ray_out) {
            break found;
        }
        assert!(
            driver.try_wait().unwrap().is_none(),
            "the driver ended before a task ran"
        );
        assert!(Instant::now() < deadline, "no task started");
        std::thread::sleep(Duration::from_millis(20));
    };
    // Ray names its workers by the task they run.
    assert!(
        cmdline(worker).starts_with("ray::run_task"),
        "{}",
        cmdline(worker)
    );
    let killed = Command::new("kill")
        .args(["-KILL", &worker.to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let (stdout, stderr, status) = finish(driver);
    drop(cluster);
    assert_eq!(status, Some(3), "the damaged recording fails\n{stderr}");
    assert!(
        !Path::new(&format!("/proc/{victim}")).exists(),
        "the killed worker's scanrig died with it"
    );

    let summary: serde_json::Value =
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}\n{stderr}"));
    assert_eq!(summary["runner"], "ray");
    let expected = expected_statuses("done");
    assert_eq!(
        statuses(&summary),
        expected,
        "every task once, the killed one retried"
    );
    assert_eq!(result_dirs(&ray_out).len(), GOOD.len());
    assert!(
        !super::walk_dirs(&ray_out)
            .iter()
            .any(|d| d.to_string_lossy().ends_with(".partial"))
    );

    let local_out = dir.join("local");
    let (_, local) = batch(&a.dir, &a.calibration, &local_out, &[]);
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert_eq!(keys(&summary), keys(&local));
    assert_eq!(
        keys(&summary["recordings"][0]),
        keys(&local["recordings"][0])
    );
    assert_eq!(summary["points"], local["points"]);
    let on_disk: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ray_out.join("batch.json")).unwrap()).unwrap();
    assert_eq!(on_disk["recordings"], summary["recordings"]);
    // Byte-identical (but for processed_at) to a local batch of the same plan.
    super::assert_same_results(&ray_out, &local_out);
}

#[test]
fn ray_runs_an_s3_plan_from_the_store_into_the_store() {
    let Some(python) = python() else { return };
    let a = archive();
    let server = serve_archive(&python);
    let dir = a.scratch.join("ray-s3");
    // The workers' own AWS settings, as a node of a real cluster has them.
    let credentials = [
        ("AWS_ACCESS_KEY_ID", ACCESS_KEY),
        ("AWS_SECRET_ACCESS_KEY", SECRET_KEY),
    ];
    let cluster = Cluster::start(&python, &dir, &credentials);
    let out = "s3://scans/ray";
    // With --endpoint, which the plan's commands then carry.
    let planned = batch_command(&server, "plan", out, Endpoint::Flag)
        .output()
        .unwrap();
    assert!(planned.status.success(), "{planned:?}");
    let plan_file = dir.join("plan.json");
    std::fs::write(&plan_file, &planned.stdout).unwrap();
    // The driver uploads the summary with boto3: its AWS settings are the user's.
    let driver = cluster
        .driver(&python, &plan_file, &["--endpoint", &server.endpoint])
        .envs(credentials)
        .spawn()
        .expect("the driver starts");
    let (stdout, stderr, status) = finish(driver);
    drop(cluster);
    assert_eq!(status, Some(3), "the damaged recording fails\n{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}\n{stderr}"));
    let expected = expected_statuses("done");
    assert_eq!(statuses(&summary), expected);
    assert_eq!(summary["out_root"], out);

    let fetched = dir.join("fetched");
    server.boto3(&["download", "scans", "ray", path(&fetched)]);
    let on_store: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fetched.join("batch.json")).unwrap()).unwrap();
    assert_eq!(on_store["recordings"], summary["recordings"]);
    let local = dir.join("local");
    batch(&a.dir, &a.calibration, &local, &[]);
    assert!(
        results_read_from(&fetched, &format!("{SOURCE}/"))
            == results_read_from(&local, &format!("{}/", a.dir.display())),
        "the local batch's results"
    );
}
