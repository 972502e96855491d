//! Every command in README.md's ```sh blocks, run as written, so the README cannot drift from the
//! binaries: a renamed subcommand, flag or file fails here.
//!
//! The commands run in order (later ones use what earlier ones wrote) with `bash` in a scratch folder
//! that links the repository's input folders, so every output lands there. The binaries are this
//! build's (`./target/release/` and the README's aliases point at them). Long commands get smaller
//! settings through [`SMALLER`], an explicit table: each entry edits the README's own command line,
//! and an entry that no longer matches fails the test. Commands that need root, Docker, a Python venv
//! or a display are listed in [`NOT_RUN`] with the reason; of those only the script's syntax (`bash
//! -n`) and the settings it is given are checked.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use swarm_tests::{binaries, scratch};

/// The binaries the README names, all built into one folder.
const BINARIES: [&str; 3] = ["swarm-lab", "swarm-node", "swarm-train"];

/// Smaller settings for long commands: (the README's text, what runs instead, why).
const SMALLER: &[(&str, &str, &str)] = &[
    (
        "launch --agents 16 --seed 3",
        "launch --agents 4 --seed 3",
        "16 drone processes are too many for a busy 2-core test machine",
    ),
    (
        "launch --tick-ms 300",
        "launch --tick-ms 50",
        "300 ms ticks are for watching; the test only needs the endpoint line",
    ),
    (
        "--agents-expected 4 --report out/d3.json",
        "--agents-expected 1 --tick-ms 5 --report out/d3.json",
        "alone, a drone expecting 4 waits 10 s for peers and then flies 900 slow rounds",
    ),
    (
        "swarm-lab bench --json out/bench.jsonl",
        "swarm-lab bench --launches 1 --sizes 4 --json out/bench.jsonl",
        "the full benchmark flies 10 launches and swarms of 16 and 32",
    ),
    (
        "swarm-train reproduce",
        "swarm-train reproduce --episodes 200 --eval-episodes 5",
        "5000 training episodes",
    ),
    (
        "--preset general --out",
        "--preset general --episodes 200 --out",
        "the preset trains for about 2 minutes",
    ),
    (
        "eval --planner all",
        "eval --planner all --episodes 5",
        "100 episodes of every planner",
    ),
    (
        "suite --maps benchmarks/heldout --episodes 100",
        "suite --maps benchmarks/heldout --episodes 1",
        "100 episodes of every planner on 12 maps",
    ),
    (
        "swarm-train bench --json",
        "swarm-train bench --json --episodes 50 --decisions 10000",
        "the benchmark times 2000 episodes and 2 million decisions",
    ),
];

/// The tick every `swarm-lab launch` or `bench` flies at unless its line names one (`--tick-ms`): the
/// multi-process tests' speed, since the missions' rounds, not their seconds, are what is checked.
const TEST_TICK_MS: u64 = 50;

/// Commands not run, by how their line starts, and why.
const NOT_RUN: &[(&str, &str)] = &[
    (
        "cargo build",
        "builds the binaries this test runs (scripts/test.sh builds them first)",
    ),
    (
        "./scripts/test.sh",
        "the whole test suite, this test included",
    ),
    (
        "./scripts/observer.sh",
        "needs the observer's Python venv (pip installs eclipse-zenoh and matplotlib) and, live, a display; observer/tests run it against real drones",
    ),
    (
        "docker/",
        "needs a Docker engine; docker/test.sh runs it when one is there",
    ),
];

/// One command line of a ```sh block, without its comment.
#[derive(Debug)]
struct Line {
    /// The README line number (1-based).
    number: usize,
    /// The command.
    text: String,
}

/// The text before an unquoted `#` that starts a word (a shell comment).
fn without_comment(line: &str) -> &str {
    let (mut single, mut double) = (false, false);
    let mut prev = ' ';
    for (i, c) in line.char_indices() {
        match c {
            '\'' if !double => single = !single,
            '"' if !single => double = !double,
            '#' if !single && !double && prev.is_whitespace() => return line[..i].trim_end(),
            _ => {}
        }
        prev = c;
    }
    line.trim_end()
}

/// The command lines of every ```sh block, in order.
fn sh_lines(readme: &str) -> Vec<Line> {
    let mut out = Vec::new();
    let mut inside = false;
    for (i, raw) in readme.lines().enumerate() {
        let t = raw.trim();
        if t.starts_with("```") {
            inside = !inside && t == "```sh";
            continue;
        }
        let text = without_comment(t).trim();
        if inside && !text.is_empty() {
            out.push(Line {
                number: i + 1,
                text: text.to_string(),
            });
        }
    }
    out
}

/// Checks an `alias` line names only our binaries, as `./target/release/NAME` or `cargo run --release
/// --bin NAME --`: the test runs those names from this build.
fn check_alias(line: &Line) {
    let defs = line.text.trim_start_matches("alias ");
    for def in defs.split(' ').filter(|d| d.contains('=')) {
        let name = def.split('=').next().unwrap_or_default();
        assert!(
            BINARIES.contains(&name),
            "README line {}: alias of {name:?}, not one of {BINARIES:?}",
            line.number
        );
    }
    for name in BINARIES {
        let forms = [
            format!("{name}=./target/release/{name}"),
            format!("{name}='cargo run --release --bin {name} --'"),
        ];
        if line.text.contains(&format!("{name}=")) {
            assert!(
                forms.iter().any(|f| line.text.contains(f.as_str())),
                "README line {}: the alias of {name} is neither of {forms:?}",
                line.number
            );
        }
    }
}

/// What runs for a README command: `cargo run ... --bin X --` as `X`, the smaller settings, and the
/// test tick on launches that name none. Marks the [`SMALLER`] entries used.
fn as_run(text: &str, used: &mut [bool]) -> String {
    let mut cmd = text.to_string();
    for name in BINARIES {
        cmd = cmd.replace(&format!("cargo run --release --bin {name} --"), name);
    }
    for (k, (from, to, _)) in SMALLER.iter().enumerate() {
        if cmd.contains(from) {
            cmd = cmd.replace(from, to);
            used[k] = true;
        }
    }
    // A trailing `&` (the observer recipe's background launch) runs in the foreground here, so the next
    // line finds its output.
    if let Some(fg) = cmd.strip_suffix('&') {
        cmd = fg.trim_end().to_string();
    }
    for p in ["swarm-lab launch", "swarm-lab bench"] {
        if cmd.contains(p) && !cmd.contains("--tick-ms") {
            cmd = cmd.replacen(p, &format!("{p} --tick-ms {TEST_TICK_MS}"), 1);
        }
    }
    cmd
}

/// The repository root (this crate is `tests/` in it).
fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is in the repository")
        .to_path_buf()
}

/// Runs `cmd` with bash in `dir`, the built binaries first on PATH, in a process group of its own
/// that is killed after `limit`; returns the exit code and the end of its output.
fn run(cmd: &str, dir: &Path, bin_dir: &Path, log: &Path, limit: Duration) -> (i32, String) {
    use std::os::unix::process::CommandExt;
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = std::fs::File::create(log).expect("create the command's log");
    let err = out.try_clone().expect("clone the log handle");
    let mut child = Command::new("bash")
        .args(["-c", cmd])
        .current_dir(dir)
        .env("PATH", path)
        .env("RUST_LOG", "warn,zenoh=off")
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .process_group(0)
        .spawn()
        .expect("start bash");
    let start = Instant::now();
    let code = loop {
        if let Some(status) = child.try_wait().expect("poll bash") {
            break status.code().unwrap_or(-1);
        }
        if start.elapsed() > limit {
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{}", child.id())])
                .status();
            let _ = child.wait();
            break -1;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let tail: Vec<&str> = text.lines().rev().take(15).collect();
    let tail: Vec<&str> = tail.into_iter().rev().collect();
    (code, tail.join("\n"))
}

/// A scratch folder where the README's relative inputs resolve to the repository's (read only).
fn workspace(name: &str) -> PathBuf {
    let dir = scratch(name);
    for input in ["benchmarks", "assets", "docker", "scripts", "observer"] {
        std::os::unix::fs::symlink(repo().join(input), dir.join(input))
            .expect("link an input folder");
    }
    dir
}

/// The `VAR=value` settings a command line starts with.
fn env_prefix(text: &str) -> Vec<&str> {
    text.split_whitespace()
        .take_while(|w| w.contains('=') && !w.starts_with('-'))
        .filter_map(|w| w.split('=').next())
        .collect()
}

/// A command line from its program on, past the `VAR=value` settings it starts with.
fn program(text: &str) -> &str {
    let mut rest = text.trim_start();
    for _ in env_prefix(text) {
        rest = rest
            .split_once(char::is_whitespace)
            .map_or("", |(_, r)| r.trim_start());
    }
    rest
}

/// A command that is not run: its script must parse (`bash -n`) and know the settings it is given.
fn check_not_run(line: &Line) {
    let words: Vec<&str> = line.text.split_whitespace().collect();
    let vars = env_prefix(&line.text);
    let Some(script) = words.get(vars.len()).filter(|w| w.ends_with(".sh")) else {
        return;
    };
    let path = repo().join(script.trim_start_matches("./"));
    let ok = Command::new("bash")
        .arg("-n")
        .arg(&path)
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "README line {}: {script} does not parse", line.number);
    let dir = path.parent().expect("a script's folder");
    let scripts: String = std::fs::read_dir(dir)
        .expect("read the script's folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "sh"))
        .filter_map(|p| std::fs::read_to_string(p).ok())
        .collect();
    for v in vars {
        assert!(
            scripts.contains(v),
            "README line {}: no script in {} reads {v}",
            line.number,
            dir.display()
        );
    }
}

#[test]
fn the_readme_command_lines_are_found() {
    let readme = "x\n```sh\nswarm-lab launch   # comment\n\n```\n```text\nnot a command\n```\n\
                  ```sh\na 'b # c' d # e\nSWARM_X=1 Y=2 docker/run.sh 4\n```\n";
    let lines = sh_lines(readme);
    let texts: Vec<&str> = lines.iter().map(|l| l.text.as_str()).collect();
    assert_eq!(
        texts,
        [
            "swarm-lab launch",
            "a 'b # c' d",
            "SWARM_X=1 Y=2 docker/run.sh 4"
        ]
    );
    assert_eq!(lines[0].number, 3);
    assert_eq!(env_prefix(texts[2]), ["SWARM_X", "Y"]);
    assert_eq!(program(texts[2]), "docker/run.sh 4");
    assert_eq!(program(texts[0]), texts[0]);
    let mut used = vec![false; SMALLER.len()];
    assert_eq!(
        as_run("cargo run --release --bin swarm-lab -- launch", &mut used),
        format!("swarm-lab launch --tick-ms {TEST_TICK_MS}")
    );
    assert_eq!(
        as_run(
            "./target/release/swarm-lab launch --tick-ms 300 > out/l.log &",
            &mut used
        ),
        "./target/release/swarm-lab launch --tick-ms 50 > out/l.log"
    );
    assert_eq!(used.iter().filter(|&&u| u).count(), 1);
}

#[test]
fn every_readme_command_runs() {
    let readme = std::fs::read_to_string(repo().join("README.md")).expect("read README.md");
    let bins = binaries();
    let bin_dir = bins
        .node
        .parent()
        .expect("the binaries' folder")
        .to_path_buf();
    let train = bin_dir.join(format!("swarm-train{}", std::env::consts::EXE_SUFFIX));
    assert!(
        train.exists(),
        "{} is missing: build every binary (`cargo build --release --workspace --bins`)",
        train.display()
    );
    let dir = workspace("readme");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).expect("create the logs folder");
    let mut used = vec![false; SMALLER.len()];
    let started = Instant::now();
    let mut ran = 0;
    for line in sh_lines(&readme) {
        if line.text.starts_with("alias ") {
            check_alias(&line);
            continue;
        }
        if let Some((_, why)) = NOT_RUN
            .iter()
            .find(|(p, _)| program(&line.text).starts_with(p))
        {
            eprintln!(
                "README line {}: not run ({why}): {}",
                line.number, line.text
            );
            check_not_run(&line);
            continue;
        }
        let cmd = as_run(&line.text, &mut used)
            .replace("./target/release/", &format!("{}/", bin_dir.display()));
        let t = Instant::now();
        let log = logs.join(format!("line-{}.log", line.number));
        let (code, tail) = run(&cmd, &dir, &bin_dir, &log, Duration::from_secs(60));
        eprintln!(
            "README line {}: exit {code} in {:.1} s: {cmd}",
            line.number,
            t.elapsed().as_secs_f64()
        );
        assert_eq!(
            code, 0,
            "README line {}: `{}` (run as `{cmd}`) exited {code}:\n{tail}",
            line.number, line.text
        );
        ran += 1;
    }
    for (k, (from, _, why)) in SMALLER.iter().enumerate() {
        assert!(
            used[k],
            "no README command contains {from:?} any more ({why}): update SMALLER"
        );
    }
    assert!(ran >= 10, "only {ran} README commands ran");
    eprintln!(
        "{ran} README commands in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
