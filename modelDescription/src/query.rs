//! What a master asks of a description it has read, and the checks it relies on.

use std::collections::HashSet;

use crate::enums::BaseType;
use crate::error::DescriptionError;
use crate::schema::{CoSimulation, ModelDescription, ModelExchange, Unknown};
use crate::table::Causality;
use crate::variable::{ScalarType, ScalarVariable};

impl ModelDescription {
    pub fn co_simulation(&self) -> Option<&CoSimulation> {
        self.co_simulation.as_ref()
    }

    pub fn model_exchange(&self) -> Option<&ModelExchange> {
        self.model_exchange.as_ref()
    }

    /// The variable with this name (names are unique in a valid description).
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables.iter().find(|v| v.name == name)
    }

    /// The variable at a 1-based ModelStructure index.
    pub fn variable_at(&self, index: u32) -> Option<&ScalarVariable> {
        let position = usize::try_from(index).ok()?.checked_sub(1)?;
        self.model_variables.get(position)
    }

    /// The 1-based index of the variable with this name.
    pub fn index_of(&self, name: &str) -> Option<u32> {
        self.indexed_variables()
            .find(|(_, v)| v.name == name)
            .map(|(index, _)| index)
    }

    /// Every variable with its 1-based index (its position in ModelVariables, which is what
    /// ModelStructure refers to, not its value reference).
    pub fn indexed_variables(&self) -> impl Iterator<Item = (u32, &ScalarVariable)> {
        (1u32..).zip(self.model_variables.iter())
    }

    /// Every variable as (index, value reference, base type, variable).
    pub fn variables_with_references(
        &self,
    ) -> impl Iterator<Item = (u32, u32, BaseType, &ScalarVariable)> {
        self.indexed_variables()
            .map(|(index, v)| (index, v.value_reference, v.base_type(), v))
    }

    /// For each entry of ModelStructure/Outputs: the output's index and the indices it depends
    /// on (`None`: the attribute is absent, so it depends on all knowns).
    pub fn output_dependencies(&self) -> impl Iterator<Item = (u32, Option<&[u32]>)> {
        self.model_structure
            .outputs
            .iter()
            .map(|u| (u.index, u.dependencies.as_deref()))
    }

    /// The indices of the inputs an output depends on directly (its feedthrough), resolving
    /// an absent `dependencies` to every input. `None` if `output_index` is not in Outputs.
    pub fn output_feedthrough(&self, output_index: u32) -> Option<Vec<u32>> {
        let unknown = self
            .model_structure
            .outputs
            .iter()
            .find(|u| u.index == output_index)?;
        let is_input = |index: &u32| {
            self.variable_at(*index)
                .is_some_and(|v| v.causality() == Causality::Input)
        };
        Some(match &unknown.dependencies {
            Some(deps) => deps.iter().copied().filter(is_input).collect(),
            None => self
                .indexed_variables()
                .map(|(index, _)| index)
                .filter(is_input)
                .collect(),
        })
    }

    /// Checks what a Co-Simulation master relies on in a description it has read: FMI 2.x,
    /// a CoSimulation element, unique names, ModelStructure indices in range and Outputs
    /// naming exactly the outputs, declared types and units that exist.
    pub fn validate(&self) -> Result<(), DescriptionError> {
        match self.lenient_issues(false)?.into_iter().next() {
            Some(first) => Err(first),
            None => Ok(()),
        }
    }

    /// [`ModelDescription::validate`] for a master that accepts a description breaking a
    /// rule whose breach does not keep it from running the FMU: an undeclared unit or
    /// type, a declared type of another base type, a causality the standard does not allow
    /// with the variable's variability, and a ModelStructure that misses
    /// outputs, lists other variables, lists one twice or refers outside ModelVariables.
    /// Those breaches are returned, one per instance, and ModelStructure is repaired so that
    /// what a master reads of it stays safe: entries that refer to nothing or to a variable
    /// that is not an output are dropped, a repeated entry keeps its first occurrence, and a
    /// `dependencies` list with an index out of range becomes absent (the output depends on
    /// every input, which errs towards a correct exchange order). An output missing from
    /// Outputs is left out, which a master reads as depending on every input too. A breach
    /// that leaves the description unusable (the version, no CoSimulation, the
    /// modelIdentifier, a name given twice) is still the error.
    pub fn validate_lenient(&mut self) -> Result<Vec<DescriptionError>, DescriptionError> {
        let issues = self.lenient_issues(false)?;
        self.repair_structure();
        Ok(issues)
    }

    /// [`ModelDescription::validate_lenient`] for a Model Exchange master: a ModelExchange
    /// element instead of the CoSimulation one, the rest the same.
    pub fn validate_lenient_model_exchange(
        &mut self,
    ) -> Result<Vec<DescriptionError>, DescriptionError> {
        let issues = self.lenient_issues(true)?;
        self.repair_structure();
        Ok(issues)
    }

    /// The strict checks as the error, then every lenient-able breach, in the order
    /// `validate` reports them; `model_exchange` asks for the ModelExchange element.
    fn lenient_issues(
        &self,
        model_exchange: bool,
    ) -> Result<Vec<DescriptionError>, DescriptionError> {
        let needed = if model_exchange {
            Needed::ModelExchange
        } else {
            Needed::CoSimulation
        };
        if let Some(first) = self.strict_problems(needed).into_iter().next() {
            return Err(first);
        }
        Ok(self.lenient_problems())
    }

    /// Every breach of a rule the master cannot run an FMU without, in the order the loader
    /// reports the first: the version, the interface `needed`, its modelIdentifier, a name
    /// given twice (each one).
    pub(crate) fn strict_problems(&self, needed: Needed) -> Vec<DescriptionError> {
        if !self.fmi_version.trim().starts_with("2.") {
            return vec![DescriptionError::UnsupportedFmiVersion {
                version: self.fmi_version.clone(),
            }];
        }
        let mut problems = Vec::new();
        let model = || self.model_name.clone();
        let cs = self.co_simulation.as_ref().map(|cs| &cs.model_identifier);
        let me = self.model_exchange.as_ref().map(|me| &me.model_identifier);
        let identifiers: Vec<&String> = match needed {
            Needed::CoSimulation => match cs {
                Some(id) => vec![id],
                None => return vec![DescriptionError::NoCoSimulation { model: model() }],
            },
            Needed::ModelExchange => match me {
                Some(id) => vec![id],
                None => return vec![DescriptionError::NoModelExchange { model: model() }],
            },
            Needed::Either => {
                if cs.is_none() && me.is_none() {
                    problems.push(DescriptionError::NoInterface { model: model() });
                }
                cs.into_iter().chain(me).collect()
            }
        };
        for id in identifiers {
            // The master looks for binaries/<platform>/<modelIdentifier>.so: it must be a
            // plain file name.
            if !is_plain_identifier(id) {
                problems.push(DescriptionError::BadModelIdentifier {
                    identifier: id.to_owned(),
                });
            }
        }
        let mut names = HashSet::new();
        for v in &self.model_variables {
            if !names.insert(v.name.as_str()) {
                problems.push(DescriptionError::DuplicateName {
                    name: v.name.clone(),
                });
            }
        }
        problems
    }

    /// Every breach a lenient run accepts (see [`ModelDescription::validate_lenient`]).
    pub(crate) fn lenient_problems(&self) -> Vec<DescriptionError> {
        let mut issues = Vec::new();
        self.validate_types_and_units(&mut issues);
        self.validate_structure(&mut issues);
        issues
    }

    fn validate_types_and_units(&self, issues: &mut Vec<DescriptionError>) {
        let units: HashSet<&str> = self
            .unit_definitions
            .iter()
            .map(|u| u.name.as_str())
            .collect();
        let check_unit =
            |issues: &mut Vec<DescriptionError>, variable: &str, unit: Option<&str>| {
                if let Some(unit) = unit.filter(|u| !units.contains(u)) {
                    issues.push(DescriptionError::UndeclaredUnit {
                        variable: variable.to_owned(),
                        unit: unit.to_owned(),
                    });
                }
            };
        for t in &self.type_definitions {
            if let crate::SimpleTypeKind::Real(r) = &t.kind {
                check_unit(issues, &t.name, r.unit.as_deref());
            }
        }
        for v in &self.model_variables {
            // A combination the standard's table forbids (a constant parameter, say) says
            // nothing the master needs to run the FMU: it sets and reads the variable as
            // declared, so the breach is lenient-able.
            if !crate::enums::is_legal_combination(v.causality(), v.variability()) {
                issues.push(DescriptionError::IllegalCombination {
                    variable: v.name.clone(),
                    causality: v.causality().as_str(),
                    variability: v.variability().as_str(),
                });
            }
            check_unit(issues, &v.name, v.unit());
            let Some(declared) = v.scalar_type.declared_type() else {
                continue;
            };
            let Some(t) = self.type_definitions.iter().find(|t| t.name == declared) else {
                issues.push(DescriptionError::UndeclaredType {
                    variable: v.name.clone(),
                    declared_type: declared.to_owned(),
                });
                continue;
            };
            if t.kind.base_type() != v.base_type() {
                issues.push(DescriptionError::DeclaredTypeMismatch {
                    variable: v.name.clone(),
                    base_type: v.base_type().as_str(),
                    declared_type: declared.to_owned(),
                });
            }
        }
    }

    fn validate_structure(&self, issues: &mut Vec<DescriptionError>) {
        let count = self.model_variables.len();
        let s = &self.model_structure;
        for (section, unknowns) in [
            ("Outputs", &s.outputs),
            ("Derivatives", &s.derivatives),
            ("InitialUnknowns", &s.initial_unknowns),
        ] {
            let mut seen = HashSet::new();
            for u in unknowns {
                check_unknown(section, u, count, issues);
                if !seen.insert(u.index) {
                    issues.push(DescriptionError::DuplicateIndex {
                        section,
                        index: u.index,
                    });
                }
            }
        }
        for u in &s.outputs {
            if let Some(v) = self.variable_at(u.index) {
                if v.causality() != Causality::Output {
                    issues.push(DescriptionError::NotAnOutput {
                        index: u.index,
                        variable: v.name.clone(),
                    });
                }
            }
        }
        for (index, v) in self.indexed_variables() {
            if v.causality() == Causality::Output && !s.outputs.iter().any(|u| u.index == index) {
                issues.push(DescriptionError::MissingOutput {
                    index,
                    variable: v.name.clone(),
                });
            }
        }
    }

    /// The repairs [`ModelDescription::validate_lenient`] documents.
    fn repair_structure(&mut self) {
        let count = self.model_variables.len();
        let in_range = |index: u32| usize::try_from(index).is_ok_and(|i| (1..=count).contains(&i));
        let is_output: Vec<bool> = self
            .model_variables
            .iter()
            .map(|v| v.causality() == Causality::Output)
            .collect();
        let s = &mut self.model_structure;
        for (outputs_only, unknowns) in [
            (true, &mut s.outputs),
            (false, &mut s.derivatives),
            (false, &mut s.initial_unknowns),
        ] {
            let mut seen = HashSet::new();
            unknowns.retain(|u| {
                in_range(u.index)
                    && (!outputs_only || is_output[u.index as usize - 1])
                    && seen.insert(u.index)
            });
            for u in unknowns.iter_mut() {
                if u.dependencies.iter().flatten().any(|&d| !in_range(d)) {
                    u.dependencies = None;
                    u.dependencies_kind = None;
                }
            }
        }
    }
}

/// Which interface a description must offer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Needed {
    CoSimulation,
    ModelExchange,
    /// Either one (`cosim validate`, which runs nothing).
    Either,
}

/// A modelIdentifier a master can look a binary up by: a plain file name.
pub(crate) fn is_plain_identifier(id: &str) -> bool {
    !(id.trim().is_empty() || id.contains(['/', '\\']) || id == "." || id == "..")
}

fn check_unknown(
    section: &'static str,
    u: &Unknown,
    count: usize,
    issues: &mut Vec<DescriptionError>,
) {
    let in_range = |index: u32| usize::try_from(index).is_ok_and(|i| (1..=count).contains(&i));
    let out_of_range = |index: u32| DescriptionError::IndexOutOfRange {
        section,
        index,
        count,
    };
    if !in_range(u.index) {
        issues.push(out_of_range(u.index));
        return;
    }
    for &d in u.dependencies.iter().flatten() {
        if !in_range(d) {
            issues.push(out_of_range(d));
            return;
        }
    }
}

impl ScalarType {
    /// The start value of a Real variable.
    pub fn real_start(&self) -> Option<f64> {
        match self {
            ScalarType::Real(a) => a.start,
            _ => None,
        }
    }
}
