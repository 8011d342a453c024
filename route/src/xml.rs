//! Small XML helpers over `quick-xml`: a writer of nested elements and a
//! namespace-resolving reader into an element tree, used by the KML and DJI WPML
//! exporters and their read-back checks.
//!
//! # Method
//! The writer emits events through `quick_xml::Writer`, which escapes text and
//! attribute values, so a label with `<`, `&` or a quote stays well formed. The
//! reader runs `quick_xml::NsReader` (which rejects mismatched end tags) and resolves
//! every element to `(namespace URI, local name)`, so checks compare namespaces, not
//! prefixes.

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use quick_xml::name::ResolveResult;
use quick_xml::reader::NsReader;

use crate::Error;

/// Writes an indented XML document.
pub(crate) struct XmlWriter {
    w: Writer<Vec<u8>>,
    file: &'static str,
}

impl XmlWriter {
    /// A document named `file` (for error messages), with the XML declaration.
    pub(crate) fn new(file: &'static str) -> Result<Self, Error> {
        let mut x = Self {
            w: Writer::new_with_indent(Vec::new(), b' ', 2),
            file,
        };
        x.event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
        Ok(x)
    }
    fn event(&mut self, e: Event<'_>) -> Result<(), Error> {
        self.w.write_event(e).map_err(|e| Error::Xml {
            file: self.file.to_string(),
            message: e.to_string(),
        })
    }
    /// Opens `<name attr="value" ...>`.
    pub(crate) fn open(&mut self, name: &str, attrs: &[(&str, &str)]) -> Result<(), Error> {
        let mut s = BytesStart::new(name);
        for &a in attrs {
            s.push_attribute(a);
        }
        self.event(Event::Start(s))
    }
    /// Closes `</name>`.
    pub(crate) fn close(&mut self, name: &str) -> Result<(), Error> {
        self.event(Event::End(BytesEnd::new(name)))
    }
    /// `<name>text</name>` (text escaped).
    pub(crate) fn text(&mut self, name: &str, text: &str) -> Result<(), Error> {
        self.event(Event::Start(BytesStart::new(name)))?;
        self.event(Event::Text(BytesText::new(text)))?;
        self.event(Event::End(BytesEnd::new(name)))
    }
    /// The finished document.
    pub(crate) fn finish(self) -> Result<String, Error> {
        let mut bytes = self.w.into_inner();
        bytes.push(b'\n');
        String::from_utf8(bytes).map_err(|e| Error::Xml {
            file: self.file.to_string(),
            message: e.to_string(),
        })
    }
}

/// One element of a parsed document.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Element {
    /// Namespace URI the element's prefix resolves to (`None`: no namespace).
    pub ns: Option<String>,
    /// Local name (without prefix).
    pub name: String,
    /// Attributes as written (`(qualified name, unescaped value)`), namespace
    /// declarations included.
    pub attrs: Vec<(String, String)>,
    /// Concatenated, unescaped character data directly inside the element, trimmed.
    pub text: String,
    /// Child elements in document order.
    pub children: Vec<Element>,
}

impl Element {
    /// The children named `name` in namespace `ns`.
    pub fn all<'a>(&'a self, ns: &'a str, name: &'a str) -> impl Iterator<Item = &'a Element> {
        self.children
            .iter()
            .filter(move |c| c.name == name && c.ns.as_deref() == Some(ns))
    }
    /// The first child named `name` in namespace `ns`.
    pub fn child(&self, ns: &str, name: &str) -> Option<&Element> {
        self.children
            .iter()
            .find(|c| c.name == name && c.ns.as_deref() == Some(ns))
    }
    /// Text of the first child named `name` in namespace `ns`.
    pub fn child_text<'a>(&'a self, ns: &str, name: &str) -> Option<&'a str> {
        self.child(ns, name).map(|c| c.text.as_str())
    }
    /// Every element of the subtree (this one first), depth first.
    pub fn descendants(&self) -> Vec<&Element> {
        let mut out = vec![self];
        let mut i = 0;
        while i < out.len() {
            let e = out[i];
            out.extend(e.children.iter());
            i += 1;
        }
        out
    }
}

/// Parses a whole document into its root element.
///
/// # Errors
/// [`Error::Parse`] (naming `file`) when the document is not well-formed XML, uses an
/// undeclared namespace prefix, or has no or several root elements.
pub fn parse(text: &str, file: &str) -> Result<Element, Error> {
    let err = |m: String| Error::Parse {
        file: file.to_string(),
        message: m,
    };
    let mut reader = NsReader::from_str(text);
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let (res, ev) = reader
            .read_resolved_event()
            .map_err(|e| err(format!("not well-formed XML: {e}")))?;
        let ns = match res {
            ResolveResult::Bound(n) => Some(n.into_inner().to_string()),
            ResolveResult::Unbound => None,
            ResolveResult::Unknown(p) => {
                return Err(err(format!("undeclared namespace prefix {p:?}")));
            }
        };
        match ev {
            Event::Start(ref s) | Event::Empty(ref s) => {
                let mut el = Element {
                    ns,
                    name: s.local_name().as_ref().to_string(),
                    ..Element::default()
                };
                for a in s.attributes() {
                    let a = a.map_err(|e| err(format!("bad attribute: {e}")))?;
                    let v = a
                        .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                        .map_err(|e| err(format!("bad attribute value: {e}")))?;
                    el.attrs.push((a.key.as_ref().to_string(), v.into_owned()));
                }
                stack.push(el);
                if matches!(ev, Event::Empty(_)) {
                    close(&mut stack, &mut root, &err)?;
                }
            }
            Event::End(_) => close(&mut stack, &mut root, &err)?,
            Event::Text(t) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(&t.xml10_content());
                } else if !t.xml10_content().trim().is_empty() {
                    return Err(err("text outside the root element".into()));
                }
            }
            Event::CData(c) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(&c.into_inner());
                }
            }
            Event::GeneralRef(r) => {
                let ch = orchard_formats::kml_check::resolve_general_ref(&r).map_err(err)?;
                if let (Some(top), Some(c)) = (stack.last_mut(), ch) {
                    top.text.push(c);
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if !stack.is_empty() {
        return Err(err(format!(
            "unclosed element <{}>",
            stack[stack.len() - 1].name
        )));
    }
    root.ok_or_else(|| err("no root element".into()))
}

fn close(
    stack: &mut Vec<Element>,
    root: &mut Option<Element>,
    err: &dyn Fn(String) -> Error,
) -> Result<(), Error> {
    let Some(mut el) = stack.pop() else {
        return Err(err("end tag without a start tag".into()));
    };
    el.text = el.text.trim().to_string();
    match stack.last_mut() {
        Some(parent) => parent.children.push(el),
        None => {
            if root.is_some() {
                return Err(err("more than one root element".into()));
            }
            *root = Some(el);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_escapes_and_namespaces() -> Result<(), Error> {
        let mut w = XmlWriter::new("t.xml")?;
        w.open("kml", &[("xmlns", "urn:a"), ("xmlns:p", "urn:b")])?;
        w.text("name", "A\"1 é <&>")?;
        w.open("p:x", &[("k", "v\"")])?;
        w.text("p:y", "1")?;
        w.close("p:x")?;
        w.close("kml")?;
        let text = w.finish()?;
        let root = parse(&text, "t.xml")?;
        assert_eq!(
            (root.ns.as_deref(), root.name.as_str()),
            (Some("urn:a"), "kml")
        );
        assert_eq!(root.child_text("urn:a", "name"), Some("A\"1 é <&>"));
        let x = root.child("urn:b", "x").ok_or(Error::Plot("x".into()))?;
        assert_eq!(x.attrs, [("k".to_string(), "v\"".to_string())]);
        assert_eq!(x.child_text("urn:b", "y"), Some("1"));
        Ok(())
    }

    #[test]
    fn ill_formed_documents_are_refused() {
        for bad in [
            "<a><b></a></b>",
            "<a>",
            "<a/><b/>",
            "<p:a/>",
            "<a>&nope;</a>",
            "",
        ] {
            assert!(parse(bad, "t").is_err(), "{bad:?} accepted");
        }
        assert!(parse("<a><b/>x</a>", "t").is_ok());
    }
}
