//! Flight model and the two planners: full-block coverage and targeted sections.
//!
//! # Time model
//! A sortie takes off at home and climbs to `altitude_ft`, then for every leg (a
//! row, or a run of adjacent flagged sections) transits to the leg's entry at the
//! transit speed, spends `turn_time_s` turning and settling the gimbal, and films
//! the leg at the inspection speed; after the last leg it flies home and descends.
//! The autopilot holds the commanded ground speed, so wind costs battery, not
//! time: the endurance is scaled by `1 - wind_endurance_loss (w / max_wind)^2`
//! (drag power grows with the square of the airspeed). Above
//! `stable_video_wind_mps` the inspection speed is reduced and a warning issued;
//! above `max_wind_mps` planning is refused. Every sortie satisfies
//! `flight_time_s + reserve <= battery_s`.
//!
//! # Optimisation
//! * Coverage: exact dynamic programming over contiguous runs of rows. Among all
//!   plans whose sorties each fly a contiguous run of rows (in either order), with
//!   every row's direction free, it finds the fewest sorties and, among those, the
//!   least total flight time. Row directions inside a sortie are chosen by a
//!   two-state Viterbi pass, which gives the alternating (boustrophedon) pattern on
//!   parallel rows.
//! * Targeted: the flagged sections (adjacent ones in a row merged into one leg)
//!   are ordered as one tour from home: exact Held-Karp over (visited set, last leg,
//!   direction) up to [`EXACT_MAX_LEGS`] legs, nearest neighbour + 2-opt + or-opt
//!   above. The tour is then split optimally into battery-feasible sorties
//!   (route-first, cluster-second; the split is exact for the tour's order).

use crate::Error;
use crate::config::{LatLon, OrchardConfig};
use crate::geo::RowLine;
use crate::model::{LocalFrame, M_PER_FT, Orchard, Row, Xy, section_id};

/// Largest number of legs ordered exactly (Held-Karp); above it the heuristic runs.
pub const EXACT_MAX_LEGS: usize = 15;
/// Litchi accepts at most 99 waypoints per mission; a leg uses two.
pub const MAX_LEGS_PER_SORTIE: usize = 49;
/// Feet per second in one metre per second.
const FT_S_PER_M_S: f64 = 1.0 / M_PER_FT;

/// The flight model after applying the wind.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightModel {
    /// Altitude above takeoff (ft).
    pub altitude_ft: f64,
    /// Inspection ground speed after any wind slow-down (ft/s).
    pub inspect_speed_ft_s: f64,
    /// Transit ground speed (ft/s).
    pub transit_speed_ft_s: f64,
    /// Time to climb to altitude (s).
    pub climb_s: f64,
    /// Time to descend from altitude (s).
    pub descent_s: f64,
    /// Turn and settle time at the start of every leg (s).
    pub turn_time_s: f64,
    /// Endurance with payload in this wind (s).
    pub battery_s: f64,
    /// Reserve kept in every sortie (s).
    pub reserve_s: f64,
    /// Wind the plan is made for (m/s).
    pub wind_mps: f64,
    /// Lateral offset of the flight line, right of travel (ft).
    pub offset_ft: f64,
    /// Camera pitch (deg, negative = down).
    pub gimbal_pitch_deg: f64,
    /// Camera yaw relative to the direction of travel (deg, positive = right).
    pub camera_yaw_offset_deg: f64,
}

impl FlightModel {
    /// Applies `wind_mps` to the configured flight model; returns the model and warnings.
    ///
    /// # Errors
    /// [`Error::WindTooStrong`] above `max_wind_mps`; [`Error::InvalidConfig`] for a
    /// negative or non-finite wind.
    pub fn new(cfg: &OrchardConfig, wind_mps: f64) -> Result<(Self, Vec<String>), Error> {
        let f = &cfg.flight;
        if !(wind_mps.is_finite() && wind_mps >= 0.0) {
            return Err(Error::InvalidConfig {
                field: "wind_mps".into(),
                reason: format!("{wind_mps} must be a speed >= 0"),
            });
        }
        if wind_mps > f.max_wind_mps {
            return Err(Error::WindTooStrong {
                wind_mps,
                max_mps: f.max_wind_mps,
            });
        }
        let mut warnings = Vec::new();
        let mut inspect = f.inspect_speed_ft_s;
        if wind_mps > f.stable_video_wind_mps {
            inspect *= f.stable_video_wind_mps / wind_mps;
            warnings.push(format!(
                "wind {wind_mps} m/s is above the stable-video limit of {} m/s: inspection speed reduced to {inspect:.2} ft/s; expect shaky video",
                f.stable_video_wind_mps
            ));
        }
        let w = wind_mps / f.max_wind_mps;
        let battery_s = f.battery_min * 60.0 * (1.0 - f.wind_endurance_loss * w * w);
        let drop = f.altitude_ft - f.canopy_ft;
        let gimbal_pitch_deg = -(drop.atan2(f.offset_ft.abs())).to_degrees();
        let camera_yaw_offset_deg = if f.offset_ft > 0.0 {
            -90.0
        } else if f.offset_ft < 0.0 {
            90.0
        } else {
            0.0
        };
        Ok((
            Self {
                altitude_ft: f.altitude_ft,
                inspect_speed_ft_s: inspect,
                transit_speed_ft_s: f.transit_speed_ft_s,
                climb_s: f.altitude_ft / f.climb_speed_ft_s,
                descent_s: f.altitude_ft / f.descent_speed_ft_s,
                turn_time_s: f.turn_time_s,
                battery_s,
                reserve_s: f.reserve_min * 60.0,
                wind_mps,
                offset_ft: f.offset_ft,
                gimbal_pitch_deg,
                camera_yaw_offset_deg,
            },
            warnings,
        ))
    }

    /// Flight time available per sortie: endurance minus reserve (s).
    pub fn usable_s(&self) -> f64 {
        self.battery_s - self.reserve_s
    }

    /// Transit speed in m/s (for mission files).
    pub fn transit_speed_mps(&self) -> f64 {
        self.transit_speed_ft_s / FT_S_PER_M_S
    }

    /// Inspection speed in m/s (for mission files).
    pub fn inspect_speed_mps(&self) -> f64 {
        self.inspect_speed_ft_s / FT_S_PER_M_S
    }

    /// Entry and exit (local plane) of the flight line over row positions
    /// `from_ft -> to_ft` of `line` (reversed: `to_ft -> from_ft`), shifted
    /// `offset_ft` to the right of travel along the geodesic perpendicular to the row
    /// ([`RowLine::point_at`]).
    pub fn ends(
        &self,
        frame: &LocalFrame,
        line: &RowLine,
        from_ft: f64,
        to_ft: f64,
        reversed: bool,
    ) -> (Xy, Xy) {
        // Right of travel is right of the row going forward, left of it in reverse.
        let (p, q, off) = if reversed {
            (to_ft, from_ft, -self.offset_ft)
        } else {
            (from_ft, to_ft, self.offset_ft)
        };
        (
            frame.to_xy(line.point_at(p, off)),
            frame.to_xy(line.point_at(q, off)),
        )
    }

    /// Time and horizontal distance of a sortie flying `legs` (entry, exit) in order.
    pub fn sortie_cost(&self, legs: &[(Xy, Xy)]) -> (f64, f64) {
        let home = Xy::default();
        let mut t = self.climb_s + self.descent_s;
        let mut d = 0.0;
        let mut at = home;
        for &(e, x) in legs {
            let tr = at.dist(e);
            let film = e.dist(x);
            t += tr / self.transit_speed_ft_s + self.turn_time_s + film / self.inspect_speed_ft_s;
            d += tr + film;
            at = x;
        }
        let back = at.dist(home);
        t += back / self.transit_speed_ft_s;
        d += back;
        (t, d)
    }
}

/// Full coverage or targeted sections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanMode {
    /// Every row of every block.
    Coverage,
    /// Only the sections flagged by the in-line alarms.
    Targeted,
}

/// How the order was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Exact DP over contiguous runs of rows.
    RowDp,
    /// Exact Held-Karp tour, optimally split.
    HeldKarp,
    /// Nearest neighbour + 2-opt + or-opt tour, optimally split.
    Heuristic,
    /// Nothing to fly.
    Empty,
}

/// A section reference: row id and 1-based section number.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SectionRef {
    /// Row id.
    pub row: String,
    /// Section number (1-based).
    pub section: u32,
}

/// One filmed leg of a sortie, oriented as flown.
#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    /// Row id.
    pub row: String,
    /// Sections filmed, in increasing number.
    pub sections: Vec<u32>,
    /// Where filming starts (ft, local frame).
    pub entry: Xy,
    /// Where filming stops.
    pub exit: Xy,
    /// True when flown towards the row's start end.
    pub reversed: bool,
}

/// One battery's flight.
#[derive(Debug, Clone, PartialEq)]
pub struct Sortie {
    /// 1-based index.
    pub index: usize,
    /// Legs in flight order.
    pub legs: Vec<Leg>,
    /// Horizontal distance flown (ft).
    pub distance_ft: f64,
    /// Flight time, takeoff to landing (s).
    pub flight_time_s: f64,
    /// `battery_s - reserve_s - flight_time_s` (s), never negative.
    pub battery_margin_s: f64,
}

impl Sortie {
    /// Row ids visited, in flight order, without repeats.
    pub fn rows(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for l in &self.legs {
            if !out.contains(&l.row) {
                out.push(l.row.clone());
            }
        }
        out
    }
    /// Section ids filmed, in flight order.
    pub fn section_ids(&self) -> Vec<String> {
        self.legs
            .iter()
            .flat_map(|l| {
                let mut s = l.sections.clone();
                if l.reversed {
                    s.reverse();
                }
                s.into_iter().map(|k| section_id(&l.row, k))
            })
            .collect()
    }
}

/// Camera footprint and frame timing at the inspection speed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Coverage {
    /// Footprint across the direction of travel (ft) at the aimed canopy height.
    pub footprint_across_ft: f64,
    /// Footprint along the direction of travel (ft).
    pub footprint_along_ft: f64,
    /// Longest frame interval that keeps the configured overlap (s).
    pub max_frame_interval_s: f64,
    /// Overlap of consecutive video frames at the camera's frame rate (0..1).
    pub video_frame_overlap: f64,
}

/// A complete plan.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Coverage or targeted.
    pub mode: PlanMode,
    /// How the order was found.
    pub method: Method,
    /// Sorties in flight order.
    pub sorties: Vec<Sortie>,
    /// The flight model used.
    pub flight: FlightModel,
    /// Home (takeoff/landing).
    pub home: LatLon,
    /// The local frame (home at the origin).
    pub frame: LocalFrame,
    /// Camera footprint and frame timing.
    pub coverage: Coverage,
    /// Warnings for the pilot (e.g. wind above the stable-video limit).
    pub warnings: Vec<String>,
}

fn coverage(cfg: &OrchardConfig, fm: &FlightModel) -> Coverage {
    let drop = cfg.flight.altitude_ft - cfg.flight.canopy_ft;
    let slant = drop.hypot(cfg.flight.offset_ft);
    let h = 2.0 * slant * (cfg.camera.hfov_deg.to_radians() / 2.0).tan();
    let v = 2.0 * slant * (cfg.camera.vfov_deg.to_radians() / 2.0).tan();
    // Over the row the image's width lies across the track; looking sideways it lies along it.
    let (across, along) = if fm.camera_yaw_offset_deg == 0.0 {
        (h, v)
    } else {
        (v, h)
    };
    Coverage {
        footprint_across_ft: across,
        footprint_along_ft: along,
        max_frame_interval_s: along * (1.0 - cfg.camera.overlap) / fm.inspect_speed_ft_s,
        video_frame_overlap: (1.0 - fm.inspect_speed_ft_s / (cfg.camera.fps * along)).max(0.0),
    }
}

/// An unoriented leg for the optimisers.
#[derive(Debug, Clone)]
struct Seg {
    row: String,
    sections: Vec<u32>,
    /// The leg's ends on the row (start-end side first).
    a: Xy,
    b: Xy,
    /// Flight-line entry and exit flown forward (`[0]`) and reversed (`[1]`).
    ends: [(Xy, Xy); 2],
}

impl Seg {
    /// Row positions `from_ft..to_ft` of `row` as a leg of the flight model `fm`.
    fn new(
        fm: &FlightModel,
        frame: &LocalFrame,
        row: &Row,
        sections: Vec<u32>,
        from_ft: f64,
        to_ft: f64,
    ) -> Self {
        let on_row = |s: f64| frame.to_xy(row.line.point_at(s, 0.0));
        Self {
            row: row.id.clone(),
            sections,
            a: on_row(from_ft),
            b: on_row(to_ft),
            ends: [
                fm.ends(frame, &row.line, from_ft, to_ft, false),
                fm.ends(frame, &row.line, from_ft, to_ft, true),
            ],
        }
    }
}

/// Viterbi over leg directions for a fixed leg order; incremental.
#[derive(Clone, Copy)]
struct Chain {
    cost: [f64; 2],
    exit: [Xy; 2],
    n: usize,
}

impl Chain {
    fn new() -> Self {
        Self {
            cost: [0.0, 0.0],
            exit: [Xy::default(); 2],
            n: 0,
        }
    }
    /// Adds `s`; returns the back-pointers (best previous direction per new direction).
    fn push(&mut self, fm: &FlightModel, s: &Seg) -> [usize; 2] {
        let mut cost = [0.0; 2];
        let mut exit = [Xy::default(); 2];
        let mut back = [0; 2];
        for (o, rev) in [false, true].into_iter().enumerate() {
            let (e, x) = s.ends[usize::from(rev)];
            let fixed = fm.turn_time_s + e.dist(x) / fm.inspect_speed_ft_s;
            let (bp, bc) = if self.n == 0 {
                (0, Xy::default().dist(e) / fm.transit_speed_ft_s)
            } else {
                let c0 = self.cost[0] + self.exit[0].dist(e) / fm.transit_speed_ft_s;
                let c1 = self.cost[1] + self.exit[1].dist(e) / fm.transit_speed_ft_s;
                if c1 < c0 { (1, c1) } else { (0, c0) }
            };
            cost[o] = bc + fixed;
            exit[o] = x;
            back[o] = bp;
        }
        self.cost = cost;
        self.exit = exit;
        self.n += 1;
        back
    }
    /// Time of the sortie if it ended now (return home, climb, descent).
    fn total(&self, fm: &FlightModel) -> f64 {
        let home = Xy::default();
        let t = |o: usize| self.cost[o] + self.exit[o].dist(home) / fm.transit_speed_ft_s;
        t(0).min(t(1)) + fm.climb_s + fm.descent_s
    }
    /// Lower bound of any extension's time (no return leg).
    fn partial(&self, fm: &FlightModel) -> f64 {
        self.cost[0].min(self.cost[1]) + fm.climb_s + fm.descent_s
    }
}

/// Best directions for `segs` flown in this order; returns oriented legs.
fn orient(fm: &FlightModel, segs: &[&Seg]) -> Vec<Leg> {
    let mut chain = Chain::new();
    let backs: Vec<[usize; 2]> = segs.iter().map(|s| chain.push(fm, s)).collect();
    let home = Xy::default();
    let t = |o: usize| chain.cost[o] + chain.exit[o].dist(home) / fm.transit_speed_ft_s;
    let mut o = if t(1) < t(0) { 1 } else { 0 };
    let mut dirs = vec![0; segs.len()];
    for i in (0..segs.len()).rev() {
        dirs[i] = o;
        o = backs[i][o];
    }
    segs.iter()
        .zip(dirs)
        .map(|(s, o)| {
            let (entry, exit) = s.ends[o];
            Leg {
                row: s.row.clone(),
                sections: s.sections.clone(),
                entry,
                exit,
                reversed: o == 1,
            }
        })
        .collect()
}

fn make_sortie(fm: &FlightModel, index: usize, legs: Vec<Leg>) -> Sortie {
    let ends: Vec<(Xy, Xy)> = legs.iter().map(|l| (l.entry, l.exit)).collect();
    let (t, d) = fm.sortie_cost(&ends);
    Sortie {
        index,
        legs,
        distance_ft: d,
        flight_time_s: t,
        battery_margin_s: fm.usable_s() - t,
    }
}

fn leg_too_long(fm: &FlightModel, s: &Seg) -> Error {
    let mut c = Chain::new();
    c.push(fm, s);
    let name = if s.sections.len() == 1 {
        format!("section {}", section_id(&s.row, s.sections[0]))
    } else {
        format!("row {}", s.row)
    };
    Error::LegTooLong {
        leg: name,
        needed_s: c.total(fm),
        budget_s: fm.usable_s(),
    }
}

/// Splits `segs` (in this order) into contiguous battery-feasible sorties with the
/// fewest sorties, then the least total time. `allow_reverse` also lets a sortie fly
/// its run backwards (coverage: rows i..j from either end of the run).
fn split(fm: &FlightModel, segs: &[Seg], allow_reverse: bool) -> Result<Vec<Vec<Leg>>, Error> {
    let n = segs.len();
    let budget = fm.usable_s();
    // asc[i][m] = time of rows i..=i+m flown in increasing order.
    let mut asc: Vec<Vec<f64>> = Vec::with_capacity(n);
    for i in 0..n {
        let mut c = Chain::new();
        let mut v = Vec::new();
        for s in segs.iter().skip(i).take(MAX_LEGS_PER_SORTIE) {
            c.push(fm, s);
            if c.partial(fm) > budget {
                break;
            }
            v.push(c.total(fm));
        }
        asc.push(v);
    }
    // desc[j][m] = time of rows j-m..=j flown in decreasing order.
    let mut desc: Vec<Vec<f64>> = vec![Vec::new(); n];
    if allow_reverse {
        for (j, d) in desc.iter_mut().enumerate() {
            let mut c = Chain::new();
            for s in segs[..=j].iter().rev().take(MAX_LEGS_PER_SORTIE) {
                c.push(fm, s);
                if c.partial(fm) > budget {
                    break;
                }
                d.push(c.total(fm));
            }
        }
    }
    // best[j] = (sorties, time, start i, reversed) for the first j segments.
    let mut best: Vec<Option<(usize, f64, usize, bool)>> = vec![None; n + 1];
    best[0] = Some((0, 0.0, 0, false));
    for j in 1..=n {
        for i in (0..j).rev() {
            let m = j - 1 - i;
            if m >= MAX_LEGS_PER_SORTIE {
                break;
            }
            let Some((ps, pt, _, _)) = best[i] else {
                continue;
            };
            let a = asc[i].get(m).copied().filter(|&t| t <= budget);
            let d = desc[j - 1].get(m).copied().filter(|&t| t <= budget);
            let (t, rev) = match (a, d) {
                (Some(a), Some(d)) if d < a => (d, true),
                (Some(a), _) => (a, false),
                (None, Some(d)) => (d, true),
                (None, None) => continue,
            };
            let cand = (ps + 1, pt + t, i, rev);
            if best[j].is_none_or(|b| (cand.0, cand.1) < (b.0, b.1)) {
                best[j] = Some(cand);
            }
        }
        if best[j].is_none() {
            // Segment j-1 alone does not fit.
            return Err(leg_too_long(fm, &segs[j - 1]));
        }
    }
    let mut runs = Vec::new();
    let mut j = n;
    while j > 0 {
        let Some((_, _, i, rev)) = best[j] else {
            return Err(leg_too_long(fm, &segs[j - 1]));
        };
        let mut run: Vec<&Seg> = segs[i..j].iter().collect();
        if rev {
            run.reverse();
        }
        runs.push(orient(fm, &run));
        j = i;
    }
    runs.reverse();
    Ok(runs)
}

fn finish(
    orchard: &Orchard,
    fm: FlightModel,
    warnings: Vec<String>,
    mode: PlanMode,
    method: Method,
    runs: Vec<Vec<Leg>>,
) -> Plan {
    let sorties = runs
        .into_iter()
        .enumerate()
        .map(|(i, legs)| make_sortie(&fm, i + 1, legs))
        .collect();
    Plan {
        mode,
        method,
        sorties,
        coverage: coverage(&orchard.config, &fm),
        flight: fm,
        home: orchard.config.home,
        frame: orchard.frame,
        warnings,
    }
}

/// Plans full coverage of every row, split into battery-feasible sorties.
///
/// # Errors
/// [`Error::WindTooStrong`]; [`Error::LegTooLong`] when one row does not fit in a battery.
pub fn plan_coverage(orchard: &Orchard, wind_mps: f64) -> Result<Plan, Error> {
    let (fm, warnings) = FlightModel::new(&orchard.config, wind_mps)?;
    let segs: Vec<Seg> = orchard
        .rows
        .iter()
        .map(|r| {
            let sections = (1..=r.sections).collect();
            Seg::new(&fm, &orchard.frame, r, sections, 0.0, r.length_ft())
        })
        .collect();
    let runs = split(&fm, &segs, true)?;
    Ok(finish(
        orchard,
        fm,
        warnings,
        PlanMode::Coverage,
        Method::RowDp,
        runs,
    ))
}

/// Plans a visit of exactly the `flagged` sections (duplicates ignored).
///
/// # Errors
/// [`Error::UnknownSection`] for a section the orchard lacks, plus those of [`plan_coverage`].
pub fn plan_targeted(
    orchard: &Orchard,
    flagged: &[SectionRef],
    wind_mps: f64,
) -> Result<Plan, Error> {
    let (fm, warnings) = FlightModel::new(&orchard.config, wind_mps)?;
    let segs = merge_sections(orchard, &fm, flagged)?;
    if segs.is_empty() {
        return Ok(finish(
            orchard,
            fm,
            warnings,
            PlanMode::Targeted,
            Method::Empty,
            Vec::new(),
        ));
    }
    let (order, method) = if segs.len() <= EXACT_MAX_LEGS {
        (held_karp(&segs).0, Method::HeldKarp)
    } else {
        (heuristic_tour(&segs).0, Method::Heuristic)
    };
    let ordered: Vec<Seg> = order.iter().map(|&(i, _)| segs[i].clone()).collect();
    let runs = split(&fm, &ordered, false)?;
    Ok(finish(
        orchard,
        fm,
        warnings,
        PlanMode::Targeted,
        method,
        runs,
    ))
}

/// Flagged sections grouped per row, adjacent ones merged into one leg.
fn merge_sections(
    orchard: &Orchard,
    fm: &FlightModel,
    flagged: &[SectionRef],
) -> Result<Vec<Seg>, Error> {
    let mut sorted: Vec<(usize, u32)> = Vec::with_capacity(flagged.len());
    for f in flagged {
        let ri = orchard.row_index(&f.row);
        match ri {
            Some(ri) if f.section >= 1 && f.section <= orchard.rows[ri].sections => {
                sorted.push((ri, f.section));
            }
            _ => {
                return Err(Error::UnknownSection {
                    row: f.row.clone(),
                    section: f.section.to_string(),
                });
            }
        }
    }
    sorted.sort_unstable();
    sorted.dedup();
    // Runs of adjacent sections: (row index, sections, from_ft, to_ft).
    let mut runs: Vec<(usize, Vec<u32>, f64, f64)> = Vec::new();
    for (ri, k) in sorted {
        let Some((a, b)) = orchard.rows[ri].section_range_ft(k) else {
            continue;
        };
        if let Some(last) = runs.last_mut()
            && last.0 == ri
            && last.1.last() == Some(&(k - 1))
        {
            last.1.push(k);
            last.3 = b;
            continue;
        }
        runs.push((ri, vec![k], a, b));
    }
    Ok(runs
        .into_iter()
        .map(|(ri, sections, a, b)| Seg::new(fm, &orchard.frame, &orchard.rows[ri], sections, a, b))
        .collect())
}

/// Exact minimum-transit tour from home through every segment (either direction)
/// and back. Returns (order with directions, transit distance in ft).
fn held_karp(segs: &[Seg]) -> (Vec<(usize, bool)>, f64) {
    let n = segs.len();
    let ends: Vec<[(Xy, Xy); 2]> = segs.iter().map(|s| s.ends).collect();
    let home = Xy::default();
    let states = 2 * n;
    let full = 1usize << n;
    let mut dp = vec![f64::INFINITY; full * states];
    let mut parent = vec![u16::MAX; full * states];
    for (i, e) in ends.iter().enumerate() {
        for o in 0..2 {
            dp[(1 << i) * states + 2 * i + o] = home.dist(e[o].0);
        }
    }
    for mask in 1..full {
        for last in 0..states {
            let li = last / 2;
            if mask & (1 << li) == 0 {
                continue;
            }
            let cur = dp[mask * states + last];
            if !cur.is_finite() {
                continue;
            }
            let from = ends[li][last % 2].1;
            let mut rest = !mask & (full - 1);
            while rest != 0 {
                let j = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                let nm = mask | (1 << j);
                for (o, end) in ends[j].iter().enumerate() {
                    let c = cur + from.dist(end.0);
                    let idx = nm * states + 2 * j + o;
                    if c < dp[idx] {
                        dp[idx] = c;
                        parent[idx] = last as u16;
                    }
                }
            }
        }
    }
    let fm_ = full - 1;
    let (mut last, mut best) = (0, f64::INFINITY);
    for s in 0..states {
        let c = dp[fm_ * states + s] + ends[s / 2][s % 2].1.dist(home);
        if c < best {
            best = c;
            last = s;
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut mask = fm_;
    loop {
        order.push((last / 2, last % 2 == 1));
        let p = parent[mask * states + last];
        mask &= !(1 << (last / 2));
        if p == u16::MAX || mask == 0 {
            break;
        }
        last = p as usize;
    }
    order.reverse();
    (order, best)
}

/// Transit distance of a tour (home -> legs -> home), offset ignored.
fn tour_len(segs: &[Seg], t: &[(usize, bool)]) -> f64 {
    let ent = |&(i, r): &(usize, bool)| if r { segs[i].b } else { segs[i].a };
    let ext = |&(i, r): &(usize, bool)| if r { segs[i].a } else { segs[i].b };
    let home = Xy::default();
    let mut at = home;
    let mut d = 0.0;
    for s in t {
        d += at.dist(ent(s));
        at = ext(s);
    }
    d + at.dist(home)
}

/// Nearest neighbour, then 2-opt (with direction flips) and or-opt moves until no
/// move improves. Distances ignore the flight-line offset (a few feet), which the
/// split then accounts for exactly. Returns (tour, transit distance in ft).
fn heuristic_tour(segs: &[Seg]) -> (Vec<(usize, bool)>, f64) {
    let n = segs.len();
    let home = Xy::default();
    // Nodes: index 0 and n+1 are home; entry/exit of node k given its direction.
    let mut t: Vec<(usize, bool)> = Vec::with_capacity(n);
    let mut used = vec![false; n];
    let mut at = home;
    for _ in 0..n {
        let mut best = (f64::INFINITY, 0, false);
        for (i, s) in segs.iter().enumerate() {
            if used[i] {
                continue;
            }
            for (r, p) in [(false, s.a), (true, s.b)] {
                let d = at.dist(p);
                if d < best.0 {
                    best = (d, i, r);
                }
            }
        }
        used[best.1] = true;
        t.push((best.1, best.2));
        at = if best.2 {
            segs[best.1].a
        } else {
            segs[best.1].b
        };
    }
    let ent = |s: (usize, bool)| if s.1 { segs[s.0].b } else { segs[s.0].a };
    let ext = |s: (usize, bool)| if s.1 { segs[s.0].a } else { segs[s.0].b };
    // exit point of position p in the tour, p = -1 is home.
    let mut improved = true;
    let mut guard = 0;
    while improved && guard < 1000 {
        improved = false;
        guard += 1;
        // 2-opt: reverse t[i..=j]; reversed legs flip direction.
        for i in 0..n {
            let prev = if i == 0 { home } else { ext(t[i - 1]) };
            for j in i..n {
                let next = if j + 1 == n { home } else { ent(t[j + 1]) };
                let old = prev.dist(ent(t[i])) + ext(t[j]).dist(next);
                let new = prev.dist(ext(t[j])) + ent(t[i]).dist(next);
                if new + 1e-9 < old {
                    t[i..=j].reverse();
                    for s in &mut t[i..=j] {
                        s.1 = !s.1;
                    }
                    improved = true;
                    break;
                }
            }
        }
        // Or-opt: move one leg to another position (either direction).
        for i in 0..n {
            let prev = if i == 0 { home } else { ext(t[i - 1]) };
            let next = if i + 1 == n { home } else { ent(t[i + 1]) };
            let s = t[i];
            let gain = prev.dist(ent(s)) + ext(s).dist(next) - prev.dist(next);
            let mut rest = t.clone();
            rest.remove(i);
            let mut best = (gain - 1e-9, usize::MAX, false);
            for k in 0..=rest.len() {
                let p = if k == 0 { home } else { ext(rest[k - 1]) };
                let q = if k == rest.len() { home } else { ent(rest[k]) };
                for r in [false, true] {
                    let c = (s.0, r);
                    let add = p.dist(ent(c)) + ext(c).dist(q) - p.dist(q);
                    if add < best.0 {
                        best = (add, k, r);
                    }
                }
            }
            if best.1 != usize::MAX {
                rest.insert(best.1, (s.0, best.2));
                t = rest;
                improved = true;
            }
        }
    }
    let d = tour_len(segs, &t);
    (t, d)
}

/// Optimality gap of the heuristic tour against the exact one on the same legs:
/// `(heuristic - exact) / exact` of the transit distance (offset ignored). For
/// measuring only; `segs` must have at most [`EXACT_MAX_LEGS`] legs.
///
/// # Errors
/// As [`plan_targeted`].
pub fn heuristic_gap(orchard: &Orchard, flagged: &[SectionRef]) -> Result<f64, Error> {
    let (mut fm, _) = FlightModel::new(&orchard.config, 0.0)?;
    fm.offset_ft = 0.0;
    let segs = merge_sections(orchard, &fm, flagged)?;
    if segs.is_empty() || segs.len() > EXACT_MAX_LEGS {
        return Err(Error::InvalidConfig {
            field: "flagged".into(),
            reason: format!("need 1..={EXACT_MAX_LEGS} legs, got {}", segs.len()),
        });
    }
    let (_, exact) = held_karp(&segs);
    let (_, heur) = heuristic_tour(&segs);
    Ok((heur - exact) / exact.max(f64::MIN_POSITIVE))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::OrchardConfig;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::path::Path;

    fn orchard(rows: usize, battery_min: f64) -> Result<Orchard, Error> {
        let text = include_str!("../data/ORCHARD.toml")
            .replace("rows = 8", &format!("rows = {rows}"))
            .replace(
                "battery_min = 20.0",
                &format!("battery_min = {battery_min}"),
            );
        Orchard::new(OrchardConfig::from_toml(&text, "t")?, Path::new("."))
    }

    /// Independent recomputation of a sortie's time from its legs.
    fn check_sortie(fm: &FlightModel, s: &Sortie) {
        let mut t = fm.climb_s + fm.descent_s;
        let mut at = Xy::default();
        for l in &s.legs {
            t += at.dist(l.entry) / fm.transit_speed_ft_s
                + fm.turn_time_s
                + l.entry.dist(l.exit) / fm.inspect_speed_ft_s;
            at = l.exit;
        }
        t += at.dist(Xy::default()) / fm.transit_speed_ft_s;
        approx::assert_relative_eq!(t, s.flight_time_s, max_relative = 1e-9);
        assert!(
            t + fm.reserve_s <= fm.battery_s + 1e-9,
            "sortie {} over battery",
            s.index
        );
        assert!(s.battery_margin_s >= -1e-9);
    }

    #[test]
    fn coverage_visits_every_row_once_within_battery() -> Result<(), Error> {
        let o = orchard(8, 20.0)?;
        let p = plan_coverage(&o, 0.0)?;
        let mut rows: Vec<String> = p.sorties.iter().flat_map(|s| s.rows()).collect();
        rows.sort();
        let mut want: Vec<String> = o.rows.iter().map(|r| r.id.clone()).collect();
        want.sort();
        assert_eq!(rows, want);
        for s in &p.sorties {
            check_sortie(&p.flight, s);
        }
        // ~320 ft rows at 1.5 ft/s = 214 s each + turns: the study's "up to 4 rows per battery".
        let per = p.sorties.iter().map(|s| s.legs.len()).max().unwrap_or(0);
        assert!((3..=4).contains(&per), "{per} rows per sortie");
        // The row count forces at least ceil(8 / per) sorties; DP reaches it.
        assert_eq!(p.sorties.len(), 8usize.div_ceil(per));
        Ok(())
    }

    #[test]
    fn coverage_alternates_row_directions() -> Result<(), Error> {
        let o = orchard(8, 20.0)?;
        let p = plan_coverage(&o, 0.0)?;
        for s in &p.sorties {
            for w in s.legs.windows(2) {
                assert_ne!(w[0].reversed, w[1].reversed, "sortie {}", s.index);
            }
        }
        Ok(())
    }

    /// Brute force over all partitions of a short orchard into contiguous runs,
    /// each flown in both orders with every direction assignment.
    #[test]
    fn coverage_dp_matches_brute_force() -> Result<(), Error> {
        for (rows, battery) in [(6usize, 14.0), (7, 20.0), (5, 9.0)] {
            let o = orchard(rows, battery)?;
            let p = plan_coverage(&o, 2.0)?;
            let (fm, _) = FlightModel::new(&o.config, 2.0)?;
            let n = o.rows.len();
            let mut best = (usize::MAX, f64::INFINITY);
            for cuts in 0u32..(1 << (n - 1)) {
                let mut runs = vec![vec![0usize]];
                for i in 1..n {
                    if cuts & (1 << (i - 1)) != 0 {
                        runs.push(Vec::new());
                    }
                    if let Some(r) = runs.last_mut() {
                        r.push(i);
                    }
                }
                let mut total = 0.0;
                let mut ok = true;
                for run in &runs {
                    let mut bt = f64::INFINITY;
                    for order in [run.clone(), run.iter().rev().copied().collect()] {
                        for dirs in 0u32..(1 << order.len()) {
                            let legs: Vec<(Xy, Xy)> = order
                                .iter()
                                .enumerate()
                                .map(|(k, &ri)| {
                                    let r = &o.rows[ri];
                                    fm.ends(
                                        &o.frame,
                                        &r.line,
                                        0.0,
                                        r.length_ft(),
                                        dirs & (1 << k) != 0,
                                    )
                                })
                                .collect();
                            bt = bt.min(fm.sortie_cost(&legs).0);
                        }
                    }
                    if bt > fm.usable_s() {
                        ok = false;
                        break;
                    }
                    total += bt;
                }
                if ok && (runs.len(), total) < best {
                    best = (runs.len(), total);
                }
            }
            let got: f64 = p.sorties.iter().map(|s| s.flight_time_s).sum();
            assert_eq!(p.sorties.len(), best.0, "rows {rows}");
            approx::assert_relative_eq!(got, best.1, max_relative = 1e-9);
        }
        Ok(())
    }

    #[test]
    fn wind_limits() -> Result<(), Error> {
        let o = orchard(8, 20.0)?;
        assert!(matches!(
            plan_coverage(&o, 10.5),
            Err(Error::WindTooStrong { .. })
        ));
        let calm = plan_coverage(&o, 0.0)?;
        let windy = plan_coverage(&o, 8.0)?;
        assert!(windy.flight.battery_s < calm.flight.battery_s);
        assert!(windy.flight.inspect_speed_ft_s < calm.flight.inspect_speed_ft_s);
        assert!(!windy.warnings.is_empty() && calm.warnings.is_empty());
        assert!(windy.sorties.len() >= calm.sorties.len());
        for s in &windy.sorties {
            check_sortie(&windy.flight, s);
        }
        Ok(())
    }

    #[test]
    fn too_long_row_is_refused() -> Result<(), Error> {
        let o = orchard(2, 6.0)?;
        let e = plan_coverage(&o, 0.0).err().map(|e| e.to_string());
        assert!(e.as_deref().is_some_and(|e| e.contains("row A")), "{e:?}");
        Ok(())
    }

    fn random_flags(o: &Orchard, n: usize, seed: u64) -> Vec<SectionRef> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        while out.len() < n {
            let r = &o.rows[rng.random_range(0..o.rows.len())];
            let s = SectionRef {
                row: r.id.clone(),
                section: rng.random_range(1..=r.sections),
            };
            if !out.contains(&s) {
                out.push(s);
            }
        }
        out
    }

    #[test]
    fn targeted_visits_exactly_the_flagged_sections() -> Result<(), Error> {
        let o = orchard(30, 20.0)?;
        for (n, seed) in [(1, 1), (5, 2), (12, 3), (40, 4), (150, 5)] {
            let flags = random_flags(&o, n, seed);
            let p = plan_targeted(&o, &flags, 3.0)?;
            let mut got: Vec<String> = p.sorties.iter().flat_map(|s| s.section_ids()).collect();
            got.sort();
            let mut want: Vec<String> = flags
                .iter()
                .map(|f| section_id(&f.row, f.section))
                .collect();
            want.sort();
            assert_eq!(got, want, "n = {n}");
            for s in &p.sorties {
                check_sortie(&p.flight, s);
                assert!(s.legs.len() <= MAX_LEGS_PER_SORTIE);
            }
        }
        Ok(())
    }

    /// Held-Karp against brute force over all orders and directions.
    #[test]
    fn held_karp_is_optimal() -> Result<(), Error> {
        let o = orchard(20, 20.0)?;
        let (fm, _) = FlightModel::new(&o.config, 0.0)?;
        for seed in 0..5 {
            let flags = random_flags(&o, 6, 100 + seed);
            let segs = merge_sections(&o, &fm, &flags)?;
            let (_, hk) = held_karp(&segs);
            let n = segs.len();
            let mut idx: Vec<usize> = (0..n).collect();
            let mut best = f64::INFINITY;
            permute(&mut idx, 0, &mut |perm| {
                for dirs in 0u32..(1 << n) {
                    let t: Vec<(usize, bool)> = perm
                        .iter()
                        .enumerate()
                        .map(|(k, &i)| (i, dirs & (1 << k) != 0))
                        .collect();
                    best = best.min(tour_len(&segs, &t));
                }
            });
            approx::assert_relative_eq!(hk, best, max_relative = 1e-9);
        }
        Ok(())
    }

    fn permute(v: &mut Vec<usize>, k: usize, f: &mut dyn FnMut(&[usize])) {
        if k == v.len() {
            f(v);
            return;
        }
        for i in k..v.len() {
            v.swap(k, i);
            permute(v, k + 1, f);
            v.swap(k, i);
        }
    }

    #[test]
    fn heuristic_gap_is_small() -> Result<(), Error> {
        let o = orchard(40, 20.0)?;
        let mut gaps = Vec::new();
        for seed in 0..20 {
            let flags = random_flags(&o, 12, 500 + seed);
            gaps.push(heuristic_gap(&o, &flags)?);
        }
        let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
        let worst = gaps.iter().copied().fold(0.0, f64::max);
        assert!(
            gaps.iter().all(|&g| g > -1e-9),
            "heuristic beat the exact tour"
        );
        assert!(mean < 0.03 && worst < 0.10, "mean {mean}, worst {worst}");
        Ok(())
    }

    #[test]
    fn unknown_section_is_named() -> Result<(), Error> {
        let o = orchard(3, 20.0)?;
        let bad = [SectionRef {
            row: "Q".into(),
            section: 1,
        }];
        let e = plan_targeted(&o, &bad, 0.0).err().map(|e| e.to_string());
        assert!(e.as_deref().is_some_and(|e| e.contains("\"Q\"")), "{e:?}");
        Ok(())
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Whatever the orchard, battery and wind: every sortie fits its battery,
        /// coverage flies every row once, targeted plans film exactly the flagged
        /// sections; a refusal names a leg that truly does not fit.
        #[test]
        fn plans_respect_battery_and_visit_exactly(
            rows in 1usize..40,
            battery in 8.0f64..30.0,
            wind in 0.0f64..10.0,
            nflag in 0usize..60,
            seed in 0u64..1_000_000,
        ) {
            let o = orchard(rows, battery).map_err(|e| proptest::test_runner::TestCaseError::fail(e.to_string()))?;
            let total: usize = o.rows.iter().map(|r| r.sections as usize).sum();
            let flags = random_flags(&o, nflag.min(total), seed);
            for targeted in [false, true] {
                let r = if targeted { plan_targeted(&o, &flags, wind) } else { plan_coverage(&o, wind) };
                match r {
                    Err(Error::LegTooLong { needed_s, budget_s, .. }) => {
                        proptest::prop_assert!(needed_s > budget_s);
                    }
                    Err(e) => proptest::prop_assert!(false, "unexpected error {e}"),
                    Ok(p) => {
                        for s in &p.sorties {
                            check_sortie(&p.flight, s);
                            proptest::prop_assert!(s.legs.len() <= MAX_LEGS_PER_SORTIE);
                        }
                        let mut got: Vec<String> = p.sorties.iter().flat_map(|s| s.section_ids()).collect();
                        got.sort();
                        let mut want: Vec<String> = if targeted {
                            flags.iter().map(|f| section_id(&f.row, f.section)).collect()
                        } else {
                            o.rows.iter().flat_map(|r| (1..=r.sections).map(|k| section_id(&r.id, k))).collect()
                        };
                        want.sort();
                        proptest::prop_assert_eq!(got, want);
                    }
                }
            }
        }
    }
}
