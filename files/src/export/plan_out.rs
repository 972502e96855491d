//! One QGroundControl mission plan (`.plan`, JSON, https://docs.qgroundcontrol.com/master/en/qgc-dev-guide/file_formats/plan.html)
//! per drone: take off at its spawn to `--alt-m`, a NAV_WAYPOINT at each turn of its track, then
//! return to launch. Altitudes are relative to home (MAV_FRAME_GLOBAL_RELATIVE_ALT).

use serde_json::{Value, json};
use swarm_geo::CrsError;

use super::{Flight, Track, turns};

/// MAVLink commands used.
const MAV_CMD_NAV_WAYPOINT: u16 = 16;
const MAV_CMD_NAV_RETURN_TO_LAUNCH: u16 = 20;
const MAV_CMD_NAV_TAKEOFF: u16 = 22;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT: lat/lon WGS84, altitude above home.
const FRAME_RELATIVE_ALT: u8 = 3;
/// MAV_AUTOPILOT_PX4 and MAV_TYPE_QUADROTOR: QGC needs some firmware and vehicle type.
const FIRMWARE_PX4: u8 = 12;
const VEHICLE_QUADROTOR: u8 = 2;

fn item(id: usize, command: u16, lat: f64, lon: f64, alt: f64) -> Value {
    json!({
        "type": "SimpleItem",
        "autoContinue": true,
        "command": command,
        "doJumpId": id,
        "frame": FRAME_RELATIVE_ALT,
        "params": [0, 0, 0, null, lat, lon, alt],
        "Altitude": alt,
        "AltitudeMode": 1,
        "AMSLAltAboveTerrain": null,
    })
}

/// The plan's bytes for one drone's track.
pub(super) fn plan(f: &Flight, t: &Track) -> Result<Vec<u8>, CrsError> {
    let alt = f.vehicle.alt_m;
    let cells = turns(&t.cells);
    let home = match cells.first() {
        Some(&(x, y)) => f.geo.cell_centre(x, y)?,
        None => f.geo.cell_centre(0, 0)?,
    };
    let mut items = vec![item(1, MAV_CMD_NAV_TAKEOFF, home.lat, home.lon, alt)];
    for &(x, y) in cells.iter().skip(1) {
        let p = f.geo.cell_centre(x, y)?;
        items.push(item(
            items.len() + 1,
            MAV_CMD_NAV_WAYPOINT,
            p.lat,
            p.lon,
            alt,
        ));
    }
    items.push(item(
        items.len() + 1,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
        0.0,
        0.0,
        0.0,
    ));
    let plan = json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_PX4,
            "vehicleType": VEHICLE_QUADROTOR,
            "cruiseSpeed": f.vehicle.speed_mps,
            "hoverSpeed": f.vehicle.speed_mps,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [home.lat, home.lon, 0],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    });
    Ok(serde_json::to_vec_pretty(&plan).unwrap_or_default())
}
