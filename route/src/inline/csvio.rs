//! `FLOW.csv`, `alarms.csv` and `truth.csv` (FORMATS.md section 5).
//!
//! Readers check the header: every required column must be there and an unknown
//! column is an error naming it.

use crate::Error;
use crate::inline::detect::{Alarm, Status};
use crate::inline::sim::{Fault, FlowSample, SectionTruth};
use crate::model::section_emitters;

fn perr(file: &str, message: String) -> Error {
    Error::Parse {
        file: file.to_string(),
        message,
    }
}

/// Maps the header to the positions of `required` then `optional` columns.
fn columns(
    header: &csv::StringRecord,
    required: &[&str],
    optional: &[&str],
    file: &str,
) -> Result<Vec<Option<usize>>, Error> {
    for h in header {
        if !required.contains(&h) && !optional.contains(&h) {
            return Err(perr(
                file,
                format!("unknown column {h:?} (expected {})", required.join(",")),
            ));
        }
    }
    let mut out = Vec::new();
    for r in required {
        let p = header.iter().position(|h| h == *r);
        if p.is_none() {
            return Err(perr(file, format!("missing column {r:?}")));
        }
        out.push(p);
    }
    for o in optional {
        out.push(header.iter().position(|h| h == *o));
    }
    Ok(out)
}

fn reader(text: &str) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes())
}

fn field(rec: &csv::StringRecord, i: Option<usize>) -> &str {
    i.and_then(|i| rec.get(i)).unwrap_or("")
}

fn parse_section(s: &str, line: usize, file: &str) -> Result<u32, Error> {
    s.parse::<u32>().ok().filter(|&k| k >= 1).ok_or_else(|| {
        perr(
            file,
            format!("line {line}: section {s:?} is not a number >= 1"),
        )
    })
}

/// Reads `FLOW.csv`: `time_s,row,section,voltage_v`.
///
/// # Errors
/// [`Error::Parse`] naming the line and column.
pub fn read_flow_csv(text: &str, file: &str) -> Result<Vec<FlowSample>, Error> {
    let mut rd = reader(text);
    let header = rd.headers().map_err(|e| perr(file, e.to_string()))?.clone();
    let c = columns(
        &header,
        &["time_s", "row", "section", "voltage_v"],
        &[],
        file,
    )?;
    let mut out = Vec::new();
    for (n, rec) in rd.records().enumerate() {
        let line = n + 2;
        let rec = rec.map_err(|e| perr(file, format!("line {line}: {e}")))?;
        let num = |i: usize, name: &str| {
            field(&rec, c[i])
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    perr(
                        file,
                        format!(
                            "line {line}: {name} {:?} is not a number",
                            field(&rec, c[i])
                        ),
                    )
                })
        };
        let row = field(&rec, c[1]);
        if row.is_empty() {
            return Err(perr(file, format!("line {line}: empty row id")));
        }
        out.push(FlowSample {
            time_s: num(0, "time_s")?,
            row: row.to_string(),
            section: parse_section(field(&rec, c[2]), line, file)?,
            voltage_v: num(3, "voltage_v")?,
        });
    }
    Ok(out)
}

/// Writes `FLOW.csv`.
pub fn write_flow_csv(samples: &[FlowSample]) -> String {
    let mut s = String::from("time_s,row,section,voltage_v\n");
    for x in samples {
        s += &format!("{},{},{},{}\n", x.time_s, x.row, x.section, x.voltage_v);
    }
    s
}

/// Writes `alarms.csv`: `row,section,status,score`, plus `flow_change_pct` (empty
/// when not measurable) and `emitters` (the section's manifold ids, space-separated).
pub fn write_alarms_csv(alarms: &[Alarm]) -> String {
    let mut s = String::from("row,section,status,score,flow_change_pct,emitters\n");
    for a in alarms {
        s += &format!(
            "{},{},{},{},{},{}\n",
            a.row,
            a.section,
            a.status.as_str(),
            a.score,
            a.flow_change_pct.map(|x| x.to_string()).unwrap_or_default(),
            section_emitters(&a.row, a.section).join(" ")
        );
    }
    s
}

/// Reads `alarms.csv` (the extra columns are optional).
///
/// # Errors
/// [`Error::Parse`] naming the line and column.
pub fn read_alarms_csv(text: &str, file: &str) -> Result<Vec<Alarm>, Error> {
    let mut rd = reader(text);
    let header = rd.headers().map_err(|e| perr(file, e.to_string()))?.clone();
    let c = columns(
        &header,
        &["row", "section", "status", "score"],
        &["flow_change_pct", "emitters"],
        file,
    )?;
    let mut out = Vec::new();
    for (n, rec) in rd.records().enumerate() {
        let line = n + 2;
        let rec = rec.map_err(|e| perr(file, format!("line {line}: {e}")))?;
        let row = field(&rec, c[0]);
        if row.is_empty() {
            return Err(perr(file, format!("line {line}: empty row id")));
        }
        let st = field(&rec, c[2]);
        let status = Status::parse(st).ok_or_else(|| {
            perr(
                file,
                format!("line {line}: status {st:?} is not ok|low_flow|high_flow|no_signal"),
            )
        })?;
        let sc = field(&rec, c[3]);
        let score = sc
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| perr(file, format!("line {line}: score {sc:?} is not a number")))?;
        let fc = field(&rec, c[4]);
        out.push(Alarm {
            row: row.to_string(),
            section: parse_section(field(&rec, c[1]), line, file)?,
            status,
            score,
            flow_change_pct: fc.parse::<f64>().ok(),
        });
    }
    Ok(out)
}

/// Writes the simulation's `truth.csv`:
/// `row,section,status,fault,emitter,emitter_in_manifold,flow_ratio`.
pub fn write_truth_csv(truth: &[SectionTruth]) -> String {
    let mut s = String::from("row,section,status,fault,emitter,emitter_in_manifold,flow_ratio\n");
    for t in truth {
        let (status, fault) = match t.fault {
            Fault::None => ("ok", "none"),
            Fault::Plug => ("low_flow", "plug"),
            Fault::Gusher => ("high_flow", "gusher"),
            Fault::DeadSensor => ("no_signal", "dead_sensor"),
        };
        s += &format!(
            "{},{},{status},{fault},{},{},{:.4}\n",
            t.row,
            t.section,
            t.emitter.clone().unwrap_or_default(),
            t.emitter_in_manifold
                .map(|e| e.to_string())
                .unwrap_or_default(),
            t.flow_ratio
        );
    }
    s
}

/// Reads `truth.csv`.
///
/// # Errors
/// [`Error::Parse`] naming the line and column.
pub fn read_truth_csv(text: &str, file: &str) -> Result<Vec<SectionTruth>, Error> {
    let mut rd = reader(text);
    let header = rd.headers().map_err(|e| perr(file, e.to_string()))?.clone();
    let c = columns(
        &header,
        &[
            "row",
            "section",
            "status",
            "fault",
            "emitter",
            "emitter_in_manifold",
            "flow_ratio",
        ],
        &[],
        file,
    )?;
    let mut out = Vec::new();
    for (n, rec) in rd.records().enumerate() {
        let line = n + 2;
        let rec = rec.map_err(|e| perr(file, format!("line {line}: {e}")))?;
        let fault = match field(&rec, c[3]) {
            "none" => Fault::None,
            "plug" => Fault::Plug,
            "gusher" => Fault::Gusher,
            "dead_sensor" => Fault::DeadSensor,
            f => return Err(perr(file, format!("line {line}: unknown fault {f:?}"))),
        };
        let em = field(&rec, c[4]);
        out.push(SectionTruth {
            row: field(&rec, c[0]).to_string(),
            section: parse_section(field(&rec, c[1]), line, file)?,
            fault,
            emitter: (!em.is_empty()).then(|| em.to_string()),
            emitter_in_manifold: field(&rec, c[5]).parse().ok(),
            flow_ratio: field(&rec, c[6]).parse().unwrap_or(1.0),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alarms_round_trip_and_unknown_column() -> Result<(), Error> {
        let a = vec![
            Alarm {
                row: "A".into(),
                section: 3,
                status: Status::LowFlow,
                score: 0.97,
                flow_change_pct: Some(-11.2),
            },
            Alarm {
                row: "B".into(),
                section: 1,
                status: Status::NoSignal,
                score: 1.0,
                flow_change_pct: None,
            },
        ];
        let text = write_alarms_csv(&a);
        assert!(text.starts_with("row,section,status,score,"));
        assert!(text.contains("A,3,low_flow,0.97,-11.2,A7 A8 A9\n"));
        assert_eq!(read_alarms_csv(&text, "alarms.csv")?, a);
        let minimal = "row,section,status,score\nA,2,high_flow,0.9\n";
        assert_eq!(read_alarms_csv(minimal, "a")?.len(), 1);
        let bad = "row,section,status,score,colour\nA,2,ok,0.9,red\n";
        let e = read_alarms_csv(bad, "a")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("colour"), "{e}");
        let bad = "row,section,status,score\nA,2,clogged,0.9\n";
        let e = read_alarms_csv(bad, "a")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("line 2") && e.contains("clogged"), "{e}");
        Ok(())
    }

    #[test]
    fn flow_round_trip() -> Result<(), Error> {
        let s = vec![FlowSample {
            time_s: 8.2,
            row: "A".into(),
            section: 1,
            voltage_v: 4.125,
        }];
        assert_eq!(read_flow_csv(&write_flow_csv(&s), "f")?, s);
        let e = read_flow_csv("time_s,row,section,voltage_v\n1,A,0,3\n", "f")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("section"), "{e}");
        Ok(())
    }
}

/// Random FLOW.csv inputs for the reader and the detector (issue 16, item 5):
/// an error naming the file or a result, never a panic. About a second with the
/// default case count; `PROPTEST_CASES=100000 cargo test -p orchard-route fuzz`
/// runs longer.
#[cfg(test)]
mod fuzz {
    use super::*;
    use crate::inline::detect::{DetectConfig, detect};
    use proptest::prelude::*;

    fn cell() -> impl Strategy<Value = String> {
        prop_oneof![
            any::<f64>().prop_map(|x| x.to_string()),
            (0u32..20).prop_map(|x| x.to_string()),
            Just(String::new()),
            Just("nan".to_string()),
            Just("-inf".to_string()),
            Just("\"a,b\"".to_string()),
            "[A-C]{1,2}".prop_map(|s| s),
            "\\PC{0,6}".prop_map(|s| s),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        #[test]
        fn any_text_is_handled(text in "\\PC{0,300}") {
            let _ = read_flow_csv(&text, "flow.csv");
            let _ = read_alarms_csv(&text, "alarms.csv");
            let _ = read_truth_csv(&text, "truth.csv");
        }

        /// Well-formed header, random cells; whatever parses also goes through the detector.
        #[test]
        fn random_rows_are_handled(rows in proptest::collection::vec(proptest::collection::vec(cell(), 4), 0..60)) {
            let mut text = String::from("time_s,row,section,voltage_v\n");
            for r in &rows {
                text += &r.join(",");
                text.push('\n');
            }
            if let Ok(samples) = read_flow_csv(&text, "flow.csv") {
                prop_assert!(samples.iter().all(|s| s.time_s.is_finite() && s.voltage_v.is_finite()));
                let half = samples.len() / 2;
                let r = detect(&samples[..half], &samples[half..], &DetectConfig::default());
                if let Ok(alarms) = r {
                    prop_assert!(alarms.iter().all(|a| (0.0..=1.0).contains(&a.score)));
                }
            }
        }
    }
}
