//! The paper's experiments end to end: simulations that need no FMI (the monolithic
//! co-simulation twin and the continuous-time design), the metrics and claims read off the
//! results, the coupling-error and robustness studies, the figures, and the report.

pub mod claims;
pub mod continuous;
pub mod methods;
pub mod metrics;
pub mod monolithic;
pub mod plots;
pub mod reasons;
pub mod report;
pub mod sets;
pub mod studies;
