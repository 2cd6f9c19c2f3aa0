//! The paper's parameter sets by name: what a figure is called, which controller variant
//! it runs, and how a plot or a table labels it. Apart from the plots, since the studies and
//! the report name sets too.

use controller::{ControllerParameters, Variant};

/// "fig5" -> "Fig. 5"; any other name unchanged.
pub fn figure_name(set: &str) -> String {
    match set.strip_prefix("fig") {
        Some(number) if !number.is_empty() && number.chars().all(|c| c.is_ascii_digit()) => {
            format!("Fig. {number}")
        }
        _ => set.to_string(),
    }
}

/// The controller variant a paper parameter set runs, if `set` is one.
pub fn variant_of(set: &str) -> Option<Variant> {
    let parameters = ControllerParameters::paper_set(set)?;
    Variant::from_number(parameters.variant).ok()
}

/// What a variant is, in a few words, for captions.
pub fn variant_description(variant: Variant) -> &'static str {
    match variant {
        Variant::ClassicSmc => "classic sliding-mode control, sign reaching law",
        Variant::BacksteppingLinear => "backstepping SMC, linear sliding surface",
        Variant::BacksteppingTerminal => {
            "backstepping SMC, fast terminal surface, dual power reaching law"
        }
        Variant::BacksteppingTerminalLimited => {
            "terminal backstepping SMC with the lower torque limit on link 1"
        }
    }
}

/// "Fig. 5 (variant 2)"; any other name unchanged.
pub fn short_label(set: &str) -> String {
    match variant_of(set) {
        Some(v) => format!("{} (variant {})", figure_name(set), v.number()),
        None => set.to_string(),
    }
}
