//! `swarm-lab launch` owns its drones and its files: a signal to the launcher (even -9) ends every
//! drone, the scratch folder goes, a partial summary is printed; output paths are checked before the
//! mission and never lose a summary; reports of drones that stopped short are summarized; no numeric
//! flag panics.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

use swarm_tests::{TICK_MS, scratch, swarm_lab, swarm_node};

/// A `swarm-lab launch` with piped output whose temporary folder is `tmp` (`TMPDIR`), so its scratch
/// folder can be looked for.
fn start_launch(tmp: &Path, args: &[&str]) -> Child {
    Command::new(swarm_lab())
        .arg("launch")
        .args(args)
        .env("TMPDIR", tmp)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start swarm-lab launch")
}

/// Reads stdout lines until one starts with `observer endpoint` (panics if stdout ends first).
fn wait_for_endpoint(out: &mut BufReader<impl Read>) -> String {
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        let n = out.read_line(&mut line).expect("read launcher stdout");
        assert!(
            n > 0,
            "the launcher's stdout ended before the observer line: {seen}"
        );
        seen.push_str(&line);
        if line.starts_with("observer endpoint") {
            return seen;
        }
    }
}

/// Pids of the live (not zombie) processes whose parent is `parent`.
fn children_of(parent: u32) -> Vec<u32> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            // "pid (comm) state ppid ...": the command may hold spaces, so split after its ')'.
            let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
            let mut f = rest.split_whitespace();
            let state = f.next().unwrap_or("Z");
            let ppid = f.next().and_then(|p| p.parse::<u32>().ok());
            state != "Z" && ppid == Some(parent)
        })
        .collect()
}

/// The drone processes among `pids` still alive: a drone's command line names `run` or `drone`.
fn live_drones(pids: &[u32]) -> Vec<u32> {
    pids.iter()
        .copied()
        .filter(|pid| {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            let zombie = stat
                .rsplit_once(')')
                .is_some_and(|(_, r)| r.trim_start().starts_with('Z'));
            let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let cmd = String::from_utf8_lossy(&cmd);
            !zombie && (cmd.contains("swarm-node") || cmd.contains("swarm-lab"))
        })
        .collect()
}

/// Waits until `n` children of `parent` run (the drones), up to 30 s.
fn wait_for_children(parent: u32, n: usize) -> Vec<u32> {
    let start = Instant::now();
    loop {
        let kids = children_of(parent);
        if kids.len() >= n {
            return kids;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "only {kids:?} of {n} drones started"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits for `child` to exit, killing it after `timeout` and failing.
fn wait_exit(child: &mut Child, timeout: Duration) -> ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("poll launcher") {
            return s;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("the launcher did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits up to 10 s for every pid of `drones` to be gone.
fn assert_all_gone(drones: &[u32]) {
    let start = Instant::now();
    while !live_drones(drones).is_empty() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(
        live_drones(drones),
        Vec::<u32>::new(),
        "drones outlived the launcher"
    );
}

/// Entries of `tmp` named like a launch's scratch folder.
fn scratch_folders(tmp: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(tmp)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("swarm-launch-"))
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Starts a slow 3-drone launch, sends `signal` once its drones run, and checks the launcher's exit.
fn interrupt_with(name: &str, signal: &str, code: i32) {
    let tmp = scratch(name);
    let mut launcher = start_launch(
        &tmp,
        &["--agents", "3", "--tick-ms", "1000", "--timeout-s", "120"],
    );
    let mut out = BufReader::new(launcher.stdout.take().expect("stdout"));
    wait_for_endpoint(&mut out);
    let drones = wait_for_children(launcher.id(), 3);
    assert_eq!(
        scratch_folders(&tmp).len(),
        1,
        "a scratch folder while flying"
    );
    let sent = Command::new("kill")
        .args([signal, &launcher.id().to_string()])
        .status()
        .expect("kill");
    assert!(sent.success());
    let status = wait_exit(&mut launcher, Duration::from_secs(30));
    let mut rest = String::new();
    out.read_to_string(&mut rest).expect("stdout");
    let mut err = String::new();
    if let Some(mut e) = launcher.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    assert_eq!(status.code(), Some(code), "stdout {rest} stderr {err}");
    assert!(
        rest.contains("mission FAILED: 3 drones (0 reported)"),
        "{rest}"
    );
    assert!(err.contains("interrupted by SIG"), "{err}");
    assert_all_gone(&drones);
    assert_eq!(scratch_folders(&tmp), Vec::<PathBuf>::new());
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn sigint_ends_every_drone_and_prints_a_partial_summary() {
    interrupt_with("launch-sigint", "-INT", 130);
}

#[test]
fn sigterm_ends_every_drone_and_prints_a_partial_summary() {
    interrupt_with("launch-sigterm", "-TERM", 143);
}

#[test]
fn drones_die_with_a_launcher_killed_by_sigkill() {
    let tmp = scratch("launch-sigkill");
    let mut launcher = start_launch(
        &tmp,
        &["--agents", "2", "--tick-ms", "1000", "--timeout-s", "120"],
    );
    let mut out = BufReader::new(launcher.stdout.take().expect("stdout"));
    wait_for_endpoint(&mut out);
    let drones = wait_for_children(launcher.id(), 2);
    launcher.kill().expect("kill -9 the launcher");
    let _ = launcher.wait();
    assert_all_gone(&drones);
    let _ = std::fs::remove_dir_all(&tmp);
}

fn run(program: &Path, args: &[&str]) -> Output {
    Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("run {}: {e}", program.display()))
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn a_report_in_a_missing_folder_is_written_and_a_bad_one_refused_before_flying() {
    let tmp = scratch("launch-report");
    let tick = TICK_MS.to_string();
    let report = tmp.join("out/deeper/mission.json");
    let r = report.to_string_lossy().into_owned();
    let o = run(
        &swarm_lab(),
        &[
            "launch",
            "--agents",
            "2",
            "--tick-ms",
            &tick,
            "--timeout-s",
            "40",
            "--report",
            &r,
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("mission succeeded"), "{}", text(&o));
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).expect("the report")).expect("JSON");
    assert_eq!(s["success"], true);
    // Under a regular file: refused before any drone starts (no observer line), exit 2.
    let blocked = tmp.join("out/deeper/mission.json/x.json");
    let o = run(
        &swarm_lab(),
        &[
            "launch",
            "--agents",
            "2",
            "--report",
            &blocked.to_string_lossy(),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(!text(&o).contains("observer endpoint"), "{}", text(&o));
    let o = run(
        &swarm_lab(),
        &["launch", "--report", &tmp.to_string_lossy()],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("is a folder"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn drones_stopped_by_the_round_cap_are_summarized_and_leave_no_scratch_folder() {
    let tmp = scratch("launch-cap");
    let tick = TICK_MS.to_string();
    let o = Command::new(swarm_lab())
        .args([
            "launch",
            "--agents",
            "2",
            "--tick-ms",
            &tick,
            "--timeout-s",
            "40",
        ])
        .args(["--cap-rounds", "5", "--json"])
        .env("TMPDIR", &tmp)
        .output()
        .expect("run launch");
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON summary");
    assert_eq!(s["success"], false, "{s}");
    assert_eq!(
        s["alive_at_end"], 2,
        "both capped drones' reports count: {s}"
    );
    let found = s["found"].as_f64().expect("found");
    assert!(found > 0.0 && found < 0.8, "{s}");
    assert_eq!(scratch_folders(&tmp), Vec::<PathBuf>::new());
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn numeric_flags_are_refused_with_exit_2_never_a_panic() {
    let tmp = scratch("launch-flags");
    let file = tmp.join("plain");
    std::fs::write(&file, b"x").expect("write");
    let f = file.to_string_lossy().into_owned();
    let keys = tmp.join("k").to_string_lossy().into_owned();
    let cases: [(&Path, Vec<&str>, &str); 8] = [
        (
            &swarm_lab(),
            vec!["launch", "--agents", "10000"],
            "at most 512",
        ),
        (
            &swarm_lab(),
            vec!["launch", "--timeout-s", "18446744073709551615"],
            "outside",
        ),
        (
            &swarm_lab(),
            vec!["bench", "--sizes", "4,100000"],
            "at most 512",
        ),
        (
            &swarm_lab(),
            vec!["summary", ".", "--agents", "0"],
            "outside",
        ),
        (
            &swarm_node(),
            vec!["keys", "--out", &keys, "--agents", "2", "--days", "3000000"],
            "outside",
        ),
        (
            &swarm_node(),
            vec!["keys", "--out", &keys, "--agents", "0"],
            "outside",
        ),
        (
            &swarm_node(),
            vec!["keys", "--out", &f, "--agents", "2"],
            "not a directory",
        ),
        (
            &swarm_node(),
            vec![
                "run",
                "--id",
                "0",
                "--listen",
                "tcp/127.0.0.1:1",
                "--tick-ms",
                "0",
            ],
            "outside",
        ),
    ];
    for (program, args, says) in cases {
        let o = run(program, &args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(!t.contains("panicked"), "{args:?}: {t}");
        assert!(t.contains(says), "{args:?} should say {says:?}: {t}");
    }
    // Nothing of the refused keys was left: no key folder, no hidden temporary sibling.
    let left: Vec<String> = std::fs::read_dir(&tmp)
        .expect("ls")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, vec!["plain".to_string()]);
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_launch_that_errors_leaves_no_scratch_folder() {
    // Drone binaries that cannot be executed: the launch fails at its first spawn, after it made its
    // scratch folder.
    let bins_dir = scratch("launch-error-bins");
    for name in ["swarm-node", "swarm-lab"] {
        std::fs::write(bins_dir.join(name), b"not a program").expect("write");
    }
    let bins = swarm_lab::launch::Binaries::in_dir(&bins_dir);
    let args = swarm_tests::test_launch(2, 10, None);
    let e = swarm_lab::launch::launch_with(&args, &bins).expect_err("cannot start a drone");
    assert!(format!("{e:#}").contains("starting drone 0"), "{e:#}");
    let mine = format!("swarm-launch-{}-", std::process::id());
    let left: Vec<String> = std::fs::read_dir(std::env::temp_dir())
        .expect("ls the temporary folder")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&mine))
        .collect();
    assert_eq!(left, Vec::<String>::new());
    let _ = std::fs::remove_dir_all(&bins_dir);
}

#[test]
fn observer_port_puts_drone_0_on_it_and_a_taken_port_is_refused_before_flying() {
    let dir = scratch("observer-port");
    let busy = std::net::TcpListener::bind("127.0.0.1:0").expect("bind a loopback port");
    let taken = busy.local_addr().expect("its address").port().to_string();
    let out = run(
        &swarm_lab(),
        &["launch", "--agents", "2", "--observer-port", &taken],
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("--observer-port"), "{}", text(&out));
    assert!(!text(&out).contains("observer endpoint"), "{}", text(&out));
    drop(busy);
    // The port is free again: drone 0 listens on it and the first line says so.
    let tick = TICK_MS.to_string();
    let mut child = start_launch(
        &dir,
        &[
            "--agents",
            "2",
            "--tick-ms",
            &tick,
            "--observer-port",
            &taken,
        ],
    );
    let mut stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
    let first = wait_for_endpoint(&mut stdout);
    // Drain both pipes so a chatty mission never blocks on a full one.
    let mut stderr = child.stderr.take().expect("piped stderr");
    let drains = [
        std::thread::spawn(move || std::io::copy(&mut stdout, &mut std::io::sink())),
        std::thread::spawn(move || std::io::copy(&mut stderr, &mut std::io::sink())),
    ];
    assert!(
        first.contains(&format!("tcp/127.0.0.1:{taken} ")),
        "{first}"
    );
    let status = wait_exit(&mut child, Duration::from_secs(60));
    for d in drains {
        let _ = d.join();
    }
    assert!(status.success(), "the mission with --observer-port failed");
}

/// The rounds (on the swarm's clock, as the summary counts them) of every pass the summary's drone
/// reports flew over `cell`.
fn pass_rounds(s: &serde_json::Value, cell: u64) -> Vec<u64> {
    let drones = s["drones"].as_array().expect("the drones' reports");
    let t0 = drones
        .iter()
        .filter_map(|d| d["first_tick"].as_u64())
        .min()
        .expect("tick numbers");
    drones
        .iter()
        .flat_map(|d| d["passes"].as_array().expect("passes").clone())
        .filter(|p| p[0].as_u64() == Some(cell))
        .map(|p| p[1].as_u64().expect("a tick") - t0 + 1)
        .collect()
}

#[test]
fn launch_reports_pos_and_when_the_simulated_survivor_was_found() {
    let tmp = scratch("launch-survivor");
    // All the weight on the east cell of a 5 x 1 map: the survivor lies there, and its passes are the
    // mission's progress (POS = 1 - (1 - P)^passes).
    let map = tmp.join("east.csv");
    std::fs::write(&map, "0,0,0,0,10\n").expect("write the map");
    let (map, tick) = (map.to_string_lossy().into_owned(), TICK_MS.to_string());
    for pod in ["1", "0.5"] {
        let o = run(
            &swarm_lab(),
            &[
                "launch",
                "--agents",
                "2",
                "--heatmap",
                &map,
                "--spawn",
                "0,0",
                "--pod",
                pod,
                "--target",
                "0.9",
                "--cap-rounds",
                "80",
                "--tick-ms",
                &tick,
                "--timeout-s",
                "60",
                "--json",
            ],
        );
        assert!(o.status.success(), "POD {pod}: {}", text(&o));
        let s: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON summary");
        assert_eq!(
            s["survivor_cell"],
            serde_json::json!({"x": 4, "y": 0}),
            "{s}"
        );
        let pos = s["pos"].as_f64().expect("pos");
        let found = s["found"].as_f64().expect("found");
        assert!(
            pos >= 0.9 && pos >= found,
            "POD {pod}: pos {pos}, found {found}"
        );
        let passes = pass_rounds(&s, 4);
        let found_round = s["survivor_found_round"].as_u64();
        if pod == "1" {
            // The first pass clears the cell: it reaches the target and finds the survivor. (A drone
            // that had not heard of it yet may land there too, in that round or a later one.)
            let first = passes.iter().copied().min();
            assert!(first.is_some(), "{s}");
            assert_eq!(found_round, first, "{s}");
            assert_eq!(s["rounds_to_target"].as_u64(), found_round, "{s}");
        } else {
            // POS 0.9 at P = 0.5 takes four passes over it; one of them found the survivor, or none.
            assert!(passes.len() >= 4, "POD {pod}: {passes:?}");
            assert!(found_round.is_none_or(|r| passes.contains(&r)), "{s}");
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
