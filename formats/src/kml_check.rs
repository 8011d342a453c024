//! A structural check of KML documents against the OGC KML 2.2 schema
//! (OGC 07-147r2, `ogckml22.xsd`), for the elements orchard writes: the sortie
//! KML of the route planner and `faults.kml` of the report. Tests of both
//! writers run their output through [`check_kml`].
//!
//! # Method
//! The document is read with `quick_xml::NsReader`, which rejects ill-formed XML
//! (mismatched end tags, undeclared prefixes) and resolves every element to its
//! namespace URI, so the check compares namespaces, not prefixes. A stack of
//! open elements follows the document; for each parent the schema's child
//! sequence (the `xsd:sequence` of its type, flattened through the type's base
//! types: a Placemark's Feature fields `name` .. `ExtendedData`, then its
//! Geometry) gives every allowed child a position, and children must come in
//! non-decreasing position, with only the schema's unbounded elements (`Style`,
//! `Placemark`, `Data`, ...) repeated. Leaf values are checked against their
//! schema types: `altitudeMode` from its enumeration, `color` as `aabbggrr`
//! hex, booleans, doubles, and `coordinates` as whitespace-separated
//! `lon,lat[,alt]` tuples with lon in [-180, 180] and lat in [-90, 90] (a Point
//! has one tuple, a LineString at least two). A local `styleUrl` (`#id`) must
//! name a `Style` of the document, and every Placemark holds one geometry.
//!
//! This is not a full XSD validator: an element orchard does not write is
//! refused as unknown rather than checked, which keeps the table short and
//! makes the check strict for what is written.
//!
//! ```
//! use orchard_formats::kml_check::check_kml;
//! let doc = r#"<kml xmlns="http://www.opengis.net/kml/2.2"><Document><name>x</name>
//!   <Placemark><name>p</name><Point><coordinates>-120.5,36.75</coordinates></Point></Placemark>
//!   </Document></kml>"#;
//! let summary = check_kml(doc)?;
//! assert_eq!(summary.placemarks[0].coordinates, vec![vec![-120.5, 36.75]]);
//! // `name` after the geometry breaks the schema's order.
//! let bad = doc.replace("<name>p</name><Point><coordinates>-120.5,36.75</coordinates></Point>",
//!     "<Point><coordinates>-120.5,36.75</coordinates></Point><name>p</name>");
//! assert!(check_kml(&bad).is_err());
//! # Ok::<(), orchard_formats::kml_check::KmlError>(())
//! ```

use quick_xml::events::Event;
use quick_xml::name::ResolveResult;
use quick_xml::reader::NsReader;

/// The OGC KML 2.2 namespace.
pub const KML_NS: &str = "http://www.opengis.net/kml/2.2";

/// Why a document is not valid KML 2.2 (as far as [`check_kml`] checks).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("KML 2.2: {message}")]
pub struct KmlError {
    /// What is wrong, naming the element.
    pub message: String,
}

/// One Placemark of a checked document.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct KmlPlacemark {
    /// The Placemark's `name`, when given.
    pub name: Option<String>,
    /// Its `description`, when given.
    pub description: Option<String>,
    /// Its `styleUrl`, when given.
    pub style_url: Option<String>,
    /// The geometry's kind: `"Point"` or `"LineString"`.
    pub geometry: String,
    /// The geometry's coordinate tuples (`[lon, lat]` or `[lon, lat, alt]`).
    pub coordinates: Vec<Vec<f64>>,
    /// `ExtendedData` `Data` entries as `(name, value)`.
    pub data: Vec<(String, String)>,
}

/// What a valid document holds, for tests to compare with what was written.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct KmlSummary {
    /// The Document's `name`, when given.
    pub document_name: Option<String>,
    /// The `id`s of the document's `Style` elements, in document order.
    pub style_ids: Vec<String>,
    /// The Placemarks, in document order.
    pub placemarks: Vec<KmlPlacemark>,
}

/// How a leaf element's text is checked.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Leaf {
    /// Any text.
    Text,
    /// `xsd:boolean`.
    Bool,
    /// `xsd:double`.
    Double,
    /// `kml:colorType`: eight hex digits, `aabbggrr`.
    Color,
    /// `kml:altitudeModeEnumType`.
    AltitudeMode,
    /// `kml:coordinatesType`.
    Coordinates,
}

/// What an element may hold.
#[derive(Debug, Clone, Copy)]
enum Content {
    /// Text of this type, no children.
    Leaf(Leaf),
    /// Children in this order; `true` marks the ones that may repeat.
    Seq(&'static [(&'static str, bool)]),
}

/// The Feature fields of `kml:AbstractFeatureType` orchard uses, in schema order.
macro_rules! feature_fields {
    ($($tail:tt)*) => {
        &[
            ("name", false),
            ("visibility", false),
            ("open", false),
            ("description", false),
            ("TimeStamp", false),
            ("styleUrl", false),
            ("Style", true),
            ("ExtendedData", false),
            $($tail)*
        ]
    };
}

/// The schema's content model of every element orchard writes.
fn content(name: &str) -> Option<Content> {
    use Content::{Leaf as L, Seq};
    Some(match name {
        "kml" => Seq(&[("Document", false)]),
        "Document" => Seq(feature_fields![("Placemark", true), ("Folder", true)]),
        "Folder" => Seq(feature_fields![("Placemark", true), ("Folder", true)]),
        "Placemark" => Seq(feature_fields![("Point", false), ("LineString", false)]),
        "Style" => Seq(&[
            ("IconStyle", false),
            ("LabelStyle", false),
            ("LineStyle", false),
        ]),
        "IconStyle" => Seq(&[("color", false), ("scale", false), ("Icon", false)]),
        "LabelStyle" => Seq(&[("color", false), ("scale", false)]),
        "LineStyle" => Seq(&[("color", false), ("width", false)]),
        "Icon" => Seq(&[("href", false)]),
        "ExtendedData" => Seq(&[("Data", true)]),
        "Data" => Seq(&[("displayName", false), ("value", false)]),
        "TimeStamp" => Seq(&[("when", false)]),
        "Point" => Seq(&[
            ("extrude", false),
            ("altitudeMode", false),
            ("coordinates", false),
        ]),
        "LineString" => Seq(&[
            ("extrude", false),
            ("tessellate", false),
            ("altitudeMode", false),
            ("coordinates", false),
        ]),
        "name" | "description" | "styleUrl" | "href" | "displayName" | "value" | "when" => {
            L(Leaf::Text)
        }
        "visibility" | "open" | "extrude" | "tessellate" => L(Leaf::Bool),
        "scale" | "width" => L(Leaf::Double),
        "color" => L(Leaf::Color),
        "altitudeMode" => L(Leaf::AltitudeMode),
        "coordinates" => L(Leaf::Coordinates),
        _ => return None,
    })
}

fn fail<T>(message: String) -> Result<T, KmlError> {
    Err(KmlError { message })
}

/// Parses `lon,lat[,alt]` tuples.
fn parse_coordinates(text: &str) -> Result<Vec<Vec<f64>>, KmlError> {
    let mut out = Vec::new();
    for t in text.split_whitespace() {
        let v: Vec<f64> = t
            .split(',')
            .map(|x| x.parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| KmlError {
                message: format!("coordinates tuple {t:?} is not numbers"),
            })?;
        if !(2..=3).contains(&v.len()) {
            return fail(format!("coordinates tuple {t:?} is not lon,lat[,alt]"));
        }
        if !(-180.0..=180.0).contains(&v[0]) || !(-90.0..=90.0).contains(&v[1]) {
            return fail(format!(
                "coordinates tuple {t:?}: lon must be in [-180, 180] and lat in [-90, 90]"
            ));
        }
        out.push(v);
    }
    Ok(out)
}

fn check_leaf(name: &str, leaf: Leaf, text: &str) -> Result<(), KmlError> {
    let ok = match leaf {
        Leaf::Text | Leaf::Coordinates => true,
        Leaf::Bool => ["0", "1", "true", "false"].contains(&text),
        Leaf::Double => text.parse::<f64>().is_ok_and(f64::is_finite),
        Leaf::Color => text.len() == 8 && text.bytes().all(|b| b.is_ascii_hexdigit()),
        Leaf::AltitudeMode => ["clampToGround", "relativeToGround", "absolute"].contains(&text),
    };
    if ok {
        Ok(())
    } else {
        fail(format!("<{name}> has the invalid value {text:?}"))
    }
}

/// An open element on the stack.
struct Open {
    name: String,
    content: Content,
    /// Position of the last child in the parent's sequence.
    last: Option<usize>,
    text: String,
    id: Option<String>,
    data_name: Option<String>,
    geometries: usize,
}

/// Checks `text` as an OGC KML 2.2 document (see the module docs for what is
/// checked) and returns what it holds.
///
/// # Errors
/// [`KmlError`] naming the first problem: ill-formed XML, a root that is not
/// `{KML 2.2}kml` holding one `Document`, an element outside the KML 2.2
/// namespace or unknown to the table, children out of the schema's order or
/// repeated where the schema allows one, an invalid leaf value, a Placemark
/// without exactly one geometry, or a local `styleUrl` naming no Style.
pub fn check_kml(text: &str) -> Result<KmlSummary, KmlError> {
    let mut reader = NsReader::from_str(text);
    let mut stack: Vec<Open> = Vec::new();
    let mut summary = KmlSummary::default();
    let mut placemark: Option<KmlPlacemark> = None;
    let mut seen_root = false;
    loop {
        let (res, ev) = reader.read_resolved_event().map_err(|e| KmlError {
            message: format!("not well-formed XML: {e}"),
        })?;
        let ns = match res {
            ResolveResult::Bound(n) => Some(n.into_inner().to_string()),
            ResolveResult::Unbound => None,
            ResolveResult::Unknown(p) => {
                return fail(format!("undeclared namespace prefix {p:?}"));
            }
        };
        match ev {
            Event::Start(ref s) | Event::Empty(ref s) => {
                let name = s.local_name().as_ref().to_string();
                if ns.as_deref() != Some(KML_NS) {
                    return fail(format!("<{name}> is not in the KML 2.2 namespace"));
                }
                let Some(c) = content(&name) else {
                    return fail(format!("<{name}> is not a KML 2.2 element orchard writes"));
                };
                match stack.last_mut() {
                    None if seen_root => return fail("more than one root element".into()),
                    None if name != "kml" => {
                        return fail(format!("the root element is <{name}>, not <kml>"));
                    }
                    None => seen_root = true,
                    Some(parent) => {
                        let Content::Seq(seq) = parent.content else {
                            return fail(format!("<{}> may not hold <{name}>", parent.name));
                        };
                        let Some(pos) = seq.iter().position(|(n, _)| *n == name) else {
                            return fail(format!("<{}> may not hold <{name}>", parent.name));
                        };
                        if let Some(last) = parent.last {
                            if pos < last {
                                return fail(format!(
                                    "<{name}> after <{}> in <{}> (schema order)",
                                    seq[last].0, parent.name
                                ));
                            }
                            if pos == last && !seq[pos].1 {
                                return fail(format!(
                                    "<{}> holds more than one <{name}>",
                                    parent.name
                                ));
                            }
                        }
                        parent.last = Some(pos);
                        if matches!(name.as_str(), "Point" | "LineString") {
                            parent.geometries += 1;
                        }
                    }
                }
                let mut open = Open {
                    name: name.clone(),
                    content: c,
                    last: None,
                    text: String::new(),
                    id: None,
                    data_name: None,
                    geometries: 0,
                };
                for a in s.attributes() {
                    let a = a.map_err(|e| KmlError {
                        message: format!("<{name}>: bad attribute: {e}"),
                    })?;
                    let v = a
                        .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                        .map_err(|e| KmlError {
                            message: format!("<{name}>: bad attribute value: {e}"),
                        })?
                        .into_owned();
                    match a.key.as_ref() {
                        "id" => open.id = Some(v),
                        "name" => open.data_name = Some(v),
                        _ => {}
                    }
                }
                if name == "Placemark" {
                    placemark = Some(KmlPlacemark::default());
                }
                if name == "Data" && open.data_name.is_none() {
                    return fail("<Data> without its name attribute".into());
                }
                stack.push(open);
                if matches!(ev, Event::Empty(_)) {
                    close(&mut stack, &mut summary, &mut placemark)?;
                }
            }
            Event::End(_) => close(&mut stack, &mut summary, &mut placemark)?,
            Event::Text(t) => {
                push_text(&mut stack, &t.xml10_content())?;
            }
            Event::CData(c) => {
                push_text(&mut stack, &c.into_inner())?;
            }
            Event::GeneralRef(r) => {
                let ch = match resolve_general_ref(&r) {
                    Ok(c) => c,
                    Err(message) => return fail(message),
                };
                if let Some(c) = ch {
                    push_text(&mut stack, &c.to_string())?;
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if let Some(open) = stack.last() {
        return fail(format!("unclosed element <{}>", open.name));
    }
    if !seen_root {
        return fail("no root element".into());
    }
    for p in &summary.placemarks {
        if let Some(id) = p.style_url.as_deref().and_then(|u| u.strip_prefix('#'))
            && !summary.style_ids.iter().any(|s| s == id)
        {
            return fail(format!("styleUrl #{id} names no Style of the document"));
        }
    }
    Ok(summary)
}

fn push_text(stack: &mut [Open], t: &str) -> Result<(), KmlError> {
    match stack.last_mut() {
        Some(top) => {
            if matches!(top.content, Content::Seq(_)) && !t.trim().is_empty() {
                return fail(format!("<{}> holds text {:?}", top.name, t.trim()));
            }
            top.text.push_str(t);
            Ok(())
        }
        None if t.trim().is_empty() => Ok(()),
        None => fail("text outside the root element".into()),
    }
}

fn close(
    stack: &mut Vec<Open>,
    summary: &mut KmlSummary,
    placemark: &mut Option<KmlPlacemark>,
) -> Result<(), KmlError> {
    let Some(open) = stack.pop() else {
        return fail("end tag without a start tag".into());
    };
    let text = open.text.trim();
    if let Content::Leaf(leaf) = open.content {
        check_leaf(&open.name, leaf, text)?;
    }
    let parent = stack.last().map(|p| p.name.as_str());
    match open.name.as_str() {
        "kml" if open.last.is_none() => return fail("<kml> holds no <Document>".into()),
        "name" if parent == Some("Document") => summary.document_name = Some(text.to_string()),
        "Style" => summary.style_ids.push(open.id.clone().unwrap_or_default()),
        "Placemark" => {
            if open.geometries != 1 {
                return fail(format!(
                    "a Placemark holds {} geometries, not one",
                    open.geometries
                ));
            }
            summary.placemarks.extend(placemark.take());
        }
        _ => {}
    }
    if let Some(p) = placemark.as_mut() {
        match (open.name.as_str(), parent) {
            ("name", Some("Placemark")) => p.name = Some(text.to_string()),
            ("description", Some("Placemark")) => p.description = Some(text.to_string()),
            ("styleUrl", Some("Placemark")) => p.style_url = Some(text.to_string()),
            ("value", Some("Data")) => {
                // The Data element is the parent; its name was checked on open.
                let key = stack
                    .last()
                    .and_then(|d| d.data_name.clone())
                    .unwrap_or_default();
                p.data.push((key, text.to_string()));
            }
            ("coordinates", Some(g @ ("Point" | "LineString"))) => {
                let tuples = parse_coordinates(text)?;
                let enough = if g == "Point" {
                    tuples.len() == 1
                } else {
                    tuples.len() >= 2
                };
                if !enough {
                    return fail(format!("a {g} with {} coordinate tuples", tuples.len()));
                }
                p.geometry = g.to_string();
                p.coordinates = tuples;
            }
            _ => {}
        }
    } else if open.name == "coordinates" {
        parse_coordinates(text)?;
    }
    Ok(())
}

/// The character an XML general reference stands for: a character reference
/// (`&#38;`, `&#x26;`) or one of XML 1.0's five predefined entities (`&amp;`
/// and so on); `Ok(None)` when a character reference names no character.
/// quick-xml reports references as events and leaves them to the reader.
///
/// ```
/// let mut r = quick_xml::Reader::from_str("<a>&amp;&#x3C;</a>");
/// let mut out = String::new();
/// loop {
///     match r.read_event()? {
///         quick_xml::events::Event::GeneralRef(g) => {
///             out.extend(orchard_formats::kml_check::resolve_general_ref(&g)?)
///         }
///         quick_xml::events::Event::Eof => break,
///         _ => {}
///     }
/// }
/// assert_eq!(out, "&<");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// A message naming a bad character reference or an undefined entity.
pub fn resolve_general_ref(r: &quick_xml::events::BytesRef<'_>) -> Result<Option<char>, String> {
    if r.is_char_ref() {
        return r
            .resolve_char_ref()
            .map_err(|e| format!("bad character reference: {e}"));
    }
    match r.xml10_content().as_ref() {
        "amp" => Ok(Some('&')),
        "lt" => Ok(Some('<')),
        "gt" => Ok(Some('>')),
        "quot" => Ok(Some('"')),
        "apos" => Ok(Some('\'')),
        other => Err(format!("undefined entity &{other};")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(body: &str) -> String {
        format!(
            r##"<?xml version="1.0" encoding="UTF-8"?><kml xmlns="{KML_NS}"><Document><name>d</name><Style id="s"><IconStyle><color>ff2828c6</color><scale>1.2</scale></IconStyle></Style>{body}</Document></kml>"##
        )
    }

    const GOOD: &str = r##"<Placemark><name>A&lt;1&gt;</name><description>d</description><styleUrl>#s</styleUrl><ExtendedData><Data name="row"><value>A</value></Data><Data name="score"><value>0.9</value></Data></ExtendedData><Point><coordinates>-120.5,36.7,0</coordinates></Point></Placemark>"##;

    #[test]
    fn a_valid_document_is_summarised() -> Result<(), KmlError> {
        let s = check_kml(&doc(GOOD))?;
        assert_eq!(s.document_name.as_deref(), Some("d"));
        assert_eq!(s.style_ids, ["s"]);
        assert_eq!(s.placemarks.len(), 1);
        let p = &s.placemarks[0];
        assert_eq!(p.name.as_deref(), Some("A<1>"));
        assert_eq!(p.style_url.as_deref(), Some("#s"));
        assert_eq!(p.geometry, "Point");
        assert_eq!(p.coordinates, vec![vec![-120.5, 36.7, 0.0]]);
        assert_eq!(
            p.data,
            [
                ("row".to_string(), "A".to_string()),
                ("score".into(), "0.9".into())
            ]
        );
        // Prefixed KML is the same document.
        let prefixed = doc(GOOD)
            .replace(
                &format!("xmlns=\"{KML_NS}\""),
                &format!("xmlns:k=\"{KML_NS}\""),
            )
            .replace("</", "</k:")
            .replace('<', "<k:")
            .replace("<k:/k:", "</k:")
            .replace("<k:?xml", "<?xml");
        assert_eq!(check_kml(&prefixed)?, s);
        Ok(())
    }

    #[test]
    fn schema_violations_are_refused() {
        let point = "<Point><coordinates>-120.5,36.7</coordinates></Point>";
        // Each bad body with a word its refusal must name.
        let cases: Vec<(String, &str)> = vec![
            // Order: the name after the geometry, styleUrl before description.
            (format!("<Placemark>{point}<name>x</name></Placemark>"), "schema order"),
            (
                format!("<Placemark><styleUrl>#s</styleUrl><description>d</description>{point}</Placemark>"),
                "schema order",
            ),
            // Two names, two geometries, no geometry.
            (format!("<Placemark><name>a</name><name>b</name>{point}</Placemark>"), "more than one <name>"),
            (format!("<Placemark>{point}{point}</Placemark>"), "more than one <Point>"),
            ("<Placemark><name>a</name></Placemark>".into(), "0 geometries"),
            // Coordinates: lat,lon swapped out of range, one number, not numbers, empty.
            ("<Placemark><Point><coordinates>36.7,-120.5</coordinates></Point></Placemark>".into(), "lat in [-90, 90]"),
            ("<Placemark><Point><coordinates>-120.5</coordinates></Point></Placemark>".into(), "not lon,lat"),
            ("<Placemark><Point><coordinates>a,b</coordinates></Point></Placemark>".into(), "not numbers"),
            ("<Placemark><Point><coordinates> </coordinates></Point></Placemark>".into(), "0 coordinate tuples"),
            (
                "<Placemark><LineString><coordinates>1,2</coordinates></LineString></Placemark>".into(),
                "1 coordinate tuples",
            ),
            // Values.
            (
                "<Placemark><Point><altitudeMode>ground</altitudeMode><coordinates>1,2</coordinates></Point></Placemark>".into(),
                "<altitudeMode> has the invalid value",
            ),
            (
                format!("<Style id=\"t\"><IconStyle><color>red</color></IconStyle></Style><Placemark>{point}</Placemark>"),
                "<color> has the invalid value",
            ),
            // A styleUrl naming no Style, Data without a name, an unknown element.
            (format!("<Placemark><styleUrl>#nope</styleUrl>{point}</Placemark>"), "#nope names no Style"),
            (
                format!("<Placemark><ExtendedData><Data><value>1</value></Data></ExtendedData>{point}</Placemark>"),
                "without its name",
            ),
            (format!("<Placemark><foo/>{point}</Placemark>"), "<foo> is not a KML 2.2 element"),
            // A Style after the Placemarks of the Document.
            (format!("<Placemark>{point}</Placemark><Style id=\"u\"/>"), "<Style> after <Placemark>"),
            // Text where elements belong.
            (format!("<Placemark>stray{point}</Placemark>"), "holds text"),
        ];
        for (body, why) in &cases {
            match check_kml(&doc(body)) {
                Ok(_) => panic!("accepted: {body}"),
                Err(e) => assert!(e.message.contains(why), "{body}: {e} (expected {why:?})"),
            }
        }
        assert!(check_kml(&doc(GOOD)).is_ok());
        // Wrong namespace, wrong root, ill-formed, two roots.
        for bad in [
            doc(GOOD).replace(KML_NS, "http://earth.google.com/kml/2.1"),
            format!("<Document xmlns=\"{KML_NS}\"/>"),
            doc(GOOD).replace("</Document>", ""),
            format!("<kml xmlns=\"{KML_NS}\"><Document/></kml><kml xmlns=\"{KML_NS}\"/>"),
            format!("<kml xmlns=\"{KML_NS}\"/>"),
            String::new(),
        ] {
            assert!(check_kml(&bad).is_err(), "accepted: {bad}");
        }
    }
}
