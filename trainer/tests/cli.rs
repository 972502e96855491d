//! The `swarm-train` binary on bad input: one clear error naming the file and where, exit code 2, no panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn swarm_train(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swarm-train"))
        .args(args)
        .output()
        .expect("swarm-train runs")
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write fixture");
    p
}

/// Evaluates a planner that needs no policy on `map`; returns the exit code and stderr.
fn eval_on(map: &Path) -> (i32, String) {
    let out = swarm_train(&[
        "eval",
        "--planner",
        "greedy",
        "--episodes",
        "1",
        "--quiet",
        "--heatmap",
        map.to_str().expect("utf-8 path"),
    ]);
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_bad_input(map: &Path, needles: &[&str]) {
    let (code, err) = eval_on(map);
    assert_eq!(code, 2, "exit code for {}: stderr {err}", map.display());
    assert!(!err.contains("panicked"), "no panic: {err}");
    let name = map.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    assert!(err.contains(name), "error names the file {name}: {err}");
    for n in needles {
        assert!(err.contains(n), "error mentions {n:?}: {err}");
    }
}

#[test]
fn csv_errors_name_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert_bad_input(&write(d, "ragged.csv", b"1,2,3\n4,5\n"), &["line 2"]);
    assert_bad_input(
        &write(d, "text.csv", b"1,2\n3,abc\n"),
        &["line 2", "column 2", "abc"],
    );
    assert_bad_input(
        &write(d, "nan.csv", b"1,NaN\n3,4\n"),
        &["line 1", "column 2"],
    );
    assert_bad_input(
        &write(d, "inf.csv", b"1,2\ninf,4\n"),
        &["line 2", "column 1"],
    );
    assert_bad_input(
        &write(d, "negative.csv", b"1,2\n3,-4\n"),
        &["line 2", "column 2"],
    );
    assert_bad_input(&write(d, "empty.csv", b""), &[]);
    assert_bad_input(&write(d, "zero.csv", b"0,0\n0,0\n"), &["zero"]);
}

#[test]
fn npy_and_png_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A valid .npy header for int32 data: an unsupported dtype.
    let header = "{'descr': '<i4', 'fortran_order': False, 'shape': (2, 2), }";
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    let pad = 64 - (10 + header.len() + 1) % 64;
    let full = format!("{header}{}\n", " ".repeat(pad));
    npy.extend_from_slice(&(full.len() as u16).to_le_bytes());
    npy.extend_from_slice(full.as_bytes());
    npy.extend_from_slice(&[1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, 4, 0, 0, 0]);
    assert_bad_input(&write(d, "ints.npy", &npy), &["<i4"]);
    assert_bad_input(&write(d, "garbage.npy", b"not an npy file"), &[]);
    // A colour PNG.
    let img = image::RgbImage::from_pixel(3, 3, image::Rgb([200, 10, 10]));
    let png = d.join("colour.png");
    img.save(&png).unwrap();
    assert_bad_input(&png, &["grayscale"]);
    assert_bad_input(&write(d, "broken.png", b"\x89PNG\r\n\x1a\nnope"), &[]);
    assert_bad_input(&write(d, "map.tiff", b"II*\0"), &[]);
    assert_bad_input(&d.join("missing.csv"), &[]);
}

#[test]
fn errors_print_each_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, err) = eval_on(&write(d, "junk.png", b"not a png at all"));
    assert_eq!(err.matches("Invalid PNG signature").count(), 1, "{err}");
    let missing = d.join("missing.csv");
    let (_, err) = eval_on(&missing);
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    assert_eq!(err.matches(missing.to_str().unwrap()).count(), 1, "{err}");
    let out = swarm_train(&[
        "eval",
        "--policy",
        d.join("gone.qtable").to_str().unwrap(),
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    assert_eq!(err.matches("gone.qtable").count(), 1, "{err}");
}

#[test]
fn bad_policy_files_are_rejected_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let bad = write(dir.path(), "bad.qtable", b"SWARMQT\0garbage");
    let out = swarm_train(&[
        "eval",
        "--policy",
        bad.to_str().unwrap(),
        "--episodes",
        "1",
        "--quiet",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.qtable"), "{err}");
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        &["eval", "--planner", "nope", "--quiet"][..],
        &["eval", "--planner", "greedy", "--spawn", "99,99", "--quiet"][..],
        &["eval", "--planner", "greedy", "--target", "1.5", "--quiet"][..],
        &["train", "--grid", "0x3"][..],
    ] {
        let out = swarm_train(args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn eval_writes_json_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("e.json");
    let png = dir.path().join("e.png");
    let out = swarm_train(&[
        "eval",
        "--planner",
        "all",
        "--episodes",
        "2",
        "--quiet",
        "--json",
        json.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("| claim-greedy |"),
        "markdown table: {stdout}"
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 6);
    for key in [
        "planner",
        "heatmap",
        "grid",
        "agents",
        "episodes",
        "target",
        "cap_rounds",
        "success_rate",
        "rounds_to_target",
        "oracle_rounds",
        "median_over_oracle",
        "reach_bound_rounds",
        "median_over_reach_bound",
        "timed_bound_rounds",
        "found_at_cap_mean",
        "revisits_mean",
        "overlap_mean",
        "battery_deaths",
    ] {
        assert!(rows[0].get(key).is_some(), "summary has {key}");
    }
    assert_eq!(rows[0]["oracle_rounds"], 46);
    assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
}

#[test]
fn numeric_flags_are_checked_before_any_work() {
    for (args, flag) in [
        (&["train", "--agents", "0"][..], "--agents"),
        (&["train", "--episodes", "0"][..], "--episodes"),
        (&["train", "--alpha", "0"][..], "--alpha"),
        (&["train", "--gamma", "1.5"][..], "--gamma"),
        (&["train", "--beta=-1"][..], "--beta"),
        (&["train", "--shaping", "NaN"][..], "--shaping"),
        (&["train", "--cap-moves", "0"][..], "--cap-moves"),
        (&["eval", "--agents", "0"][..], "--agents"),
        (&["eval", "--target", "0"][..], "--target"),
        (&["eval", "--cap-rounds", "0"][..], "--cap-rounds"),
        (&["eval", "--battery", "0"][..], "--battery"),
        (&["eval", "--episodes=-3"][..], "--episodes"),
        (&["suite", "--maps", ".", "--agents", "0"][..], "--agents"),
        (
            &[
                "generate", "--kind", "ring", "--size", "2", "--out", "x.csv",
            ][..],
            "--size",
        ),
        (&["bench", "--decisions", "0"][..], "--decisions"),
    ] {
        let out = swarm_train(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?} names {flag}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn every_command_takes_a_seed() {
    for command in ["train", "eval", "suite", "generate", "reproduce"] {
        let out = swarm_train(&[command, "--help"]);
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(help.contains("--seed"), "{command} --help: {help}");
        // Every document a help text names lies in the repository's docs/ (the model is docs/model.md).
        for word in help.split_whitespace().filter(|w| w.contains(".md")) {
            let name = word.trim_start_matches(|c: char| !c.is_alphanumeric());
            assert!(
                name.starts_with("docs/"),
                "{command} --help names {word}: {help}"
            );
        }
    }
}

#[test]
fn a_bad_output_path_fails_before_training() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "taken", b"x");
    let out = file.join("p.qtable");
    // 10 million episodes would take an hour: the error must come first.
    let started = std::time::Instant::now();
    let run = swarm_train(&[
        "train",
        "--episodes",
        "10000000",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{err}");
    assert!(err.contains("taken"), "names the path: {err}");
    assert!(
        started.elapsed().as_secs() < 20,
        "failed only after training"
    );
}

#[test]
fn default_training_writes_a_claims_table_and_says_where() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nested").join("p.qtable");
    let run = swarm_train(&[
        "train",
        "--episodes",
        "50",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(
        err.contains("p.qtable") && err.contains("p.training.png"),
        "{err}"
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("nested/p.training.json")).unwrap())
            .unwrap();
    assert_eq!(json["rules"], "claims");
    assert_eq!(json["encoding"], "sym-v1");
}

#[test]
fn suite_names_each_map_and_where_it_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let maps = dir.path().join("maps");
    std::fs::create_dir(&maps).unwrap();
    let ramp = |w: usize| {
        (0..w)
            .map(|y| {
                let row: Vec<String> = (0..w).map(|x| ((x + y) % 5).to_string()).collect();
                row.join(",") + "\n"
            })
            .collect::<String>()
    };
    write(&maps, "a.csv", ramp(8).as_bytes());
    write(&maps, "b.csv", ramp(10).as_bytes());
    let out = dir.path().join("out");
    let run = swarm_train(&[
        "suite",
        "--maps",
        maps.to_str().unwrap(),
        "--episodes",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    assert!(err.contains("map 1/2: a (8x8, 4 drones)"), "{err}");
    assert!(err.contains("map 2/2: b (10x10, 4 drones)"), "{err}");
    assert!(
        err.contains("suite.md") && err.contains("2 figures"),
        "{err}"
    );
    assert!(!err.contains("Some("), "no Debug text: {err}");
    for f in ["suite.md", "suite.json", "a.png", "b.png"] {
        assert!(out.join(f).exists(), "{f}");
    }
}
