//! DJI WPML KMZ (`sortie-N.kmz`) for DJI Pilot 2 and the DJI enterprise drones that
//! carry thermal cameras (M30T, M3T, M300/M350 RTK with H20T).
//!
//! # Method
//! The KMZ is a zip archive holding `wpmz/template.kml` (the editable waypoint
//! template) and `wpmz/waylines.wpml` (what the aircraft executes), both KML 2.2
//! documents extended with the `wpml` namespace `http://www.dji.com/wpmz/1.0.2`, as
//! DJI's published WPML reference (Cloud API, "DJI WPML": template.kml,
//! waylines.wpml, common elements) specifies. Per sortie:
//!
//! * `wpml:missionConfig`: fly to the first waypoint `safely`, `goHome` when done,
//!   go back on a lost link, safe take-off height = the flight altitude, transitional
//!   speed = the transit speed, `droneInfo`/`payloadInfo` from `[dji]`
//!   ([`DjiConfig`]).
//! * One wayline (`Folder`, template and wayline id 0), heights relative to the take-off
//!   point (`executeHeightMode` `relativeToStartPoint`, the planner's altitude above
//!   home), global speed = the transit speed.
//! * One `Placemark` per planner waypoint (the two ends of every filmed leg), indexed
//!   from 0: `waypointSpeed` to the next waypoint (inspection speed along a leg,
//!   transit speed after it), the heading as `smoothTransition` to the leg's geodesic
//!   azimuth (DJI's `[-180, 180]` convention, integer degrees as the schema types it),
//!   straight segments that stop at the point, the gimbal pitch in
//!   `waypointGimbalHeadingParam` (and `gimbalPitchAngle` with `usePointSetting` in
//!   the template).
//! * Actions on reaching a leg's entry: `gimbalRotate` (absolute pitch, roll and yaw
//!   off) then `startRecord`; on reaching its exit: `stopRecord`. Each group fires at
//!   its own waypoint only (`reachPoint`, start index = end index).
//!
//! Every element is written through `quick-xml` (escaped), and [`read_kmz`] reads a
//! KMZ back into [`WpmlMission`] for the round-trip checks.

use std::io::{Cursor, Read, Write};

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipArchive, ZipWriter};

use crate::Error;
use crate::config::{DjiConfig, LatLon};
use crate::export::{VideoAction, Waypoint, waypoints};
use crate::geo::M_PER_FT;
use crate::plan::{Plan, Sortie};
use crate::xml::{self, Element, XmlWriter};

/// The KML 2.2 namespace (OGC).
pub const KML_NS: &str = "http://www.opengis.net/kml/2.2";
/// The DJI WPML namespace.
pub const WPML_NS: &str = "http://www.dji.com/wpmz/1.0.2";
/// Path of the template inside the KMZ.
pub const TEMPLATE_PATH: &str = "wpmz/template.kml";
/// Path of the executable waylines inside the KMZ.
pub const WAYLINES_PATH: &str = "wpmz/waylines.wpml";

/// Safe take-off height range of `wpml:takeOffSecurityHeight` (m).
const TAKEOFF_SECURITY_RANGE_M: (f64, f64) = (2.0, 1500.0);
/// The straight, stop-at-point turn mode (the legs are filmed on straight lines).
const TURN_MODE: &str = "toPointAndStopWithDiscontinuityCurvature";
/// Yaw rotates the short way round between waypoints.
const HEADING_PATH_MODE: &str = "followBadArc";

/// One waypoint read back from a WPML document.
#[derive(Debug, Clone, PartialEq)]
pub struct WpmlWaypoint {
    /// `wpml:index`.
    pub index: usize,
    /// Position (`Point/coordinates`, longitude first).
    pub pos: LatLon,
    /// `wpml:executeHeight` (waylines) or the global height (template), m.
    pub height_m: f64,
    /// `wpml:waypointSpeed` (m/s).
    pub speed_mps: f64,
    /// `wpml:waypointHeadingAngle` (deg, `[-180, 180]`, clockwise from north).
    pub heading_deg: f64,
    /// Gimbal pitch (deg, negative down): `waypointGimbalPitchAngle` in the
    /// waylines, `gimbalPitchAngle` in the template.
    pub gimbal_pitch_deg: f64,
    /// Pitch of the `gimbalRotate` action at this waypoint, if any (deg).
    pub rotate_pitch_deg: Option<f64>,
    /// `wpml:actionActuatorFunc` of every action at this waypoint, in order.
    pub actions: Vec<String>,
}

/// A KMZ read back by [`read_kmz`].
#[derive(Debug, Clone, PartialEq)]
pub struct WpmlMission {
    /// `wpml:executeHeightMode` of the wayline.
    pub execute_height_mode: String,
    /// `wpml:autoFlightSpeed` of the wayline (m/s).
    pub auto_flight_speed_mps: f64,
    /// `wpml:finishAction`.
    pub finish_action: String,
    /// `wpml:droneEnumValue`.
    pub drone_enum: u32,
    /// `wpml:payloadEnumValue`.
    pub payload_enum: u32,
    /// The executable waypoints (`waylines.wpml`).
    pub waylines: Vec<WpmlWaypoint>,
    /// The template's waypoints (`template.kml`).
    pub template: Vec<WpmlWaypoint>,
}

fn num(x: f64) -> String {
    // Shortest round-trip form; no exponent for the magnitudes written here.
    let r = (x * 1e9).round() / 1e9;
    if r == 0.0 { "0".into() } else { format!("{r}") }
}

/// Heading in DJI's convention: `[-180, 180]`, whole degrees.
fn dji_heading(yaw_deg: f64) -> i32 {
    let h = yaw_deg.rem_euclid(360.0);
    let h = if h > 180.0 { h - 360.0 } else { h };
    h.round() as i32
}

fn coords(p: LatLon) -> String {
    format!("{},{}", num(p.lon), num(p.lat))
}

fn alt_m(plan: &Plan) -> f64 {
    plan.flight.altitude_ft * M_PER_FT
}

fn mission_config(w: &mut XmlWriter, plan: &Plan, dji: &DjiConfig) -> Result<(), Error> {
    let (lo, hi) = TAKEOFF_SECURITY_RANGE_M;
    w.open("wpml:missionConfig", &[])?;
    w.text("wpml:flyToWaylineMode", "safely")?;
    w.text("wpml:finishAction", "goHome")?;
    w.text("wpml:exitOnRCLost", "executeLostAction")?;
    w.text("wpml:executeRCLostAction", "goBack")?;
    // The aircraft climbs to this height above take-off before flying to the first
    // waypoint: the flight altitude, within the range the schema allows.
    w.text(
        "wpml:takeOffSecurityHeight",
        &num(alt_m(plan).clamp(lo, hi)),
    )?;
    w.text(
        "wpml:globalTransitionalSpeed",
        &num(plan.flight.transit_speed_mps()),
    )?;
    w.text("wpml:globalRTHHeight", &num(alt_m(plan)))?;
    w.open("wpml:droneInfo", &[])?;
    w.text("wpml:droneEnumValue", &dji.drone_enum.to_string())?;
    w.text("wpml:droneSubEnumValue", &dji.drone_sub_enum.to_string())?;
    w.close("wpml:droneInfo")?;
    w.open("wpml:payloadInfo", &[])?;
    w.text("wpml:payloadEnumValue", &dji.payload_enum.to_string())?;
    w.text(
        "wpml:payloadPositionIndex",
        &dji.payload_position.to_string(),
    )?;
    w.close("wpml:payloadInfo")?;
    w.close("wpml:missionConfig")
}

fn heading_param(w: &mut XmlWriter, wp: &Waypoint) -> Result<(), Error> {
    w.open("wpml:waypointHeadingParam", &[])?;
    w.text("wpml:waypointHeadingMode", "smoothTransition")?;
    w.text(
        "wpml:waypointHeadingAngle",
        &dji_heading(wp.yaw_deg).to_string(),
    )?;
    w.text("wpml:waypointHeadingPathMode", HEADING_PATH_MODE)?;
    w.close("wpml:waypointHeadingParam")
}

fn turn_param(w: &mut XmlWriter) -> Result<(), Error> {
    w.open("wpml:waypointTurnParam", &[])?;
    w.text("wpml:waypointTurnMode", TURN_MODE)?;
    w.text("wpml:waypointTurnDampingDist", "0")?;
    w.close("wpml:waypointTurnParam")
}

/// The action group at waypoint `index`: gimbal pitch and start recording at a
/// leg's entry, stop recording at its exit.
fn action_group(
    w: &mut XmlWriter,
    group_id: usize,
    index: usize,
    wp: &Waypoint,
    dji: &DjiConfig,
) -> Result<(), Error> {
    let payload = dji.payload_position.to_string();
    w.open("wpml:actionGroup", &[])?;
    w.text("wpml:actionGroupId", &group_id.to_string())?;
    w.text("wpml:actionGroupStartIndex", &index.to_string())?;
    w.text("wpml:actionGroupEndIndex", &index.to_string())?;
    w.text("wpml:actionGroupMode", "sequence")?;
    w.open("wpml:actionTrigger", &[])?;
    w.text("wpml:actionTriggerType", "reachPoint")?;
    w.close("wpml:actionTrigger")?;
    let mut action_id = 0;
    let mut action = |w: &mut XmlWriter, func: &str, params: &[(&str, String)]| {
        w.open("wpml:action", &[])?;
        w.text("wpml:actionId", &action_id.to_string())?;
        w.text("wpml:actionActuatorFunc", func)?;
        w.open("wpml:actionActuatorFuncParam", &[])?;
        for (k, v) in params {
            w.text(k, v)?;
        }
        w.close("wpml:actionActuatorFuncParam")?;
        action_id += 1;
        w.close("wpml:action")
    };
    match wp.action {
        VideoAction::Start => {
            action(
                w,
                "gimbalRotate",
                &[
                    ("wpml:gimbalHeadingYawBase", "north".into()),
                    ("wpml:gimbalRotateMode", "absoluteAngle".into()),
                    ("wpml:gimbalPitchRotateEnable", "1".into()),
                    ("wpml:gimbalPitchRotateAngle", num(wp.gimbal_pitch_deg)),
                    ("wpml:gimbalRollRotateEnable", "0".into()),
                    ("wpml:gimbalRollRotateAngle", "0".into()),
                    ("wpml:gimbalYawRotateEnable", "0".into()),
                    ("wpml:gimbalYawRotateAngle", "0".into()),
                    ("wpml:gimbalRotateTimeEnable", "0".into()),
                    ("wpml:gimbalRotateTime", "0".into()),
                    ("wpml:payloadPositionIndex", payload.clone()),
                ],
            )?;
            action(
                w,
                "startRecord",
                &[
                    ("wpml:payloadPositionIndex", payload.clone()),
                    ("wpml:fileSuffix", wp.label.clone()),
                    ("wpml:payloadLensIndex", "ir".into()),
                    ("wpml:useGlobalPayloadLensIndex", "0".into()),
                ],
            )?;
        }
        VideoAction::Stop => {
            action(
                w,
                "stopRecord",
                &[
                    ("wpml:payloadPositionIndex", payload.clone()),
                    ("wpml:payloadLensIndex", "ir".into()),
                ],
            )?;
        }
    }
    w.close("wpml:actionGroup")
}

fn point(w: &mut XmlWriter, wp: &Waypoint) -> Result<(), Error> {
    w.open("Point", &[])?;
    w.text("coordinates", &coords(wp.pos))?;
    w.close("Point")
}

fn kml_open(w: &mut XmlWriter) -> Result<(), Error> {
    w.open("kml", &[("xmlns", KML_NS), ("xmlns:wpml", WPML_NS)])?;
    w.open("Document", &[])
}

/// `wpmz/template.kml` of a sortie.
///
/// # Errors
/// [`Error::Xml`] if writing fails.
pub fn template_kml(plan: &Plan, sortie: &Sortie, dji: &DjiConfig) -> Result<String, Error> {
    let wps = waypoints(plan, sortie);
    let mut w = XmlWriter::new("wpmz/template.kml")?;
    kml_open(&mut w)?;
    w.text("wpml:author", "orchard")?;
    mission_config(&mut w, plan, dji)?;
    w.open("Folder", &[])?;
    w.text("wpml:templateType", "waypoint")?;
    w.text("wpml:templateId", "0")?;
    w.open("wpml:waylineCoordinateSysParam", &[])?;
    w.text("wpml:coordinateMode", "WGS84")?;
    w.text("wpml:heightMode", "relativeToStartPoint")?;
    w.close("wpml:waylineCoordinateSysParam")?;
    w.text(
        "wpml:autoFlightSpeed",
        &num(plan.flight.transit_speed_mps()),
    )?;
    w.text("wpml:globalHeight", &num(alt_m(plan)))?;
    w.text("wpml:caliFlightEnable", "0")?;
    w.text("wpml:gimbalPitchMode", "usePointSetting")?;
    w.open("wpml:globalWaypointHeadingParam", &[])?;
    w.text("wpml:waypointHeadingMode", "followWayline")?;
    w.text("wpml:waypointHeadingPathMode", HEADING_PATH_MODE)?;
    w.close("wpml:globalWaypointHeadingParam")?;
    w.text("wpml:globalWaypointTurnMode", TURN_MODE)?;
    w.text("wpml:globalUseStraightLine", "1")?;
    for (i, wp) in wps.iter().enumerate() {
        w.open("Placemark", &[])?;
        point(&mut w, wp)?;
        w.text("wpml:index", &i.to_string())?;
        w.text("wpml:useGlobalHeight", "1")?;
        w.text("wpml:useGlobalSpeed", "0")?;
        w.text("wpml:waypointSpeed", &num(wp.speed_after_ft_s * M_PER_FT))?;
        w.text("wpml:useGlobalHeadingParam", "0")?;
        heading_param(&mut w, wp)?;
        w.text("wpml:useGlobalTurnParam", "1")?;
        w.text("wpml:gimbalPitchAngle", &num(wp.gimbal_pitch_deg))?;
        action_group(&mut w, i, i, wp, dji)?;
        w.close("Placemark")?;
    }
    w.close("Folder")?;
    w.close("Document")?;
    w.close("kml")?;
    w.finish()
}

/// `wpmz/waylines.wpml` of a sortie.
///
/// # Errors
/// [`Error::Xml`] if writing fails.
pub fn waylines_wpml(plan: &Plan, sortie: &Sortie, dji: &DjiConfig) -> Result<String, Error> {
    let wps = waypoints(plan, sortie);
    let mut w = XmlWriter::new("wpmz/waylines.wpml")?;
    kml_open(&mut w)?;
    mission_config(&mut w, plan, dji)?;
    w.open("Folder", &[])?;
    w.text("wpml:templateId", "0")?;
    w.text("wpml:executeHeightMode", "relativeToStartPoint")?;
    w.text("wpml:waylineId", "0")?;
    w.text(
        "wpml:autoFlightSpeed",
        &num(plan.flight.transit_speed_mps()),
    )?;
    for (i, wp) in wps.iter().enumerate() {
        w.open("Placemark", &[])?;
        point(&mut w, wp)?;
        w.text("wpml:index", &i.to_string())?;
        w.text("wpml:executeHeight", &num(alt_m(plan)))?;
        w.text("wpml:waypointSpeed", &num(wp.speed_after_ft_s * M_PER_FT))?;
        heading_param(&mut w, wp)?;
        turn_param(&mut w)?;
        w.text("wpml:useStraightLine", "1")?;
        action_group(&mut w, i, i, wp, dji)?;
        w.open("wpml:waypointGimbalHeadingParam", &[])?;
        w.text("wpml:waypointGimbalPitchAngle", &num(wp.gimbal_pitch_deg))?;
        w.text("wpml:waypointGimbalYawAngle", "0")?;
        w.close("wpml:waypointGimbalHeadingParam")?;
        w.close("Placemark")?;
    }
    w.close("Folder")?;
    w.close("Document")?;
    w.close("kml")?;
    w.finish()
}

/// The sortie as a DJI WPML KMZ (zip, deflate): `wpmz/template.kml` and
/// `wpmz/waylines.wpml`. The archive is byte-for-byte reproducible (fixed
/// timestamps).
///
/// # Errors
/// [`Error::Xml`] or [`Error::Zip`] if writing fails.
pub fn kmz(plan: &Plan, sortie: &Sortie, dji: &DjiConfig) -> Result<Vec<u8>, Error> {
    let zerr = |e: &dyn std::fmt::Display| Error::Zip(e.to_string());
    let opts = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .last_modified_time(DateTime::default());
    let mut z = ZipWriter::new(Cursor::new(Vec::new()));
    for (path, text) in [
        (TEMPLATE_PATH, template_kml(plan, sortie, dji)?),
        (WAYLINES_PATH, waylines_wpml(plan, sortie, dji)?),
    ] {
        z.start_file(path, opts).map_err(|e| zerr(&e))?;
        z.write_all(text.as_bytes()).map_err(|e| zerr(&e))?;
    }
    Ok(z.finish().map_err(|e| zerr(&e))?.into_inner())
}

fn perr(file: &str, m: impl Into<String>) -> Error {
    Error::Parse {
        file: file.to_string(),
        message: m.into(),
    }
}

fn req<'a>(e: &'a Element, name: &str, file: &str) -> Result<&'a str, Error> {
    e.child_text(WPML_NS, name)
        .ok_or_else(|| perr(file, format!("<{}> lacks wpml:{name}", e.name)))
}

fn req_f64(e: &Element, name: &str, file: &str) -> Result<f64, Error> {
    let t = req(e, name, file)?;
    t.parse()
        .map_err(|_| perr(file, format!("wpml:{name} = {t:?} is not a number")))
}

fn placemark(
    p: &Element,
    file: &str,
    height_m: f64,
    template: bool,
) -> Result<WpmlWaypoint, Error> {
    let c = p
        .child(KML_NS, "Point")
        .and_then(|pt| pt.child_text(KML_NS, "coordinates"))
        .ok_or_else(|| perr(file, "Placemark without Point/coordinates"))?;
    let v: Vec<f64> = c.split(',').filter_map(|x| x.trim().parse().ok()).collect();
    let [lon, lat, ..] = v[..] else {
        return Err(perr(file, format!("bad coordinates {c:?}")));
    };
    let heading = p
        .child(WPML_NS, "waypointHeadingParam")
        .ok_or_else(|| perr(file, "Placemark without wpml:waypointHeadingParam"))?;
    let gimbal_pitch_deg = if template {
        req_f64(p, "gimbalPitchAngle", file)?
    } else {
        let g = p
            .child(WPML_NS, "waypointGimbalHeadingParam")
            .ok_or_else(|| perr(file, "Placemark without wpml:waypointGimbalHeadingParam"))?;
        req_f64(g, "waypointGimbalPitchAngle", file)?
    };
    let height_m = if template {
        height_m
    } else {
        req_f64(p, "executeHeight", file)?
    };
    let mut actions = Vec::new();
    let mut rotate_pitch_deg = None;
    let index = req_f64(p, "index", file)? as usize;
    for g in p.all(WPML_NS, "actionGroup") {
        let (a, b) = (
            req_f64(g, "actionGroupStartIndex", file)? as usize,
            req_f64(g, "actionGroupEndIndex", file)? as usize,
        );
        if (a, b) != (index, index) {
            return Err(perr(
                file,
                format!("action group at waypoint {index} spans {a}..{b}"),
            ));
        }
        for act in g.all(WPML_NS, "action") {
            let f = req(act, "actionActuatorFunc", file)?.to_string();
            if f == "gimbalRotate" {
                let prm = act
                    .child(WPML_NS, "actionActuatorFuncParam")
                    .ok_or_else(|| perr(file, "gimbalRotate without parameters"))?;
                rotate_pitch_deg = Some(req_f64(prm, "gimbalPitchRotateAngle", file)?);
            }
            actions.push(f);
        }
    }
    Ok(WpmlWaypoint {
        index,
        pos: LatLon { lat, lon },
        height_m,
        speed_mps: req_f64(p, "waypointSpeed", file)?,
        heading_deg: req_f64(heading, "waypointHeadingAngle", file)?,
        gimbal_pitch_deg,
        rotate_pitch_deg,
        actions,
    })
}

/// Root `kml` element (KML namespace) and its `Document`.
fn document<'a>(root: &'a Element, file: &str) -> Result<&'a Element, Error> {
    if root.ns.as_deref() != Some(KML_NS) || root.name != "kml" {
        return Err(perr(file, format!("root element is not {{{KML_NS}}}kml")));
    }
    root.child(KML_NS, "Document")
        .ok_or_else(|| perr(file, "no Document"))
}

/// Reads a KMZ written by [`kmz`] (or any WPML waypoint KMZ with one wayline).
///
/// # Errors
/// [`Error::Parse`] when an entry is missing, an XML document is not well formed, or
/// a required WPML element is absent or not a number; [`Error::Zip`] when the archive
/// cannot be read.
pub fn read_kmz(bytes: &[u8]) -> Result<WpmlMission, Error> {
    let zerr = |e: &dyn std::fmt::Display| Error::Zip(e.to_string());
    let mut z = ZipArchive::new(Cursor::new(bytes)).map_err(|e| zerr(&e))?;
    let mut read = |path: &str| -> Result<String, Error> {
        let mut f = z
            .by_name(path)
            .map_err(|_| perr("sortie.kmz", format!("no {path} in the archive")))?;
        let mut s = String::new();
        f.read_to_string(&mut s)?;
        Ok(s)
    };
    let (template_text, waylines_text) = (read(TEMPLATE_PATH)?, read(WAYLINES_PATH)?);

    let troot = xml::parse(&template_text, TEMPLATE_PATH)?;
    let tdoc = document(&troot, TEMPLATE_PATH)?;
    let tfolder = tdoc
        .child(KML_NS, "Folder")
        .ok_or_else(|| perr(TEMPLATE_PATH, "no Folder"))?;
    let global_h = req_f64(tfolder, "globalHeight", TEMPLATE_PATH)?;
    let template = tfolder
        .all(KML_NS, "Placemark")
        .map(|p| placemark(p, TEMPLATE_PATH, global_h, true))
        .collect::<Result<Vec<_>, _>>()?;

    let wroot = xml::parse(&waylines_text, WAYLINES_PATH)?;
    let wdoc = document(&wroot, WAYLINES_PATH)?;
    let cfg = wdoc
        .child(WPML_NS, "missionConfig")
        .ok_or_else(|| perr(WAYLINES_PATH, "no wpml:missionConfig"))?;
    let drone = cfg
        .child(WPML_NS, "droneInfo")
        .ok_or_else(|| perr(WAYLINES_PATH, "no wpml:droneInfo"))?;
    let payload = cfg
        .child(WPML_NS, "payloadInfo")
        .ok_or_else(|| perr(WAYLINES_PATH, "no wpml:payloadInfo"))?;
    let folder = wdoc
        .child(KML_NS, "Folder")
        .ok_or_else(|| perr(WAYLINES_PATH, "no Folder"))?;
    let waylines = folder
        .all(KML_NS, "Placemark")
        .map(|p| placemark(p, WAYLINES_PATH, f64::NAN, false))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(WpmlMission {
        execute_height_mode: req(folder, "executeHeightMode", WAYLINES_PATH)?.to_string(),
        auto_flight_speed_mps: req_f64(folder, "autoFlightSpeed", WAYLINES_PATH)?,
        finish_action: req(cfg, "finishAction", WAYLINES_PATH)?.to_string(),
        drone_enum: req_f64(drone, "droneEnumValue", WAYLINES_PATH)? as u32,
        payload_enum: req_f64(payload, "payloadEnumValue", WAYLINES_PATH)? as u32,
        waylines,
        template,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::OrchardConfig;
    use crate::model::Orchard;
    use crate::plan::{SectionRef, plan_coverage, plan_targeted};
    use approx::assert_abs_diff_eq;
    use std::path::Path;

    fn orchard() -> Result<Orchard, Error> {
        Orchard::new(
            OrchardConfig::from_toml(include_str!("../data/ORCHARD.toml"), "t")?,
            Path::new("."),
        )
    }

    fn plans(o: &Orchard) -> Result<Vec<Plan>, Error> {
        let flags = [("B", 3), ("B", 4), ("E", 9), ("H", 1)].map(|(r, k)| SectionRef {
            row: r.into(),
            section: k,
        });
        Ok(vec![plan_coverage(o, 0.0)?, plan_targeted(o, &flags, 4.0)?])
    }

    /// Write, read back with quick-xml, compare with the plan.
    #[test]
    fn kmz_round_trip_matches_the_plan() -> Result<(), Error> {
        let o = orchard()?;
        let dji = DjiConfig::default();
        for p in plans(&o)? {
            for s in &p.sorties {
                let bytes = kmz(&p, s, &dji)?;
                assert_eq!(bytes, kmz(&p, s, &dji)?, "reproducible archive");
                let m = read_kmz(&bytes)?;
                let wps = waypoints(&p, s);
                assert_eq!(m.waylines.len(), wps.len());
                assert_eq!(m.template.len(), wps.len());
                assert_eq!(m.execute_height_mode, "relativeToStartPoint");
                assert_eq!(m.finish_action, "goHome");
                assert_eq!((m.drone_enum, m.payload_enum), (67, 53));
                assert_abs_diff_eq!(
                    m.auto_flight_speed_mps,
                    p.flight.transit_speed_ft_s * M_PER_FT,
                    epsilon = 1e-9
                );
                for (k, (got, want)) in m.waylines.iter().zip(&wps).enumerate() {
                    let t = &m.template[k];
                    assert_eq!(got.index, k);
                    assert_eq!(t.index, k);
                    for g in [got, t] {
                        assert_abs_diff_eq!(g.pos.lat, want.pos.lat, epsilon = 1e-9);
                        assert_abs_diff_eq!(g.pos.lon, want.pos.lon, epsilon = 1e-9);
                        assert_abs_diff_eq!(g.height_m, 30.0 * M_PER_FT, epsilon = 1e-9);
                        assert_abs_diff_eq!(
                            g.speed_mps,
                            want.speed_after_ft_s * M_PER_FT,
                            epsilon = 1e-9
                        );
                        assert_abs_diff_eq!(
                            g.gimbal_pitch_deg,
                            p.flight.gimbal_pitch_deg,
                            epsilon = 1e-9
                        );
                    }
                    // The example rows run east-west: the heading is +90 (east) or
                    // -90 (west) in DJI's [-180, 180] convention.
                    let leg = &s.legs[k / 2];
                    let east = (!leg.reversed) as u8 as f64 * 180.0 - 90.0;
                    assert_eq!(got.heading_deg, east, "waypoint {k}");
                    assert_eq!(t.heading_deg, east);
                    match want.action {
                        VideoAction::Start => {
                            assert_eq!(got.actions, ["gimbalRotate", "startRecord"]);
                            assert_eq!(got.rotate_pitch_deg, Some(p.flight.gimbal_pitch_deg));
                            // Filming runs at the inspection speed.
                            assert_abs_diff_eq!(
                                got.speed_mps,
                                p.flight.inspect_speed_ft_s * M_PER_FT,
                                epsilon = 1e-9
                            );
                        }
                        VideoAction::Stop => {
                            assert_eq!(got.actions, ["stopRecord"]);
                            assert_eq!(got.rotate_pitch_deg, None);
                        }
                    }
                    assert_eq!(t.actions, got.actions);
                }
            }
        }
        Ok(())
    }

    fn one_of(v: &str, allowed: &[&str], what: &str) {
        assert!(
            allowed.contains(&v),
            "{what} = {v:?} is not one of {allowed:?}"
        );
    }

    fn text<'a>(e: &'a Element, name: &str) -> &'a str {
        e.child_text(WPML_NS, name)
            .unwrap_or_else(|| panic!("<{}> lacks required wpml:{name}", e.name))
    }

    fn number(e: &Element, name: &str) -> f64 {
        let t = text(e, name);
        t.parse()
            .unwrap_or_else(|_| panic!("wpml:{name} = {t:?} is not a number"))
    }

    fn flag(e: &Element, name: &str) -> bool {
        let t = text(e, name);
        one_of(t, &["0", "1"], name);
        t == "1"
    }

    /// The facts of DJI's WPML reference (template.kml, waylines.wpml, common
    /// elements) that a reader relies on: namespaces, required elements, enumerations,
    /// ranges and index rules.
    fn check_wpml_document(text_doc: &str, file: &str, is_template: bool) {
        let root = xml::parse(text_doc, file).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (root.ns.as_deref(), root.name.as_str()),
            (Some(KML_NS), "kml")
        );
        assert!(root.attrs.contains(&("xmlns".into(), KML_NS.into())));
        assert!(root.attrs.contains(&("xmlns:wpml".into(), WPML_NS.into())));
        for e in root.descendants() {
            match e.ns.as_deref() {
                Some(KML_NS) => one_of(
                    &e.name,
                    &[
                        "kml",
                        "Document",
                        "Folder",
                        "Placemark",
                        "Point",
                        "coordinates",
                    ],
                    "KML element",
                ),
                Some(WPML_NS) => {}
                other => panic!("element {} in namespace {other:?}", e.name),
            }
        }
        let docs: Vec<&Element> = root.all(KML_NS, "Document").collect();
        assert_eq!(docs.len(), 1, "one Document");
        let doc = docs[0];
        let cfg = doc
            .child(WPML_NS, "missionConfig")
            .expect("wpml:missionConfig");
        one_of(
            text(cfg, "flyToWaylineMode"),
            &["safely", "pointToPoint"],
            "flyToWaylineMode",
        );
        one_of(
            text(cfg, "finishAction"),
            &["goHome", "noAction", "autoLand", "gotoFirstWaypoint"],
            "finishAction",
        );
        let lost = text(cfg, "exitOnRCLost");
        one_of(lost, &["goContinue", "executeLostAction"], "exitOnRCLost");
        if lost == "executeLostAction" {
            one_of(
                text(cfg, "executeRCLostAction"),
                &["goBack", "landing", "hover"],
                "executeRCLostAction",
            );
        }
        let h = number(cfg, "takeOffSecurityHeight");
        assert!((2.0..=1500.0).contains(&h), "takeOffSecurityHeight {h}");
        let v = number(cfg, "globalTransitionalSpeed");
        assert!(v > 0.0 && v <= 15.0, "globalTransitionalSpeed {v}");
        let drone = cfg.child(WPML_NS, "droneInfo").expect("wpml:droneInfo");
        let de = number(drone, "droneEnumValue");
        if de == 67.0 {
            one_of(
                text(drone, "droneSubEnumValue"),
                &["0", "1"],
                "droneSubEnumValue",
            );
        }
        let payload = cfg.child(WPML_NS, "payloadInfo").expect("wpml:payloadInfo");
        number(payload, "payloadEnumValue");
        one_of(
            text(payload, "payloadPositionIndex"),
            &["0", "1", "2"],
            "payloadPositionIndex",
        );

        let folders: Vec<&Element> = doc.all(KML_NS, "Folder").collect();
        assert_eq!(folders.len(), 1, "one wayline");
        let f = folders[0];
        number(f, "templateId");
        assert!(number(f, "autoFlightSpeed") > 0.0);
        let point_setting = if is_template {
            one_of(
                text(f, "templateType"),
                &["waypoint", "mapping2d", "mapping3d", "mappingStrip"],
                "templateType",
            );
            let sys = f
                .child(WPML_NS, "waylineCoordinateSysParam")
                .expect("coordinate sys");
            one_of(text(sys, "coordinateMode"), &["WGS84"], "coordinateMode");
            one_of(
                text(sys, "heightMode"),
                &[
                    "EGM96",
                    "relativeToStartPoint",
                    "aboveGroundLevel",
                    "realTimeFollowSurface",
                ],
                "heightMode",
            );
            number(f, "globalHeight");
            one_of(
                text(f, "gimbalPitchMode"),
                &["manual", "usePointSetting"],
                "gimbalPitchMode",
            );
            one_of(
                text(f, "globalWaypointTurnMode"),
                TURN_MODES,
                "globalWaypointTurnMode",
            );
            text(f, "gimbalPitchMode") == "usePointSetting"
        } else {
            one_of(
                text(f, "executeHeightMode"),
                &["WGS84", "relativeToStartPoint", "realTimeFollowSurface"],
                "executeHeightMode",
            );
            number(f, "waylineId");
            false
        };
        let mut group_ids = Vec::new();
        for (k, p) in f.all(KML_NS, "Placemark").enumerate() {
            let c = p
                .child(KML_NS, "Point")
                .and_then(|pt| pt.child_text(KML_NS, "coordinates"))
                .expect("Point/coordinates");
            let v: Vec<f64> = c
                .split(',')
                .map(|x| x.trim().parse().expect("number"))
                .collect();
            assert!(
                v.len() >= 2 && (-180.0..=180.0).contains(&v[0]) && (-90.0..=90.0).contains(&v[1])
            );
            assert_eq!(number(p, "index"), k as f64, "indices continuous from 0");
            let heading_needed = if is_template {
                if !flag(p, "useGlobalHeight") {
                    number(p, "ellipsoidHeight");
                    number(p, "height");
                }
                if !flag(p, "useGlobalSpeed") {
                    assert!(number(p, "waypointSpeed") > 0.0);
                }
                if !flag(p, "useGlobalTurnParam") {
                    check_turn(p);
                }
                if point_setting {
                    number(p, "gimbalPitchAngle");
                }
                !flag(p, "useGlobalHeadingParam")
            } else {
                number(p, "executeHeight");
                assert!(number(p, "waypointSpeed") > 0.0);
                check_turn(p);
                let g = p
                    .child(WPML_NS, "waypointGimbalHeadingParam")
                    .expect("gimbal heading");
                assert!((-90.0..=30.0).contains(&number(g, "waypointGimbalPitchAngle")));
                true
            };
            if heading_needed {
                let hp = p
                    .child(WPML_NS, "waypointHeadingParam")
                    .expect("waypointHeadingParam");
                let mode = text(hp, "waypointHeadingMode");
                one_of(
                    mode,
                    &[
                        "followWayline",
                        "manually",
                        "fixed",
                        "smoothTransition",
                        "towardPOI",
                    ],
                    "waypointHeadingMode",
                );
                if mode == "smoothTransition" {
                    let a = text(hp, "waypointHeadingAngle");
                    let a: i32 = a.parse().expect("waypointHeadingAngle is an int");
                    assert!((-180..=180).contains(&a));
                }
                one_of(
                    text(hp, "waypointHeadingPathMode"),
                    &["clockwise", "counterClockwise", "followBadArc"],
                    "waypointHeadingPathMode",
                );
            }
            for g in p.all(WPML_NS, "actionGroup") {
                group_ids.push(number(g, "actionGroupId") as u32);
                let (a, b) = (
                    number(g, "actionGroupStartIndex"),
                    number(g, "actionGroupEndIndex"),
                );
                assert!(a <= b && a >= 0.0);
                one_of(text(g, "actionGroupMode"), &["sequence"], "actionGroupMode");
                let t = g.child(WPML_NS, "actionTrigger").expect("actionTrigger");
                one_of(
                    text(t, "actionTriggerType"),
                    &[
                        "reachPoint",
                        "betweenAdjacentPoints",
                        "multipleTiming",
                        "multipleDistance",
                    ],
                    "actionTriggerType",
                );
                for (i, act) in g.all(WPML_NS, "action").enumerate() {
                    assert_eq!(number(act, "actionId"), i as f64);
                    let func = text(act, "actionActuatorFunc");
                    one_of(
                        func,
                        &[
                            "takePhoto",
                            "startRecord",
                            "stopRecord",
                            "focus",
                            "zoom",
                            "customDirName",
                            "gimbalRotate",
                            "rotateYaw",
                            "hover",
                            "gimbalEvenlyRotate",
                            "accurateShoot",
                            "orientedShoot",
                        ],
                        "actionActuatorFunc",
                    );
                    let prm = act
                        .child(WPML_NS, "actionActuatorFuncParam")
                        .expect("params");
                    one_of(
                        text(prm, "payloadPositionIndex"),
                        &["0", "1", "2"],
                        "payloadPositionIndex",
                    );
                    if func == "gimbalRotate" {
                        one_of(
                            text(prm, "gimbalHeadingYawBase"),
                            &["north"],
                            "gimbalHeadingYawBase",
                        );
                        one_of(
                            text(prm, "gimbalRotateMode"),
                            &["relativeAngle", "absoluteAngle"],
                            "gimbalRotateMode",
                        );
                        for axis in ["Pitch", "Roll", "Yaw"] {
                            flag(prm, &format!("gimbal{axis}RotateEnable"));
                            number(prm, &format!("gimbal{axis}RotateAngle"));
                        }
                        flag(prm, "gimbalRotateTimeEnable");
                        number(prm, "gimbalRotateTime");
                    }
                    if func == "startRecord" {
                        assert!(!text(prm, "fileSuffix").is_empty());
                    }
                }
            }
        }
        let n = group_ids.len();
        group_ids.sort_unstable();
        group_ids.dedup();
        assert_eq!(group_ids.len(), n, "action group ids unique in the file");
    }

    const TURN_MODES: &[&str] = &[
        "coordinateTurn",
        "toPointAndStopWithDiscontinuityCurvature",
        "toPointAndStopWithContinuityCurvature",
        "toPointAndPassWithContinuityCurvature",
    ];

    fn check_turn(p: &Element) {
        let t = p
            .child(WPML_NS, "waypointTurnParam")
            .expect("waypointTurnParam");
        let mode = text(t, "waypointTurnMode");
        one_of(mode, TURN_MODES, "waypointTurnMode");
        let d = number(t, "waypointTurnDampingDist");
        assert!(d >= 0.0);
        if mode.contains("ContinuityCurvature") && !mode.contains("Discontinuity") {
            flag(p, "useStraightLine");
        }
    }

    #[test]
    fn kmz_follows_the_wpml_schema() -> Result<(), Error> {
        let o = orchard()?;
        for dji in [
            DjiConfig::default(),
            DjiConfig {
                drone_enum: 60,
                drone_sub_enum: 0,
                payload_enum: 43,
                payload_position: 1,
            },
        ] {
            for p in plans(&o)? {
                for s in &p.sorties {
                    let bytes = kmz(&p, s, &dji)?;
                    let mut z = ZipArchive::new(Cursor::new(&bytes[..]))
                        .map_err(|e| Error::Zip(e.to_string()))?;
                    let mut names: Vec<String> = z
                        .file_names()
                        .map(|n| n.map(|n| n.into_owned()))
                        .collect::<Result<_, _>>()
                        .map_err(|e| Error::Zip(e.to_string()))?;
                    names.sort();
                    assert_eq!(names, [TEMPLATE_PATH, WAYLINES_PATH]);
                    for (path, is_template) in [(TEMPLATE_PATH, true), (WAYLINES_PATH, false)] {
                        let mut f = z.by_name(path).map_err(|e| Error::Zip(e.to_string()))?;
                        assert_eq!(f.compression(), CompressionMethod::Deflated);
                        let mut text_doc = String::new();
                        f.read_to_string(&mut text_doc)?;
                        check_wpml_document(&text_doc, path, is_template);
                    }
                }
            }
        }
        Ok(())
    }

    #[test]
    fn dji_heading_convention() {
        assert_eq!(dji_heading(0.0), 0);
        assert_eq!(dji_heading(90.0), 90);
        assert_eq!(dji_heading(180.0), 180);
        assert_eq!(dji_heading(270.0), -90);
        assert_eq!(dji_heading(359.6), 0);
        assert_eq!(dji_heading(-45.0), -45);
    }

    #[test]
    fn broken_kmz_is_refused() -> Result<(), Error> {
        assert!(read_kmz(b"not a zip").is_err());
        let o = orchard()?;
        let p = plan_coverage(&o, 0.0)?;
        let good = waylines_wpml(&p, &p.sorties[0], &DjiConfig::default())?;
        let bad = good.replacen("<wpml:waypointSpeed>", "<wpml:waypointSped>", 1);
        let mut z = ZipWriter::new(Cursor::new(Vec::new()));
        for (path, text_doc) in [
            (
                TEMPLATE_PATH,
                template_kml(&p, &p.sorties[0], &DjiConfig::default())?,
            ),
            (WAYLINES_PATH, bad),
        ] {
            z.start_file(path, SimpleFileOptions::default())
                .map_err(|e| Error::Zip(e.to_string()))?;
            z.write_all(text_doc.as_bytes())?;
        }
        let bytes = z
            .finish()
            .map_err(|e| Error::Zip(e.to_string()))?
            .into_inner();
        assert!(read_kmz(&bytes).is_err());
        Ok(())
    }
}
