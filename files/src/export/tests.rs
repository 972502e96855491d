use std::collections::BTreeSet;

use swarm_geo::{Affine, Crs, GeoRef, Vehicle};

use super::*;

fn geo() -> GeoRef {
    GeoRef {
        crs: Crs::from_epsg(32632).expect("32N"),
        transform: Affine::north_up(420_000.0, 5_300_000.0, 30.0, 30.0),
        width: 8,
        height: 6,
    }
}

#[test]
fn runs_merge_row_neighbours_only() {
    let s: BTreeSet<(i32, i32)> = [(0, 0), (1, 0), (3, 0), (1, 1)].into();
    let r = runs(&s);
    assert_eq!(
        r,
        vec![
            Run { y: 0, x0: 0, x1: 2 },
            Run { y: 0, x0: 3, x1: 4 },
            Run { y: 1, x0: 1, x1: 2 }
        ]
    );
}

#[test]
fn turns_keep_ends_and_corners() {
    let path = [(0, 0), (1, 0), (2, 0), (2, 0), (3, 1), (4, 2), (4, 3)];
    assert_eq!(turns(&path), vec![(0, 0), (2, 0), (4, 2), (4, 3)]);
    assert_eq!(turns(&[(5, 5)]), vec![(5, 5)]);
}

#[test]
fn every_file_is_written_and_plans_follow_the_turns() {
    let dir = tempfile::tempdir().expect("tempdir");
    let tracks = [
        Track {
            drone: 0,
            cells: vec![(0, 0), (1, 0), (2, 0), (2, 1)],
        },
        Track {
            drone: 3,
            cells: vec![(4, 4)],
        },
    ];
    let searched: BTreeSet<(i32, i32)> = tracks.iter().flat_map(|t| t.cells.clone()).collect();
    // An 8 x 6 grid (north row first, weights already in [0, 10] as a mission's are) whose cells in the
    // two western columns lie outside the search area, masked to zero.
    let weights: Vec<f32> = (0..48u8)
        .map(|i| f32::from((i % 8).saturating_sub(2) * 2))
        .collect();
    let grid = Grid::from_rows_north_first(8, 6, &weights).expect("grid");
    let f = Flight {
        name: "test",
        geo: &geo(),
        grid: &grid,
        tracks: &tracks,
        searched: &searched,
        vehicle: Vehicle {
            speed_mps: 10.0,
            alt_m: 60.0,
        },
    };
    let written = write_all(dir.path(), &f).expect("export");
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "mission.geojson",
            "mission.gpx",
            "mission.kml",
            "drone-0.plan",
            "drone-3.plan",
            "georef.json",
            "heatmap.csv"
        ]
    );
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("drone-0.plan")).expect("read"))
            .expect("json");
    let items = plan["mission"]["items"].as_array().expect("items");
    let commands: Vec<u64> = items
        .iter()
        .map(|i| i["command"].as_u64().expect("command"))
        .collect();
    assert_eq!(
        commands,
        [22, 16, 16, 20],
        "takeoff, the turn at (2,0), the end (2,1), RTL"
    );
    assert_eq!(items[1]["params"][6], 60.0);
    let gj: geojson::FeatureCollection =
        std::fs::read_to_string(dir.path().join("mission.geojson"))
            .expect("read")
            .parse()
            .expect("geojson");
    // Two tracks (a line and a point) and the searched runs: (0..3, 0), (2, 1), (4, 4).
    assert_eq!(gj.features.len(), 5);
    let back: GeoRef =
        serde_json::from_slice(&std::fs::read(dir.path().join("georef.json")).expect("read"))
            .expect("georef");
    assert_eq!(back, geo());
    // The grid the drones flew reads back cell for cell, masked cells included.
    let flown = crate::heatmap::load_grid(
        &dir.path().join("heatmap.csv"),
        &coordinator_free::heatmap::GridSpec::default(),
    )
    .expect("heatmap.csv");
    assert_eq!((flown.width(), flown.height()), (8, 6));
    let expected = Grid::from_rows_north_first(8, 6, &weights).expect("grid");
    assert_eq!(flown.weights(), expected.weights());
    assert_eq!(
        std::fs::read_dir(dir.path()).expect("dir").count(),
        7,
        "no temp files"
    );
}
