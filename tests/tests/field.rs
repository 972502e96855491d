//! The field options on the real binaries: `--export` without a geo-referenced map is refused before any
//! drone flies, with the flag to add; with the bundled GeoTIFF a launch reports minutes and writes every
//! export (their contents are checked by third-party parsers in observer/tests/test_exports.py).

use std::process::Command;

use swarm_tests::{binaries, scratch};

fn field(name: &str) -> String {
    format!("{}/../benchmarks/field/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn export_needs_a_geo_referenced_map() {
    let lab_bin = binaries().lab;
    let out = scratch("field-refused").join("exports");
    let lab = Command::new(&lab_bin)
        .args(["launch", "--export"])
        .arg(&out)
        .output()
        .expect("swarm-lab runs");
    let err = String::from_utf8_lossy(&lab.stderr);
    assert_ne!(lab.status.code(), Some(0), "{err}");
    assert!(err.contains("--export needs a geo-referenced map"), "{err}");
    assert!(err.contains("GeoTIFF"), "{err}");
    assert!(
        !err.contains("observer endpoint"),
        "refused before any drone started: {err}"
    );
    let train = Command::new(lab_bin.with_file_name("swarm-train"))
        .args(["eval", "--episodes", "1", "--quiet", "--export"])
        .arg(&out)
        .output()
        .expect("swarm-train runs");
    assert_eq!(train.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&train.stderr).contains("--export needs a geo-referenced map"));
    assert!(!out.exists(), "nothing written");
}

#[test]
fn a_launch_on_a_geotiff_reports_minutes_and_exports() {
    let out = scratch("field-export").join("exports");
    let lab = Command::new(binaries().lab)
        .args([
            "launch",
            "--agents",
            "3",
            "--tick-ms",
            "50",
            "--timeout-s",
            "120",
            "--json",
        ])
        .args([
            "--heatmap",
            &field("feldberg-trail-64.tif"),
            "--area",
            &field("sector.geojson"),
        ])
        .arg("--export")
        .arg(&out)
        .output()
        .expect("swarm-lab runs");
    assert!(
        lab.status.success(),
        "{}",
        String::from_utf8_lossy(&lab.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&lab.stdout).expect("a JSON summary");
    let rounds = s["rounds_to_target"].as_f64().expect("reached the target");
    let minutes = s["minutes_to_target"].as_f64().expect("minutes");
    assert!(
        (minutes - rounds * 30.0 * 2f64.sqrt() / 10.0 / 60.0).abs() < 1e-9,
        "{s}"
    );
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .expect("export folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "drone-0.plan",
            "drone-1.plan",
            "drone-2.plan",
            "georef.json",
            "heatmap.csv",
            "mission.geojson",
            "mission.gpx",
            "mission.kml"
        ]
    );
}
