//! Many flights at once, on one machine or spread over the tasks of a cluster's
//! array job (FORMATS.md section 5.3): finding the flights, splitting them into
//! shards, writing each flight's outputs atomically, resuming, and merging the
//! shards' outputs into one summary and one report.
//!
//! # Method
//! - **Discovery** ([`discover_flights`]): a file input is a manifest; a folder
//!   is searched for `*.toml` manifests two levels deep (hidden entries and
//!   orchard descriptions such as an `ORCHARD.toml` beside the flights are
//!   skipped). Manifests are de-duplicated by canonical path and sorted by it.
//!   A flight's name is its folder's name (or the manifest's stem when that is
//!   not `flight`), made safe with [`crate::report::row_dir_name`];
//!   names that collide get `-2`, `-3`, ... in the sorted order, so the names
//!   depend on the set of flights, never on the order of the inputs.
//! - **Shards** ([`Shard`]): the flight named `n` belongs to shard
//!   `FNV-1a-64(n) mod N` ([`name_hash`], the `fnv` crate). The hash is of the
//!   name, not of a path, because paths differ between machines (mount points)
//!   and names do not: every task of an array job, on whatever node, computes
//!   the same split, and each flight is in exactly one shard.
//! - **Atomic outputs** ([`process_flight`]): a flight is inspected into a hidden
//!   sibling `.NAME.tmp-PID-NANOS` of its folder; its [`STATUS_FILE`] is written
//!   last (fsynced), then the folder is renamed to `NAME` (a rename within one
//!   file system is atomic). A replaced folder is first moved aside to
//!   `.NAME.old-...`, so a reader sees the old complete folder, the new one, or
//!   none, never a mixture. A folder without a readable status is not complete;
//!   hidden leftovers of a killed process are removed when the flight is next
//!   processed and are never read.
//! - **Failures**: a flight whose manifest cannot be read (or whose inspection
//!   panics) is published like any other, with a status of state `failed` and
//!   the reason; the other flights go on. A flight whose report has failed rows
//!   is complete but not ok.
//! - **Resume** ([`complete_status`]): a flight whose status is `complete` for
//!   the same manifest is skipped (its leftovers removed, [`remove_leftovers`]);
//!   `failed` and missing flights are redone.
//! - **Merge** ([`merge`]): every process writes the whole flight list to
//!   [`PLAN_FILE`] (the same bytes from every task). The merge reads it, reads
//!   every planned flight's status, and writes [`SUMMARY_FILE`] and one
//!   [`REPORT_CSV`] (the flights' `report.csv` lines in name order, each with a
//!   leading `flight` column); planned flights without a status are `missing`.
//!
//! # Layout of the output folder
//! ```text
//! DIR/plan.json              every flight of the batch (name, manifest)
//! DIR/<flight>/status.json   written last: state complete|failed, reason, counts
//! DIR/<flight>/report.json   report.csv, report.html, <row>/*.png (complete flights)
//! DIR/summary.json           after a merge: every flight's state
//! DIR/report.csv             after a merge: flight,row,emitter,... for all flights
//! DIR/.<flight>.tmp-*        unfinished attempts (ignored; removed on the next run)
//! ```
//!
//! # Example
//! ```no_run
//! use orchard_pipeline::batch::{self, Shard};
//! use orchard_pipeline::inspect::InspectConfig;
//! let out = std::path::Path::new("out");
//! let flights = batch::discover_flights(&["flights".into()])?;
//! batch::write_plan(out, &flights)?;
//! let shard: Shard = "0/3".parse()?;
//! for f in flights.iter().filter(|f| shard.contains(&f.name)) {
//!     if batch::complete_status(out, f).is_none() {
//!         batch::process_flight(f, out, &InspectConfig::default(), &orchard_common::NoProgress)?;
//!     }
//! }
//! let summary = batch::merge(out)?; // after every shard has run
//! println!("{} ok, {} failed, {} missing", summary.flights_ok, summary.flights_failed, summary.flights_missing);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::{BTreeSet, HashSet};
use std::hash::Hasher;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use orchard_formats::{Report, SprayPolarity, write_atomic};
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::inspect::{InspectConfig, inspect_to_dir, tool_name};
use crate::report::row_dir_name;
use orchard_common::Progress;

/// The flight list of a batch, in the output folder.
pub const PLAN_FILE: &str = "plan.json";
/// A flight's completion marker and status, in its folder; written last.
pub const STATUS_FILE: &str = "status.json";
/// The merged summary, in the output folder.
pub const SUMMARY_FILE: &str = "summary.json";
/// The merged report (and each flight's report) as CSV.
pub const REPORT_CSV: &str = "report.csv";
/// How deep folders given as inputs are searched for manifests.
const SEARCH_DEPTH: usize = 2;

/// One flight of a batch.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Flight {
    /// Its folder name in the output folder (unique in the batch).
    pub name: String,
    /// The manifest, canonical path.
    pub manifest: PathBuf,
}

/// A share of a batch: shard `index` of `count` (`0 <= index < count`).
///
/// Parsed from `"I/N"`; [`Shard::ALL`] (`0/1`) holds every flight.
///
/// ```
/// use orchard_pipeline::batch::Shard;
/// let s: Shard = "1/3".parse()?;
/// assert_eq!((s.index, s.count), (1, 3));
/// assert!("3/3".parse::<Shard>().is_err());
/// // Every name is in exactly one of the three shards.
/// let owners = (0..3).filter(|&i| Shard::new(i, 3).is_ok_and(|s| s.contains("row-A"))).count();
/// assert_eq!(owners, 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 0.
    pub index: u32,
    /// The number of shards, at least 1.
    pub count: u32,
}

impl Shard {
    /// The whole batch as one shard.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Shard `index` of `count`.
    ///
    /// # Errors
    /// [`Error::InvalidShard`] when `count` is 0 or `index >= count`.
    pub fn new(index: u32, count: u32) -> Result<Self, Error> {
        if count == 0 || index >= count {
            return Err(Error::InvalidShard {
                spec: format!("{index}/{count}"),
                reason: "need 0 <= I < N".into(),
            });
        }
        Ok(Shard { index, count })
    }

    /// The shard (of `count`) that the flight named `name` belongs to.
    pub fn of(name: &str, count: u32) -> u32 {
        // `count` is at least 1 for every constructed shard; 0 maps everything to 0.
        (name_hash(name) % u64::from(count.max(1))) as u32
    }

    /// Whether the flight named `name` belongs to this shard.
    pub fn contains(&self, name: &str) -> bool {
        Shard::of(name, self.count) == self.index
    }
}

impl Default for Shard {
    fn default() -> Self {
        Shard::ALL
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        let bad = |reason: &str| Error::InvalidShard {
            spec: s.to_string(),
            reason: reason.to_string(),
        };
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected I/N, e.g. 0/4"))?;
        let i: u32 = i
            .trim()
            .parse()
            .map_err(|_| bad("I is not a whole number"))?;
        let n: u32 = n
            .trim()
            .parse()
            .map_err(|_| bad("N is not a whole number"))?;
        Shard::new(i, n).map_err(|_| bad("need 0 <= I < N"))
    }
}

/// The 64-bit FNV-1a hash of `name`'s UTF-8 bytes: the shard key, the same on
/// every machine and in every release.
///
/// ```
/// // The published FNV-1a 64-bit test vectors.
/// use orchard_pipeline::batch::name_hash;
/// assert_eq!(name_hash(""), 0xcbf2_9ce4_8422_2325);
/// assert_eq!(name_hash("a"), 0xaf63_dc4c_8601_ec8c);
/// assert_eq!(name_hash("foobar"), 0x8594_4171_f739_67e8);
/// ```
pub fn name_hash(name: &str) -> u64 {
    let mut h = fnv::FnvHasher::default();
    // `write` (not `Hash::hash`, which appends a terminator): plain FNV-1a of the bytes.
    h.write(name.as_bytes());
    h.finish()
}

/// The flights named by batch inputs, in name order.
///
/// A file is a manifest (it must exist); a folder is searched for `*.toml`
/// two levels deep, hidden entries skipped. See the module docs for names.
///
/// # Errors
/// [`Error::File`] when an input does not exist or a folder cannot be read,
/// [`Error::NoManifest`] when a folder holds no manifest.
pub fn discover_flights(inputs: &[PathBuf]) -> Result<Vec<Flight>, Error> {
    fn walk(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) -> Result<(), Error> {
        let file_err = |source| Error::File {
            path: dir.to_path_buf(),
            source,
        };
        let mut entries = Vec::new();
        for e in std::fs::read_dir(dir).map_err(file_err)? {
            let e = e.map_err(file_err)?;
            if !e.file_name().to_string_lossy().starts_with('.') {
                entries.push(e.path());
            }
        }
        entries.sort();
        for p in entries {
            if p.is_dir() {
                if depth > 0 {
                    walk(&p, depth - 1, out)?;
                }
            } else if p.extension().is_some_and(|e| e == "toml") && !is_orchard_map(&p) {
                out.push(p);
            }
        }
        Ok(())
    }
    let mut found = Vec::new();
    for input in inputs {
        let canonical = input.canonicalize().map_err(|source| Error::File {
            path: input.clone(),
            source,
        })?;
        if canonical.is_dir() {
            let before = found.len();
            walk(&canonical, SEARCH_DEPTH, &mut found)?;
            if found.len() == before {
                return Err(Error::NoManifest {
                    path: input.clone(),
                });
            }
        } else {
            found.push(canonical);
        }
    }
    // Canonical paths (a folder's files are canonical already: the folder is).
    let mut manifests = BTreeSet::new();
    for p in found {
        let c = p.canonicalize().map_err(|source| Error::File {
            path: p.clone(),
            source,
        })?;
        manifests.insert(c);
    }
    let mut seen = HashSet::new();
    let mut flights: Vec<Flight> = manifests
        .into_iter()
        .map(|m| {
            let base = base_name(&m);
            let mut name = base.clone();
            let mut k = 2;
            while !seen.insert(name.clone()) {
                name = format!("{base}-{k}");
                k += 1;
            }
            Flight { name, manifest: m }
        })
        .collect();
    flights.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(flights)
}

/// Whether the TOML file at `path` is an orchard description (FORMATS.md
/// section 6: `[home]`, `[[block]]`, no `[camera]` or `[[row]]`), which lives
/// beside the flights it maps and is not a flight. A file that cannot be read
/// or parsed is taken for a (broken) flight, so that its error is reported.
fn is_orchard_map(path: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    let Ok(table) = text.parse::<toml::Table>() else {
        return false;
    };
    let flight_key = table.contains_key("row") || table.contains_key("camera");
    let map_key = table.contains_key("block") || table.contains_key("home");
    map_key && !flight_key
}

/// A flight's name before de-duplication: the folder's name for `flight.toml`,
/// else the manifest's stem.
fn base_name(manifest: &Path) -> String {
    let stem = manifest
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "flight".into());
    let base = if stem == "flight" {
        manifest
            .parent()
            .and_then(|p| p.file_name())
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or(stem)
    } else {
        stem
    };
    row_dir_name(&base)
}

/// `plan.json`: every flight of a batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The tool that wrote it (`"orchard 0.1.0"`).
    pub tool: String,
    /// The flights, in name order.
    pub flights: Vec<Flight>,
}

/// Writes `DIR/plan.json` (atomically; every shard writes the same bytes).
///
/// # Errors
/// [`Error::Format`] when the file cannot be written.
pub fn write_plan(out: &Path, flights: &[Flight]) -> Result<(), Error> {
    let plan = Plan {
        tool: tool_name(),
        flights: flights.to_vec(),
    };
    let text = serde_json::to_string_pretty(&plan)?;
    write_atomic(&out.join(PLAN_FILE), format!("{text}\n").as_bytes()).map_err(Error::Format)
}

/// Reads `DIR/plan.json`.
///
/// # Errors
/// [`Error::NoPlan`] when it is absent, [`Error::Batch`] when it is not valid.
pub fn read_plan(out: &Path) -> Result<Plan, Error> {
    let path = out.join(PLAN_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(Error::NoPlan { path });
        }
        Err(source) => return Err(Error::File { path, source }),
    };
    serde_json::from_str(&text).map_err(|e| Error::Batch {
        path,
        message: e.to_string(),
    })
}

/// Where a flight stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightState {
    /// Inspected; the report is in the flight's folder (rows may have failed).
    Complete,
    /// The flight could not be inspected; the status says why.
    Failed,
    /// No finished output (never run, still running, or killed); only in summaries.
    Missing,
}

impl FlightState {
    /// `"complete"`, `"failed"` or `"missing"`.
    pub fn as_str(self) -> &'static str {
        match self {
            FlightState::Complete => "complete",
            FlightState::Failed => "failed",
            FlightState::Missing => "missing",
        }
    }
}

/// `DIR/<flight>/status.json`, the completion marker (also one entry of `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightStatus {
    /// The flight's name.
    pub name: String,
    /// Its manifest.
    pub manifest: String,
    /// `complete` or `failed` (`missing` only in summaries).
    pub state: FlightState,
    /// Whether the flight is complete with no failed row.
    pub ok: bool,
    /// Why it failed or is missing.
    pub error: Option<String>,
    /// Rows in the report.
    pub rows: usize,
    /// Ids of the rows that could not be processed.
    pub failed_rows: Vec<String>,
    /// Emitters with a fault call.
    pub faults: usize,
    /// The flight's spray polarity, when inspected.
    pub spray_polarity: Option<SprayPolarity>,
    /// Wall time of the inspection, seconds.
    pub seconds: f64,
    /// The tool that wrote it.
    pub tool: String,
}

impl FlightStatus {
    fn failed(flight: &Flight, state: FlightState, error: String, seconds: f64) -> Self {
        FlightStatus {
            name: flight.name.clone(),
            manifest: flight.manifest.display().to_string(),
            state,
            ok: false,
            error: Some(error),
            rows: 0,
            failed_rows: Vec::new(),
            faults: 0,
            spray_polarity: None,
            seconds,
            tool: tool_name(),
        }
    }

    fn from_report(flight: &Flight, report: &Report, seconds: f64) -> Self {
        let failed_rows: Vec<String> = report
            .rows
            .iter()
            .filter(|r| r.emitters.is_empty())
            .map(|r| r.id.clone())
            .collect();
        FlightStatus {
            name: flight.name.clone(),
            manifest: flight.manifest.display().to_string(),
            state: FlightState::Complete,
            ok: failed_rows.is_empty(),
            error: None,
            rows: report.rows.len(),
            failed_rows,
            faults: report
                .rows
                .iter()
                .flat_map(|r| &r.emitters)
                .filter(|e| e.status.is_fault())
                .count(),
            spray_polarity: Some(report.spray_polarity),
            seconds,
            tool: tool_name(),
        }
    }
}

/// The status of the finished folder `dir`, or `None` when it has none (absent,
/// unfinished or unreadable).
pub fn read_status(dir: &Path) -> Option<FlightStatus> {
    let text = std::fs::read_to_string(dir.join(STATUS_FILE)).ok()?;
    serde_json::from_str(&text).ok()
}

/// The status of `flight` in `out` when it is complete for the same manifest
/// (a re-run skips it), else `None`.
pub fn complete_status(out: &Path, flight: &Flight) -> Option<FlightStatus> {
    read_status(&out.join(&flight.name)).filter(|s| {
        s.state == FlightState::Complete && s.manifest == flight.manifest.display().to_string()
    })
}

/// A name for a temporary sibling no other attempt uses.
fn attempt_tag() -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("{}-{nanos}", std::process::id())
}

/// Whether `file_name` is a hidden leftover of `name`: `.NAME.tmp-*`,
/// `.NAME.old-*`, or the staging siblings that [`inspect_to_dir`] makes of
/// those (`..NAME.tmp-*.partial-*`). Flight names hold no `.`, so this is exact.
fn is_leftover_of(file_name: &str, name: &str) -> bool {
    file_name.starts_with('.')
        && file_name
            .trim_start_matches('.')
            .strip_prefix(name)
            .is_some_and(|s| s.starts_with(".tmp-") || s.starts_with(".old-"))
}

/// Removes the hidden leftovers (`.NAME.tmp-*`, `.NAME.old-*`) of earlier,
/// killed attempts at the flight `name` in `out`. [`process_flight`] calls it;
/// call it too when skipping a complete flight. Only one process may work on a
/// flight at a time (the shards guarantee it).
///
/// # Errors
/// [`Error::File`] when `out` cannot be read or a leftover cannot be removed.
pub fn remove_leftovers(out: &Path, name: &str) -> Result<(), Error> {
    let file_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::File { path, source }
    };
    for e in std::fs::read_dir(out).map_err(file_err(out))? {
        let e = e.map_err(file_err(out))?;
        if is_leftover_of(&e.file_name().to_string_lossy(), name) {
            let p = e.path();
            std::fs::remove_dir_all(&p).map_err(file_err(&p))?;
        }
    }
    Ok(())
}

/// fsync of a folder, so that renames in it survive a power cut (best effort:
/// not every file system supports it, and a kill does not need it).
fn sync_dir(dir: &Path) {
    if let Ok(f) = std::fs::File::open(dir) {
        let _ = f.sync_all();
    }
}

/// Inspects `flight` into `out/<name>/` atomically and returns its status
/// (`complete`, or `failed` with the reason: a flight's failure is not an error).
///
/// Earlier leftovers of the flight are removed first; a complete folder of an
/// earlier run is replaced (use [`complete_status`] to skip it instead).
///
/// # Errors
/// [`Error::File`] / [`Error::Format`] when the output folder cannot be written.
pub fn process_flight(
    flight: &Flight,
    out: &Path,
    cfg: &InspectConfig,
    progress: &dyn Progress,
) -> Result<FlightStatus, Error> {
    let file_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::File { path, source }
    };
    std::fs::create_dir_all(out).map_err(file_err(out))?;
    remove_leftovers(out, &flight.name)?;
    let tmp = out.join(format!(".{}.tmp-{}", flight.name, attempt_tag()));
    std::fs::create_dir(&tmp).map_err(file_err(&tmp))?;
    let t0 = Instant::now();
    let result = catch_unwind(AssertUnwindSafe(|| {
        inspect_to_dir(&flight.manifest, &tmp, cfg, progress)
    }));
    let seconds = t0.elapsed().as_secs_f64();
    let status = match result {
        Ok(Ok(report)) => FlightStatus::from_report(flight, &report, seconds),
        Ok(Err(e)) => FlightStatus::failed(flight, FlightState::Failed, e.to_string(), seconds),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            FlightStatus::failed(
                flight,
                FlightState::Failed,
                format!("internal error (panic): {what}"),
                seconds,
            )
        }
    };
    if status.state == FlightState::Failed {
        // A failed flight keeps only its status: no partial report to mistake for one.
        std::fs::remove_dir_all(&tmp).map_err(file_err(&tmp))?;
        std::fs::create_dir(&tmp).map_err(file_err(&tmp))?;
    }
    let text = serde_json::to_string_pretty(&status)?;
    write_atomic(&tmp.join(STATUS_FILE), format!("{text}\n").as_bytes()).map_err(Error::Format)?;
    sync_dir(&tmp);
    publish(&tmp, out, &flight.name)?;
    Ok(status)
}

/// Renames the finished folder `tmp` to `out/name`, moving a previous one aside first.
fn publish(tmp: &Path, out: &Path, name: &str) -> Result<(), Error> {
    let dst = out.join(name);
    let rename = |from: &Path, to: &Path| {
        std::fs::rename(from, to).map_err(|source| Error::File {
            path: to.to_path_buf(),
            source,
        })
    };
    if std::fs::symlink_metadata(&dst).is_ok() {
        let old = out.join(format!(".{name}.old-{}", attempt_tag()));
        rename(&dst, &old)?;
        rename(tmp, &dst)?;
        // The old folder is garbage now; a failure here leaves a leftover the next run removes.
        let _ = std::fs::remove_dir_all(&old);
    } else {
        rename(tmp, &dst)?;
    }
    sync_dir(out);
    Ok(())
}

/// `summary.json`: the merged state of a batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The tool that wrote it.
    pub tool: String,
    /// Every planned flight, in name order.
    pub flights: Vec<SummaryFlight>,
    /// Flights complete with no failed row.
    pub flights_ok: usize,
    /// Flights that are failed, or complete with failed rows.
    pub flights_failed: usize,
    /// Planned flights with no finished output.
    pub flights_missing: usize,
    /// Failed rows over all complete flights.
    pub rows_failed: usize,
    /// Fault calls over all complete flights.
    pub faults: usize,
}

/// One flight in `summary.json`: its status and where its outputs are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryFlight {
    /// The flight's folder.
    pub out: String,
    /// Its status (state `missing` when it has none).
    #[serde(flatten)]
    pub status: FlightStatus,
}

impl Summary {
    /// The flights that are not ok (failed, with failed rows, or missing).
    pub fn problems(&self) -> impl Iterator<Item = &FlightStatus> {
        self.flights.iter().map(|f| &f.status).filter(|s| !s.ok)
    }
}

/// Merges the flights planned in `out`: writes `summary.json` and `report.csv`
/// (every complete flight's `report.csv` lines in name order, with a leading
/// `flight` column) and returns the summary. Missing or failed flights are
/// named in the summary, not errors.
///
/// # Errors
/// [`Error::NoPlan`] when no batch ran in `out`, [`Error::Batch`] when the plan
/// is invalid, [`Error::Format`] when the merged files cannot be written.
pub fn merge(out: &Path) -> Result<Summary, Error> {
    let plan = read_plan(out)?;
    let mut flights: Vec<Flight> = plan.flights;
    flights.sort_by(|a, b| a.name.cmp(&b.name));
    flights.dedup_by(|a, b| a.name == b.name);
    let mut csv_out = csv::Writer::from_writer(Vec::new());
    let mut header: Option<csv::StringRecord> = None;
    let mut entries = Vec::with_capacity(flights.len());
    for flight in &flights {
        let dir = out.join(&flight.name);
        let mut status = match read_status(&dir) {
            Some(s) => s,
            None => {
                let unfinished = has_leftover(out, &flight.name);
                let why = if unfinished {
                    "no finished output (an unfinished attempt is there: still running or killed)"
                } else {
                    "no finished output (its shard did not run or has not reached it)"
                };
                FlightStatus::failed(flight, FlightState::Missing, why.into(), 0.0)
            }
        };
        if status.state == FlightState::Complete
            && let Err(message) = append_csv(&dir, &flight.name, &mut header, &mut csv_out)
        {
            status.state = FlightState::Failed;
            status.ok = false;
            status.error = Some(message);
        }
        entries.push(SummaryFlight {
            out: dir.display().to_string(),
            status,
        });
    }
    if header.is_none() {
        // No complete flight: the header alone, as a flight's report.csv with no row.
        let mut h = vec!["flight".to_string()];
        h.extend(
            crate::report::REPORT_CSV_COLUMNS
                .iter()
                .map(|s| s.to_string()),
        );
        csv_out.write_record(&h).map_err(|e| csv_error(out, &e))?;
    }
    let bytes = csv_out.into_inner().map_err(|e| csv_error(out, &e))?;
    let count = |st: FlightState| entries.iter().filter(|f| f.status.state == st).count();
    let summary = Summary {
        tool: tool_name(),
        flights_ok: entries.iter().filter(|f| f.status.ok).count(),
        flights_failed: entries
            .iter()
            .filter(|f| !f.status.ok && f.status.state != FlightState::Missing)
            .count(),
        flights_missing: count(FlightState::Missing),
        rows_failed: entries.iter().map(|f| f.status.failed_rows.len()).sum(),
        faults: entries.iter().map(|f| f.status.faults).sum(),
        flights: entries,
    };
    write_atomic(&out.join(REPORT_CSV), &bytes).map_err(Error::Format)?;
    let text = serde_json::to_string_pretty(&summary)?;
    write_atomic(&out.join(SUMMARY_FILE), format!("{text}\n").as_bytes()).map_err(Error::Format)?;
    Ok(summary)
}

fn csv_error(out: &Path, e: &dyn std::fmt::Display) -> Error {
    Error::Report {
        path: out.join(REPORT_CSV),
        message: e.to_string(),
    }
}

/// Whether an unfinished attempt at `name` is in `out`.
fn has_leftover(out: &Path, name: &str) -> bool {
    std::fs::read_dir(out).is_ok_and(|rd| {
        rd.filter_map(Result::ok)
            .any(|e| is_leftover_of(&e.file_name().to_string_lossy(), name))
    })
}

/// Appends the lines of `dir/report.csv` to the merged CSV with `flight` first.
/// The first flight's header becomes the merged header; another header is an error.
fn append_csv(
    dir: &Path,
    flight: &str,
    header: &mut Option<csv::StringRecord>,
    w: &mut csv::Writer<Vec<u8>>,
) -> Result<(), String> {
    let path = dir.join(REPORT_CSV);
    let mut r = csv::Reader::from_path(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let h = r
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .clone();
    let mut rows = Vec::new();
    for rec in r.records() {
        rows.push(rec.map_err(|e| format!("{}: {e}", path.display()))?);
    }
    match header {
        Some(first) if *first != h => {
            return Err(format!(
                "{}: columns {:?} differ from the other flights' {:?}",
                path.display(),
                h.iter().collect::<Vec<_>>(),
                first.iter().collect::<Vec<_>>()
            ));
        }
        Some(_) => {}
        None => {
            let mut merged = csv::StringRecord::from(vec!["flight"]);
            merged.extend(h.iter());
            w.write_record(&merged).map_err(|e| e.to_string())?;
            *header = Some(h);
        }
    }
    for rec in rows {
        let mut line = csv::StringRecord::from(vec![flight]);
        line.extend(rec.iter());
        w.write_record(&line).map_err(|e| e.to_string())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    type TestResult = Result<(), Box<dyn std::error::Error>>;

    /// FNV-1a 64 written out from its definition (offset basis, prime, xor then
    /// multiply), as the reference for the crate's hasher.
    fn fnv1a_reference(bytes: &[u8]) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        h
    }

    #[test]
    fn name_hash_is_fnv1a_64() {
        for s in ["", "a", "foobar", "row-A", "hadar-hot-3", "ünïcode"] {
            assert_eq!(name_hash(s), fnv1a_reference(s.as_bytes()), "{s}");
        }
    }

    #[test]
    fn shard_parses_and_rejects() -> TestResult {
        assert_eq!("2/5".parse::<Shard>()?, Shard { index: 2, count: 5 });
        assert_eq!(" 0 / 1 ".parse::<Shard>()?, Shard::ALL);
        for bad in ["", "1", "1/0", "3/3", "-1/3", "a/3", "1/b", "1/2/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        assert_eq!(Shard::new(1, 4)?.to_string(), "1/4");
        Ok(())
    }

    #[test]
    fn every_name_is_in_exactly_one_shard() -> TestResult {
        let names: Vec<String> = (0..200).map(|i| format!("flight-{i}")).collect();
        for n in 1..=7u32 {
            let mut sizes = vec![0usize; n as usize];
            for name in &names {
                let owners: Vec<u32> = (0..n)
                    .filter(|&i| Shard::new(i, n).is_ok_and(|s| s.contains(name)))
                    .collect();
                assert_eq!(owners.len(), 1, "{name} in {owners:?} of {n}");
                assert_eq!(owners[0], Shard::of(name, n));
                sizes[owners[0] as usize] += 1;
            }
            // A hash split of 200 names: no shard empty, none over twice its share.
            for s in &sizes {
                assert!(*s > 0 && *s <= 2 * 200 / n as usize + 1, "{n}: {sizes:?}");
            }
        }
        Ok(())
    }

    #[test]
    fn names_come_from_folders_and_collisions_do_not_depend_on_order() -> TestResult {
        let tmp = tempfile::tempdir()?;
        let root = tmp.path();
        for d in ["a/x", "b/x", "c"] {
            std::fs::create_dir_all(root.join(d))?;
        }
        std::fs::write(root.join("a/x/flight.toml"), "")?;
        std::fs::write(root.join("b/x/flight.toml"), "")?;
        std::fs::write(root.join("c/north.toml"), "")?;
        std::fs::write(root.join("c/notes.txt"), "")?;
        std::fs::create_dir_all(root.join("c/.hidden"))?;
        std::fs::write(root.join("c/.hidden/flight.toml"), "")?;
        let inputs = [root.join("b"), root.join("a"), root.join("c/north.toml")];
        let f1 = discover_flights(&inputs)?;
        let mut reversed = inputs.to_vec();
        reversed.reverse();
        // The same manifest twice is one flight.
        reversed.push(root.join("a/x/flight.toml"));
        let f2 = discover_flights(&reversed)?;
        assert_eq!(f1, f2);
        let names: Vec<&str> = f1.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["north", "x", "x-2"]);
        // x is a/x (first by path), x-2 is b/x.
        assert!(f1[1].manifest.ends_with("a/x/flight.toml"));
        assert!(f1[2].manifest.ends_with("b/x/flight.toml"));
        Ok(())
    }

    #[test]
    fn an_orchard_description_beside_the_flights_is_not_a_flight() -> TestResult {
        let tmp = tempfile::tempdir()?;
        std::fs::create_dir(tmp.path().join("a"))?;
        std::fs::write(
            tmp.path().join("a/flight.toml"),
            "[camera]\nhfov_deg = 45.0\n",
        )?;
        std::fs::write(
            tmp.path().join("ORCHARD.toml"),
            "[home]\nlat = 42.873\nlon = -85.258\n[[block]]\nid = \"north\"\n",
        )?;
        // Broken TOML is kept: its error is the flight's reason.
        std::fs::write(tmp.path().join("typo.toml"), "[camera\n")?;
        let names: Vec<String> = discover_flights(&[tmp.path().to_path_buf()])?
            .into_iter()
            .map(|f| f.name)
            .collect();
        assert_eq!(names, ["a", "typo"]);
        Ok(())
    }

    #[test]
    fn missing_inputs_and_empty_folders_are_errors() -> TestResult {
        let tmp = tempfile::tempdir()?;
        assert!(matches!(
            discover_flights(&[tmp.path().join("nope.toml")]),
            Err(Error::File { .. })
        ));
        assert!(matches!(
            discover_flights(&[tmp.path().to_path_buf()]),
            Err(Error::NoManifest { .. })
        ));
        Ok(())
    }

    #[test]
    fn leftovers_are_recognised_by_name() {
        assert!(is_leftover_of(".x.tmp-12-34", "x"));
        assert!(is_leftover_of(".x.old-12-34", "x"));
        assert!(is_leftover_of("..x.tmp-12-34.partial-12", "x"));
        assert!(!is_leftover_of(".x-2.tmp-12", "x"));
        assert!(!is_leftover_of("x", "x"));
        assert!(!is_leftover_of(".x.tmpfoo", "x"));
    }

    #[test]
    fn a_failed_flight_is_published_with_its_reason_and_merge_names_it() -> TestResult {
        let tmp = tempfile::tempdir()?;
        let inputs = tmp.path().join("in");
        std::fs::create_dir_all(inputs.join("bad"))?;
        std::fs::write(inputs.join("bad/flight.toml"), "not = [a manifest")?;
        std::fs::create_dir_all(inputs.join("late"))?;
        std::fs::write(inputs.join("late/flight.toml"), "")?;
        let out = tmp.path().join("out");
        let flights = discover_flights(&[inputs])?;
        write_plan(&out, &flights)?;
        let bad = &flights[0];
        assert_eq!(bad.name, "bad");
        // A leftover of a killed attempt is cleared by the next attempt.
        std::fs::create_dir_all(out.join(".bad.tmp-1-2"))?;
        let status = process_flight(
            bad,
            &out,
            &InspectConfig::default(),
            &orchard_common::NoProgress,
        )?;
        assert_eq!(status.state, FlightState::Failed);
        assert!(!out.join(".bad.tmp-1-2").exists());
        assert_eq!(read_status(&out.join("bad")), Some(status.clone()));
        // Only the status is there; no report to mistake for a real one.
        let files: Vec<_> = std::fs::read_dir(out.join("bad"))?.collect();
        assert_eq!(files.len(), 1);
        assert!(complete_status(&out, bad).is_none());

        // "late" never ran, and an unfinished attempt of it lies there.
        std::fs::create_dir_all(out.join(".late.tmp-9-9"))?;
        let summary = merge(&out)?;
        assert_eq!(
            (
                summary.flights_ok,
                summary.flights_failed,
                summary.flights_missing
            ),
            (0, 1, 1)
        );
        assert_eq!(summary.flights[1].status.state, FlightState::Missing);
        assert!(
            summary.flights[1]
                .status
                .error
                .as_deref()
                .is_some_and(|e| e.contains("unfinished"))
        );
        let problems: Vec<&str> = summary.problems().map(|s| s.name.as_str()).collect();
        assert_eq!(problems, ["bad", "late"]);
        assert_eq!(
            std::fs::read_to_string(out.join(REPORT_CSV))?,
            "flight,row,emitter,position_ft,status,zone,score,lat_deg,lon_deg\n"
        );
        let back: Summary =
            serde_json::from_str(&std::fs::read_to_string(out.join(SUMMARY_FILE))?)?;
        // Names and states read back (floats are not compared: JSON need not round-trip them).
        let states = |s: &Summary| -> Vec<(String, FlightState)> {
            s.flights
                .iter()
                .map(|f| (f.status.name.clone(), f.status.state))
                .collect()
        };
        assert_eq!(states(&back), states(&summary));
        assert_eq!(back.flights_missing, 1);
        Ok(())
    }

    #[test]
    fn merge_without_a_plan_is_an_error() -> TestResult {
        let tmp = tempfile::tempdir()?;
        assert!(matches!(merge(tmp.path()), Err(Error::NoPlan { .. })));
        Ok(())
    }

    #[test]
    fn merge_prefixes_each_flight_s_csv_lines_and_rejects_other_columns() -> TestResult {
        let tmp = tempfile::tempdir()?;
        let out = tmp.path();
        let flights: Vec<Flight> = ["b", "a"]
            .iter()
            .map(|n| Flight {
                name: n.to_string(),
                manifest: PathBuf::from(format!("/m/{n}.toml")),
            })
            .collect();
        write_plan(out, &flights)?;
        for (f, csv) in flights.iter().zip([
            "row,emitter,position_ft,status,zone,score,lat_deg,lon_deg\nB,B1,1.5,plug,center,0.900,36.7502000,-119.7703000\n",
            "row,emitter,position_ft,status,zone,score,lat_deg,lon_deg\n\"A,1\",A1,1.5,ok,,0.100,,\n",
        ]) {
            let dir = out.join(&f.name);
            std::fs::create_dir_all(&dir)?;
            std::fs::write(dir.join(REPORT_CSV), csv)?;
            let st = FlightStatus {
                state: FlightState::Complete,
                ok: true,
                error: None,
                rows: 1,
                spray_polarity: Some(SprayPolarity::Cooling),
                ..FlightStatus::failed(f, FlightState::Complete, String::new(), 1.0)
            };
            std::fs::write(dir.join(STATUS_FILE), serde_json::to_string(&st)?)?;
        }
        let summary = merge(out)?;
        assert_eq!((summary.flights_ok, summary.flights_failed), (2, 0));
        assert_eq!(
            std::fs::read_to_string(out.join(REPORT_CSV))?,
            "flight,row,emitter,position_ft,status,zone,score,lat_deg,lon_deg\n\
             a,\"A,1\",A1,1.5,ok,,0.100,,\n\
             b,B,B1,1.5,plug,center,0.900,36.7502000,-119.7703000\n"
        );
        std::fs::write(out.join("b").join(REPORT_CSV), "row,emitter\nB,B1\n")?;
        let summary = merge(out)?;
        assert_eq!(summary.flights[1].status.state, FlightState::Failed);
        assert!(
            summary.flights[1]
                .status
                .error
                .as_deref()
                .is_some_and(|e| e.contains("differ"))
        );
        Ok(())
    }
}
