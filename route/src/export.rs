//! Mission files for each sortie and the plan-wide outputs.
//!
//! * QGroundControl `.plan` (JSON, mission version 2, `SimpleItem`s; see
//!   <https://docs.qgroundcontrol.com/master/en/qgc-dev-guide/file_formats/plan.html>).
//! * QGC WPL 110 `.waypoints` (tab-separated; row 0 = home; see
//!   <https://mavlink.io/en/file_formats/>).
//! * Litchi CSV (the DJI path used for the study's Inspire 1): the Litchi Mission
//!   Hub column header, at most 99 waypoints.
//! * KML (Google Earth; `lon,lat,alt` tuples, altitude relative to the ground).
//! * GeoJSON (RFC 7946; positions `[lon, lat]`).
//! * `summary.json` (FORMATS.md section 5).
//!
//! Every writer returns the file's text; the caller writes it (atomically).
//! Readers for the mission formats are here too, for round-trip checks.

use serde_json::{Value, json};

use crate::Error;
use crate::config::LatLon;
use crate::model::{M_PER_FT, Orchard, Xy};
use crate::plan::{Plan, Sortie};
use crate::wpml::KML_NS;
use crate::xml::{self, XmlWriter};

/// MAVLink command ids used in the missions (MAV_CMD enum).
pub mod mav_cmd {
    /// MAV_CMD_NAV_WAYPOINT: params [hold, accept radius, pass radius, yaw, lat, lon, alt].
    pub const NAV_WAYPOINT: u16 = 16;
    /// MAV_CMD_NAV_RETURN_TO_LAUNCH.
    pub const NAV_RETURN_TO_LAUNCH: u16 = 20;
    /// MAV_CMD_NAV_LAND.
    pub const NAV_LAND: u16 = 21;
    /// MAV_CMD_NAV_TAKEOFF: params [pitch, -, -, yaw, lat, lon, alt].
    pub const NAV_TAKEOFF: u16 = 22;
    /// MAV_CMD_DO_CHANGE_SPEED: params [speed type (1 = ground), speed m/s, throttle (-1 = no change), ...].
    pub const DO_CHANGE_SPEED: u16 = 178;
    /// MAV_CMD_DO_MOUNT_CONTROL: params [pitch, roll, yaw, -, -, -, mount mode].
    pub const DO_MOUNT_CONTROL: u16 = 205;
    /// MAV_CMD_VIDEO_START_CAPTURE: params [stream id (0 = all), status frequency, ...].
    pub const VIDEO_START_CAPTURE: u16 = 2500;
    /// MAV_CMD_VIDEO_STOP_CAPTURE: params [stream id, ...].
    pub const VIDEO_STOP_CAPTURE: u16 = 2501;
}

/// MAV_FRAME_GLOBAL (absolute altitude): the WPL home row.
const FRAME_GLOBAL: u8 = 0;
/// MAV_FRAME_MISSION: non-navigation items.
const FRAME_MISSION: u8 = 2;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT: altitude relative to home.
const FRAME_GLOBAL_RELATIVE_ALT: u8 = 3;
/// MAV_MOUNT_MODE_MAVLINK_TARGETING: the mount follows the angles it is sent.
const MOUNT_MODE_MAVLINK_TARGETING: f64 = 2.0;
/// Speed type "ground speed" of DO_CHANGE_SPEED.
const SPEED_TYPE_GROUND: f64 = 1.0;
/// QGC `firmwareType`: MAV_AUTOPILOT_PX4.
const FIRMWARE_PX4: u8 = 12;
/// QGC `vehicleType`: MAV_TYPE_QUADROTOR.
const VEHICLE_QUADROTOR: u8 = 2;
/// Litchi's per-mission waypoint limit.
pub const LITCHI_MAX_WAYPOINTS: usize = 99;

/// What the camera does on arriving at a waypoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VideoAction {
    /// Start recording (the leg's entry).
    Start,
    /// Stop recording (the leg's exit).
    Stop,
}

/// A waypoint of a sortie (the two ends of every leg).
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// Position.
    pub pos: LatLon,
    /// Local position (ft from home).
    pub xy: Xy,
    /// Altitude above home (ft).
    pub alt_ft: f64,
    /// Aircraft (and camera) heading, degrees clockwise from north, 0..360.
    pub yaw_deg: f64,
    /// Camera pitch (deg, negative = down).
    pub gimbal_pitch_deg: f64,
    /// Ground speed from this waypoint to the next (ft/s).
    pub speed_after_ft_s: f64,
    /// Video action on arrival.
    pub action: VideoAction,
    /// `"A-1..A-12 start"`-style label.
    pub label: String,
}

fn round(x: f64, decimals: i32) -> f64 {
    let f = 10f64.powi(decimals);
    let r = (x * f).round() / f;
    if r == 0.0 { 0.0 } else { r }
}

/// The sortie's waypoints: entry and exit of every leg.
pub fn waypoints(plan: &Plan, sortie: &Sortie) -> Vec<Waypoint> {
    let fm = &plan.flight;
    let mut out = Vec::with_capacity(2 * sortie.legs.len());
    for leg in &sortie.legs {
        let (entry, exit) = (
            plan.frame.to_latlon(leg.entry),
            plan.frame.to_latlon(leg.exit),
        );
        // The geodesic azimuth of travel at the leg's entry (WGS-84).
        let yaw = round(
            (crate::geo::bearing_deg(entry, exit) + fm.camera_yaw_offset_deg).rem_euclid(360.0),
            2,
        );
        let (lo, hi) = (
            leg.sections.first().copied().unwrap_or(0),
            leg.sections.last().copied().unwrap_or(0),
        );
        let name = if lo == hi {
            format!("{}-{lo}", leg.row)
        } else {
            format!("{}-{lo}..{}-{hi}", leg.row, leg.row)
        };
        for (xy, action, speed, what) in [
            (
                leg.entry,
                VideoAction::Start,
                fm.inspect_speed_ft_s,
                "start",
            ),
            (leg.exit, VideoAction::Stop, fm.transit_speed_ft_s, "end"),
        ] {
            let p = plan.frame.to_latlon(xy);
            out.push(Waypoint {
                pos: LatLon {
                    lat: round(p.lat, 9),
                    lon: round(p.lon, 9),
                },
                xy,
                alt_ft: fm.altitude_ft,
                yaw_deg: yaw,
                gimbal_pitch_deg: round(fm.gimbal_pitch_deg, 2),
                speed_after_ft_s: speed,
                action,
                label: format!("{name} {what}"),
            });
        }
    }
    out
}

/// One MAVLink mission item (the content shared by `.plan` and `.waypoints`).
#[derive(Debug, Clone, PartialEq)]
pub struct MissionItem {
    /// MAV_CMD id.
    pub command: u16,
    /// MAV_FRAME.
    pub frame: u8,
    /// The seven parameters (5..7 = lat, lon, alt for navigation items).
    pub params: [f64; 7],
}

/// The sortie's mission: takeoff, per leg (speed, waypoint with yaw, mount pitch,
/// speed, video start, waypoint, video stop), then return to launch.
pub fn mission_items(plan: &Plan, sortie: &Sortie) -> Vec<MissionItem> {
    let fm = &plan.flight;
    let alt_m = round(fm.altitude_ft * M_PER_FT, 3);
    let wps = waypoints(plan, sortie);
    let home = plan.home;
    let first_yaw = wps.first().map_or(0.0, |w| w.yaw_deg);
    let nav = |cmd: u16, w: &Waypoint| MissionItem {
        command: cmd,
        frame: FRAME_GLOBAL_RELATIVE_ALT,
        params: [0.0, 0.0, 0.0, w.yaw_deg, w.pos.lat, w.pos.lon, alt_m],
    };
    let cmd = |command: u16, p: [f64; 7]| MissionItem {
        command,
        frame: FRAME_MISSION,
        params: p,
    };
    let speed = |mps: f64| {
        cmd(
            mav_cmd::DO_CHANGE_SPEED,
            [SPEED_TYPE_GROUND, round(mps, 4), -1.0, 0.0, 0.0, 0.0, 0.0],
        )
    };
    let mut items = vec![MissionItem {
        command: mav_cmd::NAV_TAKEOFF,
        frame: FRAME_GLOBAL_RELATIVE_ALT,
        params: [0.0, 0.0, 0.0, first_yaw, home.lat, home.lon, alt_m],
    }];
    items.push(speed(fm.transit_speed_mps()));
    for pair in wps.chunks(2) {
        let [start, end] = pair else { continue };
        items.push(nav(mav_cmd::NAV_WAYPOINT, start));
        items.push(cmd(
            mav_cmd::DO_MOUNT_CONTROL,
            [
                start.gimbal_pitch_deg,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                MOUNT_MODE_MAVLINK_TARGETING,
            ],
        ));
        items.push(speed(fm.inspect_speed_mps()));
        items.push(cmd(mav_cmd::VIDEO_START_CAPTURE, [0.0; 7]));
        items.push(nav(mav_cmd::NAV_WAYPOINT, end));
        items.push(cmd(mav_cmd::VIDEO_STOP_CAPTURE, [0.0; 7]));
        items.push(speed(fm.transit_speed_mps()));
    }
    items.push(cmd(mav_cmd::NAV_RETURN_TO_LAUNCH, [0.0; 7]));
    items
}

fn is_nav(command: u16) -> bool {
    command < 100
}

/// The QGroundControl `.plan` file of a sortie (pretty JSON).
pub fn qgc_plan(plan: &Plan, sortie: &Sortie) -> String {
    let items: Vec<Value> = mission_items(plan, sortie)
        .iter()
        .enumerate()
        .map(|(i, it)| {
            let params: Vec<Value> = it.params.iter().map(|&p| json!(p)).collect();
            if is_nav(it.command) && it.command != mav_cmd::NAV_RETURN_TO_LAUNCH {
                json!({
                    "AMSLAltAboveTerrain": null,
                    "Altitude": it.params[6],
                    "AltitudeMode": 1,
                    "autoContinue": true,
                    "command": it.command,
                    "doJumpId": i + 1,
                    "frame": it.frame,
                    "params": params,
                    "type": "SimpleItem",
                })
            } else {
                json!({
                    "autoContinue": true,
                    "command": it.command,
                    "doJumpId": i + 1,
                    "frame": it.frame,
                    "params": params,
                    "type": "SimpleItem",
                })
            }
        })
        .collect();
    let v = json!({
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": round(plan.flight.transit_speed_mps(), 4),
            "firmwareType": FIRMWARE_PX4,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": round(plan.flight.inspect_speed_mps(), 4),
            "items": items,
            "plannedHomePosition": [plan.home.lat, plan.home.lon, 0.0],
            "vehicleType": VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    });
    serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"
}

fn parse_err(file: &str, message: String) -> Error {
    Error::Parse {
        file: file.to_string(),
        message,
    }
}

/// Reads the mission items and home of a QGroundControl `.plan` (SimpleItems only).
///
/// # Errors
/// [`Error::Parse`] when the JSON is not a plan of SimpleItems.
pub fn read_qgc_plan(text: &str) -> Result<(LatLon, Vec<MissionItem>), Error> {
    let e = |m: &str| parse_err(".plan", m.to_string());
    let v: Value = serde_json::from_str(text).map_err(|x| parse_err(".plan", x.to_string()))?;
    if v["fileType"] != "Plan" {
        return Err(e("fileType is not \"Plan\""));
    }
    let m = &v["mission"];
    if m["version"] != 2 {
        return Err(e("mission.version is not 2"));
    }
    let home = LatLon {
        lat: m["plannedHomePosition"][0]
            .as_f64()
            .ok_or_else(|| e("no home"))?,
        lon: m["plannedHomePosition"][1]
            .as_f64()
            .ok_or_else(|| e("no home"))?,
    };
    let mut out = Vec::new();
    for it in m["items"].as_array().ok_or_else(|| e("no mission.items"))? {
        if it["type"] != "SimpleItem" {
            return Err(e("only SimpleItems are supported"));
        }
        let p = it["params"]
            .as_array()
            .filter(|p| p.len() == 7)
            .ok_or_else(|| e("params must have 7 entries"))?;
        let mut params = [0.0; 7];
        for (d, s) in params.iter_mut().zip(p) {
            *d = s.as_f64().unwrap_or(f64::NAN);
        }
        out.push(MissionItem {
            command: it["command"].as_u64().ok_or_else(|| e("command"))? as u16,
            frame: it["frame"].as_u64().ok_or_else(|| e("frame"))? as u8,
            params,
        });
    }
    Ok((home, out))
}

/// The QGC WPL 110 `.waypoints` file of a sortie: header, home row 0, then the items.
pub fn qgc_wpl(plan: &Plan, sortie: &Sortie) -> String {
    let mut s = String::from("QGC WPL 110\n");
    s += &format!(
        "0\t1\t{FRAME_GLOBAL}\t{}\t0\t0\t0\t0\t{}\t{}\t0\t1\n",
        mav_cmd::NAV_WAYPOINT,
        plan.home.lat,
        plan.home.lon
    );
    for (i, it) in mission_items(plan, sortie).iter().enumerate() {
        let p = it.params.map(|x| x.to_string());
        s += &format!(
            "{}\t0\t{}\t{}\t{}\t1\n",
            i + 1,
            it.frame,
            it.command,
            p.join("\t")
        );
    }
    s
}

/// Reads a QGC WPL 110 file: the home row and the items after it.
///
/// # Errors
/// [`Error::Parse`] naming the bad line.
pub fn read_qgc_wpl(text: &str) -> Result<(LatLon, Vec<MissionItem>), Error> {
    let mut lines = text.lines();
    if lines.next().map(str::trim) != Some("QGC WPL 110") {
        return Err(parse_err(
            ".waypoints",
            "first line is not \"QGC WPL 110\"".into(),
        ));
    }
    let mut home = None;
    let mut items = Vec::new();
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split('\t').collect();
        let bad = || {
            parse_err(
                ".waypoints",
                format!("line {}: expected 12 tab-separated fields", n + 2),
            )
        };
        if f.len() != 12 {
            return Err(bad());
        }
        let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad());
        let index = num(0)? as usize;
        if index != n {
            return Err(parse_err(
                ".waypoints",
                format!("line {}: index {index}, expected {n}", n + 2),
            ));
        }
        let mut params = [0.0; 7];
        for (k, p) in params.iter_mut().enumerate() {
            *p = num(4 + k)?;
        }
        let item = MissionItem {
            command: num(3)? as u16,
            frame: num(2)? as u8,
            params,
        };
        if n == 0 {
            home = Some(LatLon {
                lat: params[4],
                lon: params[5],
            });
        } else {
            items.push(item);
        }
    }
    Ok((
        home.ok_or_else(|| parse_err(".waypoints", "no home row".into()))?,
        items,
    ))
}

/// The Litchi Mission Hub CSV header (15 action pairs).
pub fn litchi_header() -> Vec<String> {
    let mut h: Vec<String> = [
        "latitude",
        "longitude",
        "altitude(m)",
        "heading(deg)",
        "curvesize(m)",
        "rotationdir",
        "gimbalmode",
        "gimbalpitchangle",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for i in 1..=15 {
        h.push(format!("actiontype{i}"));
        h.push(format!("actionparam{i}"));
    }
    for s in [
        "altitudemode",
        "speed(m/s)",
        "poi_latitude",
        "poi_longitude",
        "poi_altitude(m)",
        "poi_altitudemode",
        "photo_timeinterval",
        "photo_distinterval",
    ] {
        h.push(s.to_string());
    }
    h
}

/// Litchi action: start recording.
const LITCHI_START_RECORDING: i32 = 2;
/// Litchi action: stop recording.
const LITCHI_STOP_RECORDING: i32 = 3;
/// Litchi gimbal mode: interpolate the pitch between waypoints.
const LITCHI_GIMBAL_INTERPOLATE: i32 = 2;

/// The Litchi CSV of a sortie.
///
/// # Errors
/// [`Error::TooManyWaypoints`] above [`LITCHI_MAX_WAYPOINTS`] (the planner never
/// produces such a sortie).
pub fn litchi_csv(plan: &Plan, sortie: &Sortie) -> Result<String, Error> {
    let wps = waypoints(plan, sortie);
    if wps.len() > LITCHI_MAX_WAYPOINTS {
        return Err(Error::TooManyWaypoints {
            sortie: sortie.index,
            count: wps.len(),
            max: LITCHI_MAX_WAYPOINTS,
            tool: "Litchi",
        });
    }
    let mut s = litchi_header().join(",") + "\n";
    for w in &wps {
        let action = match w.action {
            VideoAction::Start => LITCHI_START_RECORDING,
            VideoAction::Stop => LITCHI_STOP_RECORDING,
        };
        let mut f: Vec<String> = vec![
            w.pos.lat.to_string(),
            w.pos.lon.to_string(),
            round(w.alt_ft * M_PER_FT, 3).to_string(),
            w.yaw_deg.to_string(),
            "0".into(),
            "0".into(),
            LITCHI_GIMBAL_INTERPOLATE.to_string(),
            w.gimbal_pitch_deg.to_string(),
            action.to_string(),
            "0".into(),
        ];
        for _ in 1..15 {
            f.push("-1".into());
            f.push("0".into());
        }
        // altitudemode 0 = relative to the takeoff point; speed in m/s to the next waypoint.
        f.push("0".into());
        f.push(round(w.speed_after_ft_s * M_PER_FT, 4).to_string());
        f.extend(["0", "0", "0", "0", "-1", "-1"].map(String::from));
        s += &f.join(",");
        s.push('\n');
    }
    Ok(s)
}

/// A waypoint read back from a Litchi CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct LitchiWaypoint {
    /// Position.
    pub pos: LatLon,
    /// Altitude (m).
    pub altitude_m: f64,
    /// Heading (deg).
    pub heading_deg: f64,
    /// Gimbal pitch (deg).
    pub gimbal_pitch_deg: f64,
    /// First action type.
    pub action1: i32,
    /// Speed (m/s).
    pub speed_mps: f64,
}

/// Reads a Litchi CSV (checks the header).
///
/// # Errors
/// [`Error::Parse`] on a wrong header or a bad number.
pub fn read_litchi_csv(text: &str) -> Result<Vec<LitchiWaypoint>, Error> {
    let e = |m: String| parse_err("litchi.csv", m);
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = rd
        .headers()
        .map_err(|x| e(x.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    if header != litchi_header() {
        return Err(e("header is not the Litchi header".into()));
    }
    let col = |n: &str| header.iter().position(|h| h == n).unwrap_or(0);
    let (lat, lon, alt, hd, gp, a1, sp) = (
        col("latitude"),
        col("longitude"),
        col("altitude(m)"),
        col("heading(deg)"),
        col("gimbalpitchangle"),
        col("actiontype1"),
        col("speed(m/s)"),
    );
    let mut out = Vec::new();
    for (n, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|x| e(x.to_string()))?;
        let num = |i: usize| {
            rec.get(i)
                .and_then(|s| s.parse::<f64>().ok())
                .ok_or_else(|| {
                    e(format!(
                        "line {}: column {} is not a number",
                        n + 2,
                        header[i]
                    ))
                })
        };
        out.push(LitchiWaypoint {
            pos: LatLon {
                lat: num(lat)?,
                lon: num(lon)?,
            },
            altitude_m: num(alt)?,
            heading_deg: num(hd)?,
            gimbal_pitch_deg: num(gp)?,
            action1: num(a1)? as i32,
            speed_mps: num(sp)?,
        });
    }
    Ok(out)
}

/// The KML of a sortie (OGC KML 2.2): the flight path (home at ground, climb, legs,
/// home) and one placemark per waypoint, written with `quick-xml`.
///
/// # Errors
/// [`Error::Xml`] if writing fails.
pub fn kml(plan: &Plan, sortie: &Sortie) -> Result<String, Error> {
    let alt_m = round(plan.flight.altitude_ft * M_PER_FT, 3);
    let wps = waypoints(plan, sortie);
    let h = plan.home;
    let mut path = vec![
        format!("{},{},0", h.lon, h.lat),
        format!("{},{},{alt_m}", h.lon, h.lat),
    ];
    path.extend(
        wps.iter()
            .map(|w| format!("{},{},{alt_m}", w.pos.lon, w.pos.lat)),
    );
    path.push(format!("{},{},{alt_m}", h.lon, h.lat));
    path.push(format!("{},{},0", h.lon, h.lat));
    let mut x = XmlWriter::new("sortie.kml")?;
    x.open("kml", &[("xmlns", KML_NS)])?;
    x.open("Document", &[])?;
    x.text("name", &format!("sortie {}", sortie.index))?;
    x.open("Placemark", &[])?;
    x.text("name", &format!("sortie {} path", sortie.index))?;
    x.open("LineString", &[])?;
    x.text("altitudeMode", "relativeToGround")?;
    x.text("coordinates", &path.join(" "))?;
    x.close("LineString")?;
    x.close("Placemark")?;
    for (i, w) in wps.iter().enumerate() {
        x.open("Placemark", &[])?;
        x.text("name", &format!("WP{} {}", i + 1, w.label))?;
        x.open("Point", &[])?;
        x.text("altitudeMode", "relativeToGround")?;
        x.text(
            "coordinates",
            &format!("{},{},{alt_m}", w.pos.lon, w.pos.lat),
        )?;
        x.close("Point")?;
        x.close("Placemark")?;
    }
    x.close("Document")?;
    x.close("kml")?;
    x.finish()
}

/// Reads every `<coordinates>` element of a KML (in the KML 2.2 namespace) as
/// `(lon, lat, alt)` lists, in document order.
///
/// # Errors
/// [`Error::Parse`] when the document is not well-formed XML, its root is not a KML
/// 2.2 `kml` element, or a tuple is not three numbers.
pub fn read_kml_coordinates(text: &str) -> Result<Vec<Vec<[f64; 3]>>, Error> {
    let root = xml::parse(text, ".kml")?;
    if root.ns.as_deref() != Some(KML_NS) || root.name != "kml" {
        return Err(parse_err(
            ".kml",
            format!("root element is not {{{KML_NS}}}kml"),
        ));
    }
    let mut out = Vec::new();
    for e in root.descendants() {
        if e.name != "coordinates" || e.ns.as_deref() != Some(KML_NS) {
            continue;
        }
        let mut list = Vec::new();
        for tuple in e.text.split_whitespace() {
            let v: Vec<f64> = tuple.split(',').filter_map(|x| x.parse().ok()).collect();
            let [lon, lat, alt] = v[..] else {
                return Err(parse_err(".kml", format!("bad tuple {tuple:?}")));
            };
            list.push([lon, lat, alt]);
        }
        out.push(list);
    }
    Ok(out)
}

fn lonlat(plan: &Plan, p: Xy) -> Value {
    let q = plan.frame.to_latlon(p);
    json!([round(q.lon, 9), round(q.lat, 9)])
}

/// `route.geojson`: one LineString per sortie (home -> legs -> home), one per row,
/// and one per filmed section in targeted plans; positions `[lon, lat]`.
pub fn geojson(plan: &Plan, orchard: &Orchard) -> String {
    let mut features = Vec::new();
    for r in &orchard.rows {
        features.push(json!({
            "type": "Feature",
            "properties": {"kind": "row", "id": r.id, "block": r.block, "sections": r.sections},
            "geometry": {"type": "LineString", "coordinates": [lonlat(plan, r.start), lonlat(plan, r.end)]},
        }));
    }
    for s in &plan.sorties {
        let mut coords = vec![json!([plan.home.lon, plan.home.lat])];
        for l in &s.legs {
            coords.push(lonlat(plan, l.entry));
            coords.push(lonlat(plan, l.exit));
        }
        coords.push(json!([plan.home.lon, plan.home.lat]));
        features.push(json!({
            "type": "Feature",
            "properties": {"kind": "sortie", "index": s.index, "rows": s.rows(),
                           "distance_ft": round(s.distance_ft, 2), "flight_time_s": round(s.flight_time_s, 2)},
            "geometry": {"type": "LineString", "coordinates": coords},
        }));
        if plan.mode == crate::plan::PlanMode::Targeted {
            for l in &s.legs {
                let Some(ri) = orchard.row_index(&l.row) else {
                    continue;
                };
                for &k in &l.sections {
                    let Some((a, b)) = orchard.rows[ri].section_span(k, &orchard.frame) else {
                        continue;
                    };
                    features.push(json!({
                        "type": "Feature",
                        "properties": {"kind": "section", "id": crate::model::section_id(&l.row, k),
                                       "sortie": s.index,
                                       "emitters": crate::model::section_emitters(&l.row, k)},
                        "geometry": {"type": "LineString", "coordinates": [lonlat(plan, a), lonlat(plan, b)]},
                    }));
                }
            }
        }
    }
    let v = json!({"type": "FeatureCollection", "features": features});
    serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"
}

/// `summary.json` (FORMATS.md section 5) plus the plan's mode, method, flight model,
/// coverage and warnings.
pub fn summary(plan: &Plan) -> Value {
    let sorties: Vec<Value> = plan
        .sorties
        .iter()
        .map(|s| {
            json!({
                "index": s.index,
                "rows": s.rows(),
                "sections": s.section_ids(),
                "distance_ft": round(s.distance_ft, 2),
                "flight_time_s": round(s.flight_time_s, 2),
                "battery_margin_s": round(s.battery_margin_s, 2),
                "waypoints": 2 * s.legs.len(),
            })
        })
        .collect();
    let fm = &plan.flight;
    json!({
        "sorties": sorties,
        "battery_s": round(fm.battery_s, 2),
        "wind_mps": fm.wind_mps,
        "reserve_s": round(fm.reserve_s, 2),
        "mode": plan.mode,
        "method": plan.method,
        "inspect_speed_ft_s": round(fm.inspect_speed_ft_s, 4),
        "transit_speed_ft_s": fm.transit_speed_ft_s,
        "altitude_ft": fm.altitude_ft,
        "gimbal_pitch_deg": round(fm.gimbal_pitch_deg, 2),
        "coverage": {
            "footprint_across_ft": round(plan.coverage.footprint_across_ft, 2),
            "footprint_along_ft": round(plan.coverage.footprint_along_ft, 2),
            "max_frame_interval_s": round(plan.coverage.max_frame_interval_s, 3),
            "video_frame_overlap": round(plan.coverage.video_frame_overlap, 4),
        },
        "warnings": plan.warnings,
    })
}

/// A draft thermal flight manifest for the sortie (FORMATS.md section 1), so that
/// `orchard inspect` of the sortie's videos names the emitters: one `[[row]]` per
/// filmed leg with `start_ft` at the leg's entry, `direction` as flown, the
/// standoff along the camera axis, the block's emitter type, and explicit
/// `[[row.emitters]]`: the three manifolds of every filmed section (ids from
/// [`section_emitters`](crate::section_emitters)), placed `L/3` apart from `L/6`
/// into the section (`L` = section length). `[camera]` is the orchard's camera
/// (model, field of view, palette). Video paths are placeholders
/// `<row>-<leg>-{baseline,inspection}.mp4` to fill in.
///
/// The manifest is built as an [`orchard_formats::Manifest`] and serialised with
/// serde + `toml`, so any row id (quotes, unicode) gives valid TOML that
/// `orchard inspect` reads back unchanged.
///
/// # Errors
/// [`Error::Manifest`] when serialisation fails.
pub fn thermal_manifest(plan: &Plan, orchard: &Orchard, sortie: &Sortie) -> Result<String, Error> {
    use orchard_formats::{Camera, Direction, EmitterSpec, Emitters, Manifest, RowSpec};
    let cfg = &orchard.config;
    let standoff = (plan.flight.altitude_ft - cfg.flight.canopy_ft).hypot(plan.flight.offset_ft);
    let mut rows = Vec::with_capacity(sortie.legs.len());
    let mut seen: Vec<&str> = Vec::new();
    for (n, leg) in sortie.legs.iter().enumerate() {
        let Some(ri) = orchard.row_index(&leg.row) else {
            continue;
        };
        let row = &orchard.rows[ri];
        let l = row.section_length_ft;
        let len = row.length_ft();
        let (lo, hi) = (
            leg.sections.first().copied().unwrap_or(1),
            leg.sections.last().copied().unwrap_or(1),
        );
        let start_ft = if leg.reversed {
            (f64::from(hi) * l).min(len)
        } else {
            f64::from(lo - 1) * l
        };
        // A row filmed twice in one sortie gets the leg number as a suffix.
        let id = if seen.contains(&leg.row.as_str()) {
            format!("{}.{}", leg.row, n + 1)
        } else {
            leg.row.clone()
        };
        seen.push(&leg.row);
        let mut emitters = Vec::new();
        for &k in &leg.sections {
            for (j, e) in crate::model::section_emitters(&leg.row, k)
                .into_iter()
                .enumerate()
            {
                let pos = f64::from(k - 1) * l + (j as f64 + 0.5) * l / 3.0;
                if pos < len {
                    emitters.push(EmitterSpec {
                        id: e,
                        position_ft: round(pos, 3),
                    });
                }
            }
        }
        let video =
            |run: &str| std::path::PathBuf::from(format!("{}-{}-{run}.mp4", leg.row, n + 1));
        rows.push(RowSpec {
            id,
            emitter: row.emitter,
            baseline: video("baseline"),
            inspection: video("inspection"),
            clear: None,
            rgb: None,
            standoff_ft: round(standoff, 3),
            start_ft: round(start_ft, 3),
            direction: if leg.reversed {
                Direction::Reverse
            } else {
                Direction::Forward
            },
            emitters: Emitters::Explicit(emitters),
            geo: Default::default(),
        });
    }
    let manifest = Manifest {
        camera: Camera {
            model: Some(cfg.camera.model.clone()),
            hfov_deg: cfg.camera.hfov_deg,
            palette: cfg.camera.palette,
        },
        weather: None,
        rows,
        orchard: None,
    };
    let body = manifest
        .to_toml_string()
        .map_err(|e| Error::Manifest(e.to_string()))?;
    Ok(format!(
        "# Draft flight manifest for `orchard inspect` (FORMATS.md section 1), sortie {}.\n\
         # Replace the video paths with the sortie's recordings.\n\n{body}",
        sortie.index
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::OrchardConfig;
    use crate::plan::{SectionRef, plan_coverage, plan_targeted};
    use approx::assert_relative_eq;
    use std::path::Path;

    /// The bundled example orchard.
    fn orchard() -> Result<Orchard, Error> {
        Orchard::new(
            OrchardConfig::from_toml(include_str!("../data/ORCHARD.toml"), "t")?,
            Path::new("."),
        )
    }

    fn plans() -> Result<Vec<Plan>, Error> {
        let o = orchard()?;
        let flags = [("B", 3), ("B", 4), ("E", 9), ("H", 1)].map(|(r, k)| SectionRef {
            row: r.into(),
            section: k,
        });
        Ok(vec![
            plan_coverage(&o, 0.0)?,
            plan_targeted(&o, &flags, 4.0)?,
        ])
    }

    #[test]
    fn qgc_plan_round_trip() -> Result<(), Error> {
        for p in plans()? {
            for s in &p.sorties {
                let (home, items) = read_qgc_plan(&qgc_plan(&p, s))?;
                assert_eq!(home, p.home);
                let want = mission_items(&p, s);
                assert_eq!(items, want);
                assert_eq!(items[0].command, mav_cmd::NAV_TAKEOFF);
                assert_eq!(
                    items.last().map(|i| i.command),
                    Some(mav_cmd::NAV_RETURN_TO_LAUNCH)
                );
                let wps: Vec<&MissionItem> = items
                    .iter()
                    .filter(|i| i.command == mav_cmd::NAV_WAYPOINT)
                    .collect();
                assert_eq!(wps.len(), 2 * s.legs.len());
                // Waypoints are where the legs are, to better than 1 cm.
                for (w, ww) in wps.iter().zip(waypoints(&p, s)) {
                    let xy = p.frame.to_xy(LatLon {
                        lat: w.params[4],
                        lon: w.params[5],
                    });
                    assert!(xy.dist(ww.xy) < 0.03);
                    assert_eq!(w.frame, FRAME_GLOBAL_RELATIVE_ALT);
                }
                let v: Value = serde_json::from_str(&qgc_plan(&p, s))
                    .map_err(|e| Error::Plot(e.to_string()))?;
                assert_eq!(v["mission"]["firmwareType"], 12);
                assert_eq!(v["groundStation"], "QGroundControl");
            }
        }
        Ok(())
    }

    #[test]
    fn wpl_round_trip_and_tabs() -> Result<(), Error> {
        for p in plans()? {
            for s in &p.sorties {
                let text = qgc_wpl(&p, s);
                assert!(text.lines().skip(1).all(|l| l.split('\t').count() == 12));
                let (home, items) = read_qgc_wpl(&text)?;
                assert_eq!(home, p.home);
                assert_eq!(items, mission_items(&p, s));
            }
        }
        Ok(())
    }

    #[test]
    fn litchi_round_trip() -> Result<(), Error> {
        for p in plans()? {
            for s in &p.sorties {
                let back = read_litchi_csv(&litchi_csv(&p, s)?)?;
                let wps = waypoints(&p, s);
                assert_eq!(back.len(), wps.len());
                for (b, w) in back.iter().zip(&wps) {
                    assert_eq!(b.pos, w.pos);
                    assert_relative_eq!(b.altitude_m, 30.0 * M_PER_FT, epsilon = 1e-3);
                    assert_eq!(b.heading_deg, w.yaw_deg);
                    assert!((0.0..360.0).contains(&b.heading_deg));
                    let want = if w.action == VideoAction::Start { 2 } else { 3 };
                    assert_eq!(b.action1, want);
                }
                assert_eq!(litchi_header().len(), 8 + 30 + 8);
            }
        }
        Ok(())
    }

    #[test]
    fn kml_and_geojson_round_trip() -> Result<(), Error> {
        let o = orchard()?;
        for p in plans()? {
            for s in &p.sorties {
                let c = read_kml_coordinates(&kml(&p, s)?)?;
                let wps = waypoints(&p, s);
                assert_eq!(c.len(), 1 + wps.len());
                assert_eq!(c[0].len(), wps.len() + 4);
                for (t, w) in c[0][2..].iter().zip(&wps) {
                    assert_eq!((t[0], t[1]), (w.pos.lon, w.pos.lat));
                }
            }
            let g: Value =
                serde_json::from_str(&geojson(&p, &o)).map_err(|e| Error::Plot(e.to_string()))?;
            let f = g["features"].as_array().cloned().unwrap_or_default();
            let first_row = &f[0]["geometry"]["coordinates"][0];
            // [lon, lat] order: longitude first (about -85), latitude second (about 42.9).
            assert_relative_eq!(
                first_row[0].as_f64().unwrap_or(0.0),
                -85.2590,
                epsilon = 1e-7
            );
            assert_relative_eq!(
                first_row[1].as_f64().unwrap_or(0.0),
                42.8735,
                epsilon = 1e-7
            );
        }
        Ok(())
    }

    #[test]
    fn thermal_manifest_names_the_section_emitters() -> Result<(), Error> {
        let o = orchard()?;
        for p in plans()? {
            for s in &p.sorties {
                let text = thermal_manifest(&p, &o, s)?;
                // `orchard inspect` reads it (the formats crate's validating parser).
                let m = orchard_formats::Manifest::from_toml_str(&text)
                    .map_err(|e| Error::Manifest(e.to_string()))?;
                assert_eq!(m.rows.len(), s.legs.len());
                assert_eq!(m.camera.model.as_deref(), Some("flir-vue-pro-r-336"));
                assert!(
                    m.rows
                        .iter()
                        .all(|r| r.emitter == orchard_formats::EmitterKind::Hadar7110)
                );
                let v: toml::Value =
                    toml::from_str(&text).map_err(|e| Error::Plot(e.to_string()))?;
                let rows = v["row"].as_array().cloned().unwrap_or_default();
                assert_eq!(rows.len(), s.legs.len());
                for (r, leg) in rows.iter().zip(&s.legs) {
                    let ids: Vec<String> = r["emitters"]
                        .as_array()
                        .cloned()
                        .unwrap_or_default()
                        .iter()
                        .map(|e| e["id"].as_str().unwrap_or("").to_string())
                        .collect();
                    let want: Vec<String> = leg
                        .sections
                        .iter()
                        .flat_map(|&k| crate::section_emitters(&leg.row, k))
                        .filter(|e| ids.contains(e))
                        .collect();
                    assert_eq!(ids, want);
                    assert!(!ids.is_empty());
                    let dir = r["direction"].as_str().unwrap_or("");
                    assert_eq!(dir == "reverse", leg.reversed);
                    // The leg's entry is at start_ft along the row.
                    let row = &o.rows[o.row_index(&leg.row).unwrap_or(0)];
                    let start = r["start_ft"].as_float().unwrap_or(-1.0);
                    assert_relative_eq!(row.start.dist(leg.entry), start, epsilon = 1e-2);
                }
            }
        }
        Ok(())
    }

    /// Issue 14, bad input: a row id with a quote and unicode, a spinner block and a
    /// black-hot camera must give a manifest the manifest parser accepts as written.
    #[test]
    fn thermal_manifest_quotes_unicode_and_orchard_kinds() -> Result<(), Error> {
        let dir = tempfile::tempdir()?;
        let rows = r#"{"type": "FeatureCollection", "features": [
          {"type": "Feature", "properties": {"id": "A\"1 é"},
           "geometry": {"type": "LineString", "coordinates": [[-85.2590, 42.8735], [-85.2578, 42.8735]]}}]}"#;
        std::fs::write(dir.path().join("rows.geojson"), rows)?;
        let text = r#"
[home]
lat = 42.873
lon = -85.258
[camera]
model = "dji-m30t-ir"
palette = "black-hot"
hfov_deg = 61.0
[[block]]
id = "w"
rows_geojson = "rows.geojson"
emitter = "spinner"
"#;
        let o = Orchard::new(OrchardConfig::from_toml(text, "t")?, dir.path())?;
        assert_eq!(o.rows[0].id, "A\"1 é");
        let p = plan_coverage(&o, 0.0)?;
        let toml_text = thermal_manifest(&p, &o, &p.sorties[0])?;
        let m = orchard_formats::Manifest::from_toml_str(&toml_text)
            .map_err(|e| Error::Manifest(e.to_string()))?;
        assert_eq!(m.rows.len(), 1);
        assert_eq!(m.rows[0].id, "A\"1 é");
        assert_eq!(m.rows[0].emitter, orchard_formats::EmitterKind::Spinner);
        assert_eq!(m.camera.model.as_deref(), Some("dji-m30t-ir"));
        assert_eq!(m.camera.palette, orchard_formats::Palette::BlackHot);
        assert_eq!(m.camera.hfov_deg, 61.0);
        // The emitter ids carry the row id too.
        assert_eq!(m.rows[0].emitter_positions()[0].id, "A\"1 é1");
        Ok(())
    }

    /// The sortie KML checked against the OGC KML 2.2 schema's structure by the
    /// shared checker ([`orchard_formats::kml_check`]: namespace, element order,
    /// leaf values, `lon,lat[,alt]` coordinates, one geometry per Placemark), and
    /// what a sortie holds: the path LineString first, then one Point per waypoint,
    /// every coordinate with its altitude.
    fn check_ogc_kml(text: &str) {
        let s = orchard_formats::kml_check::check_kml(text).unwrap_or_else(|e| panic!("{e}"));
        assert!(s.placemarks.len() >= 2, "a path and waypoints");
        assert_eq!(s.placemarks[0].geometry, "LineString");
        assert!(s.placemarks[1..].iter().all(|p| p.geometry == "Point"));
        assert!(s.placemarks.iter().all(|p| p.name.is_some()));
        assert!(
            s.placemarks
                .iter()
                .flat_map(|p| &p.coordinates)
                .all(|t| t.len() == 3)
        );
    }

    #[test]
    fn kml_is_valid_ogc_kml_2_2() -> Result<(), Error> {
        for p in plans()? {
            for s in &p.sorties {
                check_ogc_kml(&kml(&p, s)?);
            }
        }
        // Labels with markup characters are escaped, not broken.
        let p = plans()?.remove(0);
        let mut s = p.sorties[0].clone();
        s.legs[0].row = "A<&>\"é".into();
        let text = kml(&p, &s)?;
        check_ogc_kml(&text);
        let root = xml::parse(&text, "k")?;
        assert!(
            root.descendants()
                .iter()
                .any(|e| e.name == "name" && e.text.starts_with("WP1 A<&>\"é-"))
        );
        Ok(())
    }

    #[test]
    fn litchi_refuses_more_than_99_waypoints() -> Result<(), Error> {
        let p = plans()?.remove(0);
        let mut s = p.sorties[0].clone();
        let leg = s.legs[0].clone();
        s.legs = vec![leg; 50];
        let e = litchi_csv(&p, &s)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("100 waypoints") && e.contains("99") && e.contains("Litchi"),
            "{e}"
        );
        s.legs.truncate(49);
        assert_eq!(litchi_csv(&p, &s)?.lines().count(), 1 + 98);
        Ok(())
    }

    #[test]
    fn heading_convention() -> Result<(), Error> {
        // The example orchard's rows run east (azimuth 89.9996 deg at the west end,
        // Python geographiclib 2.1) and alternate direction: 90 or 270 deg.
        for p in plans()? {
            for s in &p.sorties {
                for (w, leg) in waypoints(&p, s)
                    .iter()
                    .zip(s.legs.iter().flat_map(|l| [l, l]))
                {
                    let want = if leg.reversed { 270.0 } else { 90.0 };
                    assert!((w.yaw_deg - want).abs() < 0.01, "{} vs {want}", w.yaw_deg);
                }
            }
        }
        Ok(())
    }
}
