//! Every rule of the standard a description breaks, for `cosim validate`: the checks the
//! loader makes (collected here instead of stopping at the first) and those a master that
//! only runs the FMU does not need, each version by its own rules and in its own words.

use std::collections::{BTreeSet, HashMap, HashSet};

use crate::enums::{is_allowed_initial, BaseType};
use crate::error::DescriptionError;
use crate::fmi1::ModelDescription1;
use crate::fmi3::{ModelDescription3, Unknown3, Variable};
use crate::query::{is_plain_identifier, Needed};
use crate::schema::{DefaultExperiment, ModelDescription};
use crate::table::{Causality, Initial, Variability};
use crate::variable::ScalarType;

/// The problems of an FMI 2.0 description, one line each.
pub fn fmi2(md: &ModelDescription) -> Vec<String> {
    let strict = md.strict_problems(Needed::Either);
    if matches!(
        strict.first(),
        Some(DescriptionError::UnsupportedFmiVersion { .. })
    ) {
        return strict.iter().map(ToString::to_string).collect();
    }
    let mut out: Vec<String> = strict
        .iter()
        .chain(md.lenient_problems().iter())
        .map(ToString::to_string)
        .collect();
    for v in &md.model_variables {
        if v.name.is_empty() || v.name.contains(['\t', '\r', '\n']) {
            out.push(
                DescriptionError::BadVariableName {
                    name: v.name.clone(),
                }
                .to_string(),
            );
        }
        if v.base_type() != BaseType::Real && v.variability() == Variability::Continuous {
            out.push(
                DescriptionError::ContinuousNonReal {
                    variable: v.name.clone(),
                    base_type: v.base_type().as_str(),
                }
                .to_string(),
            );
        }
        if let Some(initial) = v.initial {
            let (c, var) = (v.causality(), v.variability());
            // An illegal combination is reported already; its initial says nothing more.
            if crate::enums::is_legal_combination(c, var) && !is_allowed_initial(c, var, initial) {
                out.push(
                    DescriptionError::IllegalInitial {
                        variable: v.name.clone(),
                        causality: c.as_str(),
                        variability: var.as_str(),
                        initial: initial.as_str(),
                    }
                    .to_string(),
                );
            }
        }
        out.extend(start_problem(
            &v.name,
            v.causality() == Causality::Input,
            v.causality() == Causality::Independent,
            v.initial(),
            v.scalar_type.has_start(),
        ));
        if let ScalarType::Real(r) = &v.scalar_type {
            if let Some(state) = r.derivative {
                match md.variable_at(state) {
                    None => out.push(format!(
                        "variable \"{}\": derivative=\"{state}\" names no variable (ModelVariables \
                         has {})",
                        v.name,
                        md.model_variables.len()
                    )),
                    Some(s) if s.base_type() != BaseType::Real => out.push(format!(
                        "variable \"{}\": derivative=\"{state}\" names \"{}\", which is no Real",
                        v.name, s.name
                    )),
                    Some(_) => {}
                }
            }
            if let Some(display) = &r.display_unit {
                let unit = r.unit.clone().or_else(|| {
                    let declared = r.declared_type.as_deref()?;
                    md.type_definitions.iter().find_map(|t| match &t.kind {
                        crate::SimpleTypeKind::Real(rt) if t.name == declared => rt.unit.clone(),
                        _ => None,
                    })
                });
                let declared = unit
                    .as_deref()
                    .and_then(|unit| md.unit_definitions.iter().find(|u| u.name == unit));
                if !declared.is_some_and(|u| u.display_units.iter().any(|d| &d.name == display)) {
                    out.push(format!(
                        "variable \"{}\": displayUnit \"{display}\" is not a DisplayUnit of its \
                         unit {}",
                        v.name,
                        unit.map_or("(none)".to_owned(), |u| format!("\"{u}\""))
                    ));
                }
            }
        }
    }
    let s = &md.model_structure;
    for u in &s.derivatives {
        if let Some(v) = md.variable_at(u.index) {
            let has_derivative =
                matches!(&v.scalar_type, ScalarType::Real(r) if r.derivative.is_some());
            if !has_derivative {
                out.push(format!(
                    "ModelStructure/Derivatives: index {} is variable \"{}\", which has no \
                     derivative attribute",
                    u.index, v.name
                ));
            }
        }
    }
    for (section, unknowns) in [
        ("Outputs", &s.outputs),
        ("Derivatives", &s.derivatives),
        ("InitialUnknowns", &s.initial_unknowns),
    ] {
        for u in unknowns {
            if let (Some(deps), Some(kinds)) = (&u.dependencies, &u.dependencies_kind) {
                if deps.len() != kinds.len() {
                    out.push(format!(
                        "ModelStructure/{section}: index {} has {} dependencies but {} \
                         dependenciesKind",
                        u.index,
                        deps.len(),
                        kinds.len()
                    ));
                }
            } else if u.dependencies.is_none() && u.dependencies_kind.is_some() {
                out.push(format!(
                    "ModelStructure/{section}: index {} has dependenciesKind without \
                     dependencies",
                    u.index
                ));
            }
        }
    }
    // The standard's list of initial unknowns: outputs and continuous-time states and
    // derivatives whose initial is approx or calculated, and every calculated parameter.
    let open = |v: &crate::ScalarVariable| {
        matches!(
            v.initial(),
            Some(Initial::Approx) | Some(Initial::Calculated)
        )
    };
    let mut expected = BTreeSet::new();
    for (index, v) in md.indexed_variables() {
        if (v.causality() == Causality::Output && open(v))
            || v.causality() == Causality::CalculatedParameter
        {
            expected.insert(index);
        }
    }
    for u in &s.derivatives {
        let Some(derivative) = md.variable_at(u.index) else {
            continue;
        };
        if open(derivative) {
            expected.insert(u.index);
        }
        if let ScalarType::Real(r) = &derivative.scalar_type {
            if let Some(state) = r
                .derivative
                .filter(|&i| md.variable_at(i).is_some_and(open))
            {
                expected.insert(state);
            }
        }
    }
    let listed: BTreeSet<u32> = s.initial_unknowns.iter().map(|u| u.index).collect();
    let name = |i: &u32| {
        md.variable_at(*i)
            .map_or(format!("index {i}"), |v| format!("\"{}\"", v.name))
    };
    out.extend(set_problem(
        "ModelStructure/InitialUnknowns",
        expected.difference(&listed).map(name).collect(),
        listed
            .difference(&expected)
            .filter(|i| md.variable_at(**i).is_some())
            .map(name)
            .collect(),
    ));
    out.extend(experiment_problems(md.default_experiment.as_ref()));
    out
}

/// The line for a list that should hold exactly the expected entries, if it does not.
fn set_problem(what: &str, missing: Vec<String>, extra: Vec<String>) -> Option<String> {
    let mut parts = Vec::new();
    if !missing.is_empty() {
        parts.push(format!("lacks {}", missing.join(", ")));
    }
    if !extra.is_empty() {
        parts.push(format!("lists {}, which it must not", extra.join(", ")));
    }
    (!parts.is_empty()).then(|| {
        format!(
            "{what} {} (the standard's list: outputs and continuous states and derivatives \
             whose initial is approx or calculated, and calculated parameters)",
            parts.join(" and ")
        )
    })
}

/// Whether a start value is required or forbidden and the variable breaks that.
fn start_problem(
    name: &str,
    input: bool,
    independent: bool,
    initial: Option<Initial>,
    has_start: bool,
) -> Option<String> {
    let required = if input {
        Some("causality=\"input\"")
    } else {
        match initial {
            Some(Initial::Exact) => Some("initial=\"exact\""),
            Some(Initial::Approx) => Some("initial=\"approx\""),
            _ => None,
        }
    };
    if let (Some(reason), false) = (required, has_start) {
        return Some(
            DescriptionError::MissingStart {
                variable: name.to_owned(),
                reason,
            }
            .to_string(),
        );
    }
    let forbidden = if independent {
        Some("causality=\"independent\"")
    } else if !input && initial == Some(Initial::Calculated) {
        Some("initial=\"calculated\"")
    } else {
        None
    };
    match (forbidden, has_start) {
        (Some(reason), true) => Some(
            DescriptionError::StartNotAllowed {
                variable: name.to_owned(),
                reason,
            }
            .to_string(),
        ),
        _ => None,
    }
}

/// What the standard requires of a DefaultExperiment: finite times, start before stop, a
/// positive step and tolerance.
fn experiment_problems(e: Option<&DefaultExperiment>) -> Vec<String> {
    let Some(e) = e else { return Vec::new() };
    let mut out = Vec::new();
    let bad = |reason: String| DescriptionError::BadDefaultExperiment { reason }.to_string();
    for (attribute, value) in [
        ("startTime", e.start_time),
        ("stopTime", e.stop_time),
        ("stepSize", e.step_size),
        ("tolerance", e.tolerance),
    ] {
        if let Some(x) = value.filter(|x| !x.is_finite()) {
            out.push(bad(format!("{attribute} {x} is not finite")));
        }
    }
    if let (Some(start), Some(stop)) = (e.start_time, e.stop_time) {
        if start.is_finite() && stop.is_finite() && stop < start {
            out.push(bad(format!("stopTime {stop} is before startTime {start}")));
        }
    }
    if let Some(step) = e.step_size.filter(|x| x.is_finite() && *x <= 0.0) {
        out.push(bad(format!("stepSize {step} is not positive")));
    }
    if let Some(tolerance) = e.tolerance.filter(|x| x.is_finite() && *x <= 0.0) {
        out.push(bad(format!("tolerance {tolerance} is not positive")));
    }
    out
}

/// The problems of an FMI 1.0 description: names given twice, a non-Real continuous
/// variable, undeclared types, the DefaultExperiment (FMI 1.0 has no ModelStructure,
/// `initial` or causality tables to check).
pub fn fmi1(md: &ModelDescription1) -> Vec<String> {
    let mut out = Vec::new();
    if !is_plain_identifier(&md.model_identifier) {
        out.push(
            DescriptionError::BadModelIdentifier {
                identifier: md.model_identifier.clone(),
            }
            .to_string(),
        );
    }
    let mut names = HashSet::new();
    for v in &md.variables {
        if !names.insert(v.name.as_str()) {
            out.push(
                DescriptionError::DuplicateName {
                    name: v.name.clone(),
                }
                .to_string(),
            );
        }
        if v.base_type != BaseType::Real && v.variability == crate::fmi1::Variability1::Continuous {
            out.push(
                DescriptionError::ContinuousNonReal {
                    variable: v.name.clone(),
                    base_type: v.base_type.as_str(),
                }
                .to_string(),
            );
        }
    }
    for v in &md.view.model_variables {
        if let Some(declared) = v.scalar_type.declared_type() {
            if !md.view.type_definitions.iter().any(|t| t.name == declared) {
                out.push(
                    DescriptionError::UndeclaredType {
                        variable: v.name.clone(),
                        declared_type: declared.to_owned(),
                    }
                    .to_string(),
                );
            }
        }
    }
    out.extend(experiment_problems(md.view.default_experiment.as_ref()));
    out
}

/// FMI 3.0's causalities.
const CAUSALITIES3: [&str; 7] = [
    "parameter",
    "calculatedParameter",
    "structuralParameter",
    "input",
    "output",
    "local",
    "independent",
];

/// The FMI 3.0 variability a variable has when it gives none: fixed for the parameters,
/// continuous for the Float types, discrete for the others.
pub fn fmi3_default_variability(v: &Variable) -> &'static str {
    match (v.causality(), v) {
        ("parameter" | "calculatedParameter" | "structuralParameter", _) => "fixed",
        (_, Variable::Float32(_) | Variable::Float64(_)) => "continuous",
        _ => "discrete",
    }
}

/// The FMI 3.0 table of causality and variability, with the `initial`s each allows and the
/// default first; `None`: the combination is not allowed.
fn initials3(causality: &str, variability: &str) -> Option<&'static [&'static str]> {
    Some(match (causality, variability) {
        ("structuralParameter" | "parameter", "fixed" | "tunable") => &["exact"],
        ("calculatedParameter" | "local", "fixed" | "tunable") => &["calculated", "approx"],
        ("input", "discrete" | "continuous") => &["exact"],
        ("output" | "local", "constant") => &["exact"],
        ("output" | "local", "discrete" | "continuous") => &["calculated", "exact", "approx"],
        ("independent", "continuous") => &[],
        _ => return None,
    })
}

/// The effective `initial` of an FMI 3.0 variable: as written, else the default of its
/// causality and variability.
pub fn fmi3_initial(v: &Variable) -> Option<String> {
    let a = v.attributes();
    if let Some(initial) = &a.initial {
        return Some(initial.trim().to_owned());
    }
    let variability = a
        .variability
        .as_deref()
        .unwrap_or(fmi3_default_variability(v));
    initials3(v.causality(), variability)?
        .first()
        .map(|i| (*i).to_owned())
}

/// The references an FMI 3.0 description makes by value reference, checked the way the
/// loader needs them to hold before it lays the variables out: every variable has a value
/// reference, no two share one, every `Dimension` names an integer variable, every
/// `derivative` and ModelStructure entry an existing variable. One line per breach.
pub fn fmi3_references(md: &ModelDescription3) -> Vec<String> {
    let mut out = Vec::new();
    let mut by_vr: HashMap<u32, &Variable> = HashMap::new();
    for v in &md.model_variables {
        let Some(vr) = v.value_reference() else {
            out.push(format!("variable `{}` has no valueReference", v.name()));
            continue;
        };
        if let Some(other) = by_vr.insert(vr, v) {
            out.push(format!(
                "value reference {vr} is used by both `{}` and `{}`",
                other.name(),
                v.name()
            ));
        }
    }
    let is_integer = |v: &Variable| {
        matches!(
            v,
            Variable::Int8(_)
                | Variable::UInt8(_)
                | Variable::Int16(_)
                | Variable::UInt16(_)
                | Variable::Int32(_)
                | Variable::UInt32(_)
                | Variable::Int64(_)
                | Variable::UInt64(_)
        )
    };
    for v in &md.model_variables {
        let a = v.attributes();
        for d in &a.dimensions {
            match (d.start, d.value_reference) {
                (Some(_), _) => {}
                (None, Some(sv)) => match by_vr.get(&sv) {
                    None => out.push(format!(
                        "variable `{}`: its Dimension refers to value reference {sv}, which no \
                         variable has",
                        v.name()
                    )),
                    Some(p) if !is_integer(p) => out.push(format!(
                        "variable `{}`: its Dimension refers to `{}`, a {} (a size is an \
                         integer)",
                        v.name(),
                        p.name(),
                        p.type_name()
                    )),
                    Some(_) => {}
                },
                (None, None) => out.push(format!(
                    "variable `{}`: a Dimension has neither start nor valueReference",
                    v.name()
                )),
            }
        }
        if let Some(state) = a.derivative {
            if !by_vr.contains_key(&state) {
                out.push(format!(
                    "variable `{}`: derivative refers to value reference {state}, which no \
                     variable has",
                    v.name()
                ));
            }
        }
    }
    let s = &md.model_structure;
    for (element, unknowns) in [
        ("Output", &s.outputs),
        ("ContinuousStateDerivative", &s.continuous_state_derivatives),
        ("ClockedState", &s.clocked_states),
        ("InitialUnknown", &s.initial_unknowns),
        ("EventIndicator", &s.event_indicators),
    ] {
        for u in unknowns {
            if !by_vr.contains_key(&u.value_reference) {
                out.push(format!(
                    "ModelStructure/{element}: value reference {}, which no variable has",
                    u.value_reference
                ));
            }
            for d in u.dependencies.iter().flatten() {
                if !by_vr.contains_key(d) {
                    out.push(format!(
                        "ModelStructure/{element} {}: a dependency on value reference {d}, \
                         which no variable has",
                        u.value_reference
                    ));
                }
            }
        }
    }
    out
}

/// The problems of an FMI 3.0 description, one line each.
pub fn fmi3(md: &ModelDescription3) -> Vec<String> {
    let mut out = Vec::new();
    let interfaces = [
        md.co_simulation.as_ref().map(|i| &i.model_identifier),
        md.model_exchange.as_ref().map(|i| &i.model_identifier),
        md.scheduled_execution.as_ref().map(|i| &i.model_identifier),
    ];
    if interfaces.iter().all(Option::is_none) {
        out.push(format!(
            "model \"{}\" has none of the CoSimulation, ModelExchange and ScheduledExecution \
             elements",
            md.model_name
        ));
    }
    for id in interfaces.into_iter().flatten() {
        if !is_plain_identifier(id) {
            out.push(
                DescriptionError::BadModelIdentifier {
                    identifier: id.clone(),
                }
                .to_string(),
            );
        }
    }
    out.extend(fmi3_references(md));
    let mut names = HashSet::new();
    let units: HashSet<&str> = md
        .unit_definitions
        .iter()
        .map(|u| u.name.as_str())
        .collect();
    let mut independent = 0;
    for v in &md.model_variables {
        let a = v.attributes();
        let name = v.name();
        if !names.insert(name) {
            out.push(
                DescriptionError::DuplicateName {
                    name: name.to_owned(),
                }
                .to_string(),
            );
        }
        if name.is_empty() || name.contains(['\t', '\r', '\n']) {
            out.push(
                DescriptionError::BadVariableName {
                    name: name.to_owned(),
                }
                .to_string(),
            );
        }
        let causality = v.causality();
        if causality == "independent" {
            independent += 1;
        }
        if !CAUSALITIES3.contains(&causality) {
            out.push(format!(
                "variable \"{name}\": causality=\"{causality}\" is not an FMI 3.0 causality"
            ));
            continue;
        }
        let variability = a
            .variability
            .as_deref()
            .unwrap_or(fmi3_default_variability(v));
        let is_float = matches!(v, Variable::Float32(_) | Variable::Float64(_));
        if variability == "continuous" && !is_float {
            out.push(format!(
                "variable \"{name}\" is {} and cannot have variability=\"continuous\" (only \
                 Float32 and Float64 can)",
                v.type_name()
            ));
        }
        let Some(allowed) = initials3(causality, variability) else {
            out.push(format!(
                "variable \"{name}\": causality=\"{causality}\" with \
                 variability=\"{variability}\" is not allowed by FMI 3.0"
            ));
            continue;
        };
        if let Some(initial) = &a.initial {
            if !allowed.contains(&initial.trim()) {
                out.push(format!(
                    "variable \"{name}\": initial=\"{initial}\" is not allowed with \
                     causality=\"{causality}\" and variability=\"{variability}\""
                ));
            }
        }
        let has_start = !v.start_values().is_empty();
        // A clock has no start value to give.
        if !matches!(v, Variable::Clock(_)) {
            let initial = fmi3_initial(v).and_then(|i| Initial::parse(&i));
            out.extend(start_problem(
                name,
                causality == "input",
                causality == "independent",
                initial,
                has_start,
            ));
        }
        if let Some(declared) = &a.declared_type {
            match md
                .type_definitions
                .iter()
                .find(|t| &t.attributes().name == declared)
            {
                None => out.push(
                    DescriptionError::UndeclaredType {
                        variable: name.to_owned(),
                        declared_type: declared.clone(),
                    }
                    .to_string(),
                ),
                Some(t) if t.variable_type_name() != v.type_name() => out.push(format!(
                    "variable \"{name}\" is {}, but its declaredType \"{declared}\" is a {}Type",
                    v.type_name(),
                    t.variable_type_name()
                )),
                Some(_) => {}
            }
        }
        if let Some(unit) = a.unit.as_deref().filter(|u| !units.contains(u)) {
            out.push(
                DescriptionError::UndeclaredUnit {
                    variable: name.to_owned(),
                    unit: unit.to_owned(),
                }
                .to_string(),
            );
        }
    }
    if independent != 1 {
        out.push(format!(
            "{independent} variables have causality=\"independent\"; FMI 3.0 requires exactly one"
        ));
    }
    out.extend(fmi3_structure(md));
    out.extend(experiment_problems(md.default_experiment.as_ref()));
    out
}

fn fmi3_structure(md: &ModelDescription3) -> Vec<String> {
    let mut out = Vec::new();
    let s = &md.model_structure;
    let listed: HashMap<u32, usize> = s.outputs.iter().fold(HashMap::new(), |mut m, u| {
        *m.entry(u.value_reference).or_default() += 1;
        m
    });
    for u in &s.outputs {
        if let Some(v) = md.variable(u.value_reference) {
            if v.causality() != "output" {
                out.push(format!(
                    "ModelStructure/Output {} is variable \"{}\", whose causality is not output",
                    u.value_reference,
                    v.name()
                ));
            }
        }
    }
    for (vr, n) in &listed {
        if *n > 1 {
            out.push(format!("ModelStructure lists Output {vr} {n} times"));
        }
    }
    for v in &md.model_variables {
        if v.causality() == "output" {
            if let Some(vr) = v.value_reference().filter(|vr| !listed.contains_key(vr)) {
                out.push(format!(
                    "output \"{}\" (value reference {vr}) is missing from ModelStructure/Output",
                    v.name()
                ));
            }
        }
    }
    for u in &s.continuous_state_derivatives {
        if let Some(v) = md.variable(u.value_reference) {
            if v.attributes().derivative.is_none() {
                out.push(format!(
                    "ModelStructure/ContinuousStateDerivative {} is variable \"{}\", which has \
                     no derivative attribute",
                    u.value_reference,
                    v.name()
                ));
            }
        }
    }
    for (element, unknowns) in [
        ("Output", &s.outputs),
        ("ContinuousStateDerivative", &s.continuous_state_derivatives),
        ("ClockedState", &s.clocked_states),
        ("InitialUnknown", &s.initial_unknowns),
        ("EventIndicator", &s.event_indicators),
    ] {
        out.extend(unknowns.iter().filter_map(|u| kinds_problem(element, u)));
    }
    let open = |v: &Variable| matches!(fmi3_initial(v).as_deref(), Some("approx" | "calculated"));
    let mut expected = BTreeSet::new();
    for v in &md.model_variables {
        let Some(vr) = v.value_reference() else {
            continue;
        };
        let clocked = v.attributes().clocks.is_some();
        if (v.causality() == "output" && open(v) && !clocked)
            || v.causality() == "calculatedParameter"
        {
            expected.insert(vr);
        }
    }
    for u in &s.continuous_state_derivatives {
        let Some(derivative) = md.variable(u.value_reference) else {
            continue;
        };
        if open(derivative) {
            expected.insert(u.value_reference);
        }
        if let Some(state) = derivative.attributes().derivative {
            if md.variable(state).is_some_and(open) {
                expected.insert(state);
            }
        }
    }
    let listed: BTreeSet<u32> = s
        .initial_unknowns
        .iter()
        .map(|u| u.value_reference)
        .collect();
    let name = |vr: &u32| {
        md.variable(*vr)
            .map_or(format!("value reference {vr}"), |v| {
                format!("\"{}\"", v.name())
            })
    };
    out.extend(set_problem(
        "ModelStructure/InitialUnknown",
        expected.difference(&listed).map(name).collect(),
        listed
            .difference(&expected)
            .filter(|vr| md.variable(**vr).is_some())
            .map(name)
            .collect(),
    ));
    out
}

fn kinds_problem(element: &str, u: &Unknown3) -> Option<String> {
    let kinds = u.dependencies_kind.as_deref()?;
    let count = kinds.split_whitespace().count();
    match &u.dependencies {
        None => Some(format!(
            "ModelStructure/{element} {}: dependenciesKind without dependencies",
            u.value_reference
        )),
        Some(deps) if deps.len() != count => Some(format!(
            "ModelStructure/{element} {}: {} dependencies but {count} dependenciesKind",
            u.value_reference,
            deps.len()
        )),
        Some(_) => None,
    }
}
