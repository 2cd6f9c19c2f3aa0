//! A small namespace-aware element tree: SSP files are short, and walking a tree gives
//! better messages ("component `plant`, connector `q1`") than a streaming deserializer,
//! while tolerating any namespace prefix and the annotations the standard lets tools add.

use quick_xml::events::{BytesStart, Event};
use quick_xml::name::ResolveResult;
use quick_xml::NsReader;

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Element {
    /// The namespace URI, if the element is in one.
    pub namespace: Option<String>,
    pub name: String,
    /// Attributes by local name; namespace declarations are left out.
    pub attributes: Vec<(String, String)>,
    /// The local names of the attributes that had a namespace prefix (`xml:lang`, a
    /// tool's own), which belong to vocabularies other than the element's.
    pub prefixed: Vec<String>,
    pub children: Vec<Element>,
}

impl Element {
    pub fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(key, _)| key == name)
            .map(|(_, value)| value.as_str())
    }

    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> {
        self.children.iter().filter(move |c| c.name == name)
    }
}

/// Parses a whole document and returns its root element; the error is a plain message the
/// caller prefixes with the file name.
pub(crate) fn parse(text: &str) -> Result<Element, String> {
    let mut reader = NsReader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut stack: Vec<Element> = Vec::new();
    loop {
        let position = reader.buffer_position();
        let (resolved, event) = reader
            .read_resolved_event()
            .map_err(|e| format!("at byte {position}: {e}"))?;
        let namespace = match resolved {
            ResolveResult::Bound(ns) => Some(String::from_utf8_lossy(ns.as_ref()).into_owned()),
            ResolveResult::Unbound => None,
            ResolveResult::Unknown(prefix) => {
                return Err(format!(
                    "at byte {position}: undeclared namespace prefix `{}`",
                    String::from_utf8_lossy(&prefix)
                ))
            }
        };
        match event {
            Event::Start(start) => stack.push(element(namespace, &start)?),
            Event::Empty(start) => {
                let done = element(namespace, &start)?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(done),
                    None => return Ok(done),
                }
            }
            Event::End(_) => {
                let done = stack
                    .pop()
                    .ok_or_else(|| format!("at byte {position}: unbalanced end tag"))?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(done),
                    None => return Ok(done),
                }
            }
            Event::Eof => return Err("no root element, or the document ends early".into()),
            // Text, comments, processing instructions and the declaration carry nothing
            // SSP 1.0 defines outside annotations.
            _ => {}
        }
    }
}

fn element(namespace: Option<String>, start: &BytesStart) -> Result<Element, String> {
    let name = String::from_utf8_lossy(start.local_name().as_ref()).into_owned();
    let mut attributes = Vec::new();
    let mut prefixed = Vec::new();
    for attribute in start.attributes() {
        let attribute = attribute.map_err(|e| format!("element <{name}>: {e}"))?;
        if attribute.key.as_namespace_binding().is_some() {
            continue;
        }
        // SSP attributes are unqualified; a prefixed one (xml:lang, a tool's own) is
        // known by its local name, which is all the reader asks for.
        let key = String::from_utf8_lossy(attribute.key.local_name().as_ref()).into_owned();
        let value = attribute
            .unescape_value()
            .map_err(|e| format!("element <{name}>, attribute {key}: {e}"))?
            .into_owned();
        if attribute.key.prefix().is_some() {
            prefixed.push(key.clone());
        }
        attributes.push((key, value));
    }
    Ok(Element {
        namespace,
        name,
        attributes,
        prefixed,
        children: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolves_namespaces_whatever_the_prefix() {
        let root = parse(
            r#"<?xml version="1.0"?><a:Root xmlns:a="urn:x" xmlns:b="urn:y" k="1&amp;2">
               <b:Child name="c"/><!-- ignored --><Plain/></a:Root>"#,
        )
        .unwrap();
        assert_eq!(root.namespace.as_deref(), Some("urn:x"));
        assert_eq!(root.attribute("k"), Some("1&2"));
        assert_eq!(
            root.attributes.len(),
            1,
            "xmlns declarations are not attributes"
        );
        let child = root.child("Child").unwrap();
        assert_eq!(child.namespace.as_deref(), Some("urn:y"));
        assert_eq!(child.attribute("name"), Some("c"));
        assert_eq!(root.child("Plain").unwrap().namespace, None);
    }

    #[test]
    fn malformed_documents_are_errors() {
        assert!(parse("<a><b></a>").is_err());
        assert!(parse("").is_err());
        assert!(parse("<x:a/>").is_err());
    }
}
