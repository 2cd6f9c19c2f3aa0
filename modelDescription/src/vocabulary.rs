//! The element and attribute names the FMI 2.0 and 3.0 schemas allow in a
//! `modelDescription.xml`, element by element, for `cosim validate`: a misspelled attribute
//! (`causalty="output"`) is read as absent by the description's reader, which changes the model
//! without a word, and an element in the wrong place is skipped the same way. This checks
//! names only; the values and the rules between them are `problems`' business.
//!
//! Not checked: prefixed attributes (`xmlns:xsi`, `xsi:noNamespaceSchemaLocation`), and the
//! content of the annotation elements, which the schemas leave to the tools.

use quick_xml::events::{BytesStart, Event};

/// What one element may hold: its attributes and its child elements.
struct Element {
    name: &'static str,
    /// In groups, so that elements that share most of their attributes share the lists.
    attributes: &'static [&'static [&'static str]],
    children: &'static [&'static str],
}

/// An element whose content is free (vendor annotations): not looked into.
const FREE: &[&str] = &["VendorAnnotations", "Annotations", "Tool", "Annotation"];

const FMI2_INTERFACE: &[&str] = &[
    "modelIdentifier",
    "needsExecutionTool",
    "canBeInstantiatedOnlyOncePerProcess",
    "canNotUseMemoryManagementFunctions",
    "canGetAndSetFMUstate",
    "canSerializeFMUstate",
    "providesDirectionalDerivative",
    // ModelExchange
    "completedIntegratorStepNotNeeded",
    // CoSimulation (the standard's own spelling of "asynchronously")
    "canHandleVariableCommunicationStepSize",
    "canInterpolateInputs",
    "maxOutputDerivativeOrder",
    "canRunAsynchronuously",
];

const FMI2_REAL: &[&str] = &[
    "declaredType",
    "quantity",
    "unit",
    "displayUnit",
    "relativeQuantity",
    "min",
    "max",
    "nominal",
    "unbounded",
    "start",
    "derivative",
    "reinit",
];

const FMI2: &[Element] = &[
    Element {
        name: "fmiModelDescription",
        attributes: &[&[
            "fmiVersion",
            "modelName",
            "guid",
            "description",
            "author",
            "version",
            "copyright",
            "license",
            "generationTool",
            "generationDateAndTime",
            "variableNamingConvention",
            "numberOfEventIndicators",
        ]],
        children: &[
            "ModelExchange",
            "CoSimulation",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "VendorAnnotations",
            "ModelVariables",
            "ModelStructure",
        ],
    },
    Element {
        name: "ModelExchange",
        attributes: &[FMI2_INTERFACE],
        children: &["SourceFiles"],
    },
    Element {
        name: "CoSimulation",
        attributes: &[FMI2_INTERFACE],
        children: &["SourceFiles"],
    },
    Element {
        name: "SourceFiles",
        attributes: &[&[]],
        children: &["File"],
    },
    Element {
        name: "File",
        attributes: &[&["name"]],
        children: &[],
    },
    Element {
        name: "UnitDefinitions",
        attributes: &[&[]],
        children: &["Unit"],
    },
    Element {
        name: "Unit",
        attributes: &[&["name"]],
        children: &["BaseUnit", "DisplayUnit"],
    },
    Element {
        name: "BaseUnit",
        attributes: &[BASE_UNIT],
        children: &[],
    },
    Element {
        name: "DisplayUnit",
        attributes: &[&["name", "factor", "offset"]],
        children: &[],
    },
    Element {
        name: "TypeDefinitions",
        attributes: &[&[]],
        children: &["SimpleType"],
    },
    Element {
        name: "SimpleType",
        attributes: &[NAMED],
        children: &["Real", "Integer", "Boolean", "String", "Enumeration"],
    },
    Element {
        name: "Item",
        attributes: &[ITEM],
        children: &[],
    },
    Element {
        name: "LogCategories",
        attributes: &[&[]],
        children: &["Category"],
    },
    Element {
        name: "Category",
        attributes: &[NAMED],
        children: &[],
    },
    Element {
        name: "DefaultExperiment",
        attributes: &[DEFAULT_EXPERIMENT],
        children: &[],
    },
    Element {
        name: "ModelVariables",
        attributes: &[&[]],
        children: &["ScalarVariable"],
    },
    Element {
        name: "ScalarVariable",
        attributes: &[&[
            "name",
            "valueReference",
            "description",
            "causality",
            "variability",
            "initial",
            "canHandleMultipleSetPerTimeInstant",
        ]],
        children: &[
            "Real",
            "Integer",
            "Boolean",
            "String",
            "Enumeration",
            "Annotations",
        ],
    },
    Element {
        name: "ModelStructure",
        attributes: &[&[]],
        children: &["Outputs", "Derivatives", "InitialUnknowns"],
    },
    Element {
        name: "Outputs",
        attributes: &[&[]],
        children: &["Unknown"],
    },
    Element {
        name: "Derivatives",
        attributes: &[&[]],
        children: &["Unknown"],
    },
    Element {
        name: "InitialUnknowns",
        attributes: &[&[]],
        children: &["Unknown"],
    },
    Element {
        name: "Unknown",
        attributes: &[&["index", "dependencies", "dependenciesKind"]],
        children: &[],
    },
];

/// The type elements of FMI 2.0, whose attributes depend on where they stand: under a
/// SimpleType they declare a type, under a ScalarVariable they use one.
fn fmi2_type_attributes(element: &str, parent: &str) -> Option<&'static [&'static str]> {
    let in_variable = parent == "ScalarVariable";
    Some(match (element, in_variable) {
        ("Real", true) => FMI2_REAL,
        ("Real", false) => &[
            "quantity",
            "unit",
            "displayUnit",
            "relativeQuantity",
            "min",
            "max",
            "nominal",
            "unbounded",
        ],
        ("Integer", true) => &["declaredType", "quantity", "min", "max", "start"],
        ("Integer", false) => &["quantity", "min", "max"],
        ("Boolean" | "String", true) => &["declaredType", "start"],
        ("Boolean" | "String", false) => &[],
        ("Enumeration", true) => &["declaredType", "quantity", "min", "max", "start"],
        ("Enumeration", false) => &["quantity"],
        _ => return None,
    })
}

const FMI3_INTERFACE: &[&str] = &[
    "modelIdentifier",
    "needsExecutionTool",
    "canBeInstantiatedOnlyOncePerProcess",
    "canGetAndSetFMUState",
    "canSerializeFMUState",
    "providesDirectionalDerivatives",
    "providesAdjointDerivatives",
    "providesPerElementDependencies",
];

const FMI3_MODEL_EXCHANGE: &[&str] = &[
    "needsCompletedIntegratorStep",
    "providesEvaluateDiscreteStates",
];

const FMI3_CO_SIMULATION: &[&str] = &[
    "canHandleVariableCommunicationStepSize",
    "fixedInternalStepSize",
    "maxOutputDerivativeOrder",
    "recommendedIntermediateInputSmoothness",
    "providesIntermediateUpdate",
    "mightReturnEarlyFromDoStep",
    "canReturnEarlyAfterIntermediateUpdate",
    "hasEventMode",
    "providesEvaluateDiscreteStates",
];

const BASE_UNIT: &[&str] = &[
    "kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset",
];
const DEFAULT_EXPERIMENT: &[&str] = &["startTime", "stopTime", "tolerance", "stepSize"];
const NAMED: &[&str] = &["name", "description"];
const ITEM: &[&str] = &["name", "value", "description"];

/// Every FMI 3.0 variable's attributes.
const FMI3_VARIABLE: &[&str] = &[
    "name",
    "valueReference",
    "description",
    "causality",
    "variability",
    "canHandleMultipleSetPerTimeInstant",
    "intermediateUpdate",
    "previous",
    "clocks",
    "declaredType",
    "initial",
];

const FMI3_FLOAT_TYPE: &[&str] = &[
    "quantity",
    "unit",
    "displayUnit",
    "relativeQuantity",
    "unbounded",
    "min",
    "max",
    "nominal",
];

const FMI3_CLOCK: &[&str] = &[
    "canBeDeactivated",
    "priority",
    "intervalVariability",
    "intervalDecimal",
    "shiftDecimal",
    "supportsFraction",
    "resolution",
    "intervalCounter",
    "shiftCounter",
];

const FMI3_FLOATS: [&str; 2] = ["Float32", "Float64"];
const FMI3_INTEGERS: [&str; 8] = [
    "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
];

const FMI3: &[Element] = &[
    Element {
        name: "fmiModelDescription",
        attributes: &[&[
            "fmiVersion",
            "modelName",
            "instantiationToken",
            "description",
            "author",
            "version",
            "copyright",
            "license",
            "generationTool",
            "generationDateAndTime",
            "variableNamingConvention",
        ]],
        children: &[
            "ModelExchange",
            "CoSimulation",
            "ScheduledExecution",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "ModelVariables",
            "ModelStructure",
            "Annotations",
        ],
    },
    Element {
        name: "ModelExchange",
        attributes: &[FMI3_INTERFACE, FMI3_MODEL_EXCHANGE],
        children: &["Annotations"],
    },
    Element {
        name: "CoSimulation",
        attributes: &[FMI3_INTERFACE, FMI3_CO_SIMULATION],
        children: &["Annotations"],
    },
    Element {
        name: "ScheduledExecution",
        attributes: &[FMI3_INTERFACE],
        children: &["Annotations"],
    },
    Element {
        name: "UnitDefinitions",
        attributes: &[&[]],
        children: &["Unit"],
    },
    Element {
        name: "Unit",
        attributes: &[&["name"]],
        children: &["BaseUnit", "DisplayUnit", "Annotations"],
    },
    Element {
        name: "BaseUnit",
        attributes: &[BASE_UNIT],
        children: &[],
    },
    Element {
        name: "DisplayUnit",
        attributes: &[&["name", "factor", "offset", "inverse"]],
        children: &["Annotations"],
    },
    Element {
        name: "TypeDefinitions",
        attributes: &[&[]],
        children: &[
            "Float32Type",
            "Float64Type",
            "Int8Type",
            "UInt8Type",
            "Int16Type",
            "UInt16Type",
            "Int32Type",
            "UInt32Type",
            "Int64Type",
            "UInt64Type",
            "BooleanType",
            "StringType",
            "BinaryType",
            "EnumerationType",
            "ClockType",
        ],
    },
    Element {
        name: "Item",
        attributes: &[ITEM],
        children: &["Annotations"],
    },
    Element {
        name: "LogCategories",
        attributes: &[&[]],
        children: &["Category"],
    },
    Element {
        name: "Category",
        attributes: &[NAMED],
        children: &["Annotations"],
    },
    Element {
        name: "DefaultExperiment",
        attributes: &[DEFAULT_EXPERIMENT],
        children: &["Annotations"],
    },
    Element {
        name: "ModelVariables",
        attributes: &[&[]],
        children: &[
            "Float32",
            "Float64",
            "Int8",
            "UInt8",
            "Int16",
            "UInt16",
            "Int32",
            "UInt32",
            "Int64",
            "UInt64",
            "Boolean",
            "String",
            "Binary",
            "Enumeration",
            "Clock",
        ],
    },
    Element {
        name: "Dimension",
        attributes: &[&["start", "valueReference"]],
        children: &[],
    },
    Element {
        name: "Alias",
        attributes: &[&["name", "description", "displayUnit"]],
        children: &[],
    },
    Element {
        name: "Start",
        attributes: &[&["value"]],
        children: &[],
    },
    Element {
        name: "ModelStructure",
        attributes: &[&[]],
        children: &[
            "Output",
            "ContinuousStateDerivative",
            "ClockedState",
            "InitialUnknown",
            "EventIndicator",
        ],
    },
];

const FMI3_UNKNOWN: &[&str] = &["valueReference", "dependencies", "dependenciesKind"];
const FMI3_UNKNOWNS: [&str; 5] = [
    "Output",
    "ContinuousStateDerivative",
    "ClockedState",
    "InitialUnknown",
    "EventIndicator",
];

/// What an FMI 3.0 element may hold where its name alone does not say: the types and the
/// variables, by kind.
fn fmi3_element(element: &str) -> Option<(Vec<&'static str>, &'static [&'static str])> {
    let joined = |parts: &[&[&'static str]]| parts.concat();
    if let Some(kind) = element.strip_suffix("Type") {
        let kind_attributes: &[&str] = if FMI3_FLOATS.contains(&kind) {
            FMI3_FLOAT_TYPE
        } else if FMI3_INTEGERS.contains(&kind) || kind == "Enumeration" {
            &["quantity", "min", "max"]
        } else if kind == "Binary" {
            &["mimeType", "maxSize"]
        } else if kind == "Clock" {
            FMI3_CLOCK
        } else if kind == "Boolean" || kind == "String" {
            &[]
        } else {
            return None;
        };
        let children: &[&str] = if kind == "Enumeration" {
            &["Item", "Annotations"]
        } else {
            &["Annotations"]
        };
        return Some((
            joined(&[&["name", "description"], kind_attributes]),
            children,
        ));
    }
    let common: &[&str] = &["Dimension", "Alias", "Annotations"];
    if FMI3_FLOATS.contains(&element) {
        let own: &[&str] = &["start", "derivative", "reinit"];
        return Some((joined(&[FMI3_VARIABLE, FMI3_FLOAT_TYPE, own]), common));
    }
    if FMI3_INTEGERS.contains(&element) || element == "Enumeration" {
        let own: &[&str] = &["quantity", "min", "max", "start"];
        return Some((joined(&[FMI3_VARIABLE, own]), common));
    }
    match element {
        "Boolean" => Some((joined(&[FMI3_VARIABLE, &["start"]]), common)),
        "String" => Some((
            FMI3_VARIABLE.to_vec(),
            &["Start", "Dimension", "Alias", "Annotations"],
        )),
        "Binary" => Some((
            joined(&[FMI3_VARIABLE, &["mimeType", "maxSize"]]),
            &["Start", "Dimension", "Alias", "Annotations"],
        )),
        "Clock" => Some((joined(&[FMI3_VARIABLE, FMI3_CLOCK]), common)),
        e if FMI3_UNKNOWNS.contains(&e) => Some((FMI3_UNKNOWN.to_vec(), &["Annotations"])),
        _ => None,
    }
}

/// Which version's names to check against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Version {
    Fmi2,
    Fmi3,
}

/// One line for each element or attribute `xml` uses that its version's schema does not
/// allow where it stands, in document order. A document that is not well-formed gives no
/// lines here: the description's reader says why it cannot be read.
pub fn unknown_names(xml: &str, version: Version) -> Vec<String> {
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut problems = Vec::new();
    // The open elements' names, and for each the place in its schema sequence of the last
    // child seen; inside a free element, how deep below it.
    let mut path: Vec<String> = Vec::new();
    let mut last_child: Vec<usize> = Vec::new();
    let mut free_depth = 0usize;
    loop {
        let (start, empty) = match reader.read_event() {
            Ok(Event::Start(e)) => (e, false),
            Ok(Event::Empty(e)) => (e, true),
            Ok(Event::End(_)) => {
                if free_depth > 0 {
                    free_depth -= 1;
                } else {
                    path.pop();
                    last_child.pop();
                }
                continue;
            }
            Ok(Event::Eof) | Err(_) => break,
            Ok(_) => continue,
        };
        if free_depth > 0 {
            if !empty {
                free_depth += 1;
            }
            continue;
        }
        let name = String::from_utf8_lossy(start.local_name().as_ref()).into_owned();
        let parent = path.last().map(String::as_str);
        check(&start, &name, parent, version, &mut problems);
        if let (Some(parent), Some(last)) = (parent, last_child.last_mut()) {
            if let Some(order) = sequence(parent, version) {
                if let Some(place) = order.iter().position(|c| *c == name) {
                    if place < *last {
                        problems.push(format!(
                            "element <{name}> comes after <{}> in <{parent}>, and the schema \
                             puts it before",
                            order[*last]
                        ));
                    }
                    *last = (*last).max(place);
                }
            }
        }
        if FREE.contains(&name.as_str()) {
            if !empty {
                free_depth = 1;
            }
            continue;
        }
        if !empty {
            path.push(name);
            last_child.push(0);
        }
    }
    problems
}

/// The children of `parent` in the order its schema sequence fixes, for the elements whose
/// order every reader relies on: the description's top level in FMI 2.0, and ModelStructure.
fn sequence(parent: &str, version: Version) -> Option<&'static [&'static str]> {
    let ordered = match version {
        Version::Fmi2 => matches!(parent, "fmiModelDescription" | "ModelStructure"),
        Version::Fmi3 => parent == "ModelStructure",
    };
    if !ordered {
        return None;
    }
    let table = match version {
        Version::Fmi2 => FMI2,
        Version::Fmi3 => FMI3,
    };
    table.iter().find(|e| e.name == parent).map(|e| e.children)
}

/// What `name` may hold as a child of `parent`: `None` when the schema does not know it.
fn allowed(
    name: &str,
    parent: Option<&str>,
    version: Version,
) -> Option<(Vec<&'static str>, &'static [&'static str])> {
    let table = match version {
        Version::Fmi2 => FMI2,
        Version::Fmi3 => FMI3,
    };
    if version == Version::Fmi2 {
        if let Some(attributes) = fmi2_type_attributes(name, parent.unwrap_or("")) {
            let children: &[&str] = if name == "Enumeration" && parent == Some("SimpleType") {
                &["Item"]
            } else {
                &[]
            };
            return Some((attributes.to_vec(), children));
        }
    } else if let Some(found) = fmi3_element(name) {
        return Some(found);
    }
    table
        .iter()
        .find(|e| e.name == name)
        .map(|e| (e.attributes.concat(), e.children))
}

fn check(
    start: &BytesStart<'_>,
    name: &str,
    parent: Option<&str>,
    version: Version,
    problems: &mut Vec<String>,
) {
    let placed = match parent {
        None => name == "fmiModelDescription",
        Some(parent) => allowed(parent, grandparent_hint(parent), version)
            .is_some_and(|(_, children)| children.contains(&name)),
    };
    if !placed {
        problems.push(match parent {
            Some(parent) => format!("element <{name}> is not allowed in <{parent}>"),
            None => format!("the root element is <{name}>, not <fmiModelDescription>"),
        });
        return;
    }
    if FREE.contains(&name) && name != "Tool" && name != "Annotation" {
        return;
    }
    let Some((attributes, _)) = allowed(name, parent, version) else {
        return;
    };
    for attribute in start.attributes().flatten() {
        let key = attribute.key;
        if key.prefix().is_some() || key.as_ref() == b"xmlns" {
            continue;
        }
        let key = String::from_utf8_lossy(key.local_name().as_ref()).into_owned();
        if !attributes.contains(&key.as_str()) {
            problems.push(format!(
                "attribute `{key}` is not allowed on <{name}>{}",
                match element_label(start) {
                    Some(label) => format!(" `{label}`"),
                    None => String::new(),
                }
            ));
        }
    }
}

/// The parent's own parent does not matter for what a parent may hold, except for the FMI 2.0
/// type elements, which hold `Item`s only under a SimpleType: give them that context.
fn grandparent_hint(parent: &str) -> Option<&'static str> {
    match parent {
        "Enumeration" => Some("SimpleType"),
        _ => None,
    }
}

/// The `name` attribute of an element, to say which variable or type a problem is in.
fn element_label(start: &BytesStart<'_>) -> Option<String> {
    start
        .attributes()
        .flatten()
        .find(|a| a.key.as_ref() == b"name")
        .map(|a| String::from_utf8_lossy(&a.value).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelled_attribute_and_a_misplaced_element_are_named() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g" xmlns:xsi="x" xsi:noNamespaceSchemaLocation="y">
  <CoSimulation modelIdentifier="m"><SourceFiles><File name="a.c"/></SourceFiles></CoSimulation>
  <TypeDefinitions><SimpleType name="E"><Enumeration><Item name="a" value="1"/></Enumeration></SimpleType></TypeDefinitions>
  <VendorAnnotations><Tool name="t"><anything goes="here"/></Tool></VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="1" causalty="output"><Real start="1" unit="m"/></ScalarVariable>
    <ScalarVariable name="e" valueReference="2"><Enumeration declaredType="E" start="1"/><Annotations><Tool name="t"><x/></Tool></Annotations></ScalarVariable>
    <Unknown index="1"/>
  </ModelVariables>
  <ModelStructure><Derivatives/><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
  <DefaultExperiment stopTime="1"/>
</fmiModelDescription>"#;
        assert_eq!(
            unknown_names(xml, Version::Fmi2),
            [
                "attribute `causalty` is not allowed on <ScalarVariable> `y`",
                "element <Unknown> is not allowed in <ModelVariables>",
                "element <Outputs> comes after <Derivatives> in <ModelStructure>, and the \
                 schema puts it before",
                "element <DefaultExperiment> comes after <ModelStructure> in \
                 <fmiModelDescription>, and the schema puts it before",
            ]
        );
    }

    #[test]
    fn fmi3_variables_take_their_own_kinds_attributes() {
        let xml = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="t">
  <ModelVariables>
    <Float64 name="x" valueReference="1" unit="m" start="0" derivative="2"><Dimension start="2"/></Float64>
    <UInt64 name="n" valueReference="3" causality="structuralParameter" variability="tunable" start="3" unit="m"/>
    <Binary name="b" valueReference="4" maxSize="8"><Start value="00"/></Binary>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/><InitialUnknown valueReference="1" dependencies="3"/></ModelStructure>
</fmiModelDescription>"#;
        assert_eq!(
            unknown_names(xml, Version::Fmi3),
            ["attribute `unit` is not allowed on <UInt64> `n`"]
        );
    }
}
