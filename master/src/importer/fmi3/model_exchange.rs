//! The FMI 3.0 Model Exchange functions, and the calls of an [`Fmi3Instance`] made with
//! `fmi3InstantiateModelExchange`.

use fmi3::abi::*;
use libloading::Library;

use super::Fmi3Instance;
use crate::importer::model_exchange::{finite, EventUpdate, ModelExchange};
use crate::slave::SlaveError;

#[derive(Clone, Copy, Debug)]
pub struct Fmi3MeFunctions {
    pub instantiate: Fmi3InstantiateModelExchangeFn,
    pub enter_event_mode: Fmi3InstanceFn,
    pub update_discrete_states: Fmi3UpdateDiscreteStatesFn,
    pub enter_continuous_time_mode: Fmi3InstanceFn,
    pub completed_integrator_step: Fmi3CompletedIntegratorStepFn,
    pub set_time: Fmi3SetTimeFn,
    pub set_continuous_states: Fmi3SetContinuousStatesFn,
    pub get_continuous_state_derivatives: Fmi3GetStateVectorFn,
    pub get_event_indicators: Fmi3GetStateVectorFn,
    pub get_continuous_states: Fmi3GetStateVectorFn,
    pub get_nominals_of_continuous_states: Fmi3GetStateVectorFn,
    pub get_number_of_continuous_states: Fmi3GetCountFn,
    pub get_number_of_event_indicators: Fmi3GetCountFn,
}

impl Fmi3MeFunctions {
    /// The functions a Model Exchange instance needs, in the table's order.
    pub const NAMES: [&'static str; 13] = [
        "fmi3InstantiateModelExchange",
        "fmi3EnterEventMode",
        "fmi3UpdateDiscreteStates",
        "fmi3EnterContinuousTimeMode",
        "fmi3CompletedIntegratorStep",
        "fmi3SetTime",
        "fmi3SetContinuousStates",
        "fmi3GetContinuousStateDerivatives",
        "fmi3GetEventIndicators",
        "fmi3GetContinuousStates",
        "fmi3GetNominalsOfContinuousStates",
        "fmi3GetNumberOfContinuousStates",
        "fmi3GetNumberOfEventIndicators",
    ];

    /// The table, or the first name the binary does not export.
    ///
    /// # Safety
    /// `library` must be an FMI 3.0 binary whose exports have the standard signatures.
    pub(super) unsafe fn resolve(library: &Library) -> Result<Self, &'static str> {
        macro_rules! get {
            ($i:literal) => {
                *library
                    .get(Self::NAMES[$i].as_bytes())
                    .map_err(|_| Self::NAMES[$i])?
            };
        }
        Ok(Fmi3MeFunctions {
            instantiate: get!(0),
            enter_event_mode: get!(1),
            update_discrete_states: get!(2),
            enter_continuous_time_mode: get!(3),
            completed_integrator_step: get!(4),
            set_time: get!(5),
            set_continuous_states: get!(6),
            get_continuous_state_derivatives: get!(7),
            get_event_indicators: get!(8),
            get_continuous_states: get!(9),
            get_nominals_of_continuous_states: get!(10),
            get_number_of_continuous_states: get!(11),
            get_number_of_event_indicators: get!(12),
        })
    }
}

impl Fmi3Instance {
    fn me(&self, call: &'static str) -> Result<Fmi3MeFunctions, SlaveError> {
        self.live(call)?;
        self.library
            .model_exchange
            .as_ref()
            .copied()
            .map_err(|missing| {
                self.error(call, "not exported", format!("the binary has no {missing}"))
            })
    }

    fn get_vector(
        &mut self,
        call: &'static str,
        what: &str,
        pick: fn(&Fmi3MeFunctions) -> Fmi3GetStateVectorFn,
        values: &mut [f64],
    ) -> Result<(), SlaveError> {
        let f = pick(&self.me(call)?);
        // SAFETY: `values` holds `values.len()` floats for the FMU to write.
        self.call(call, |_, i| unsafe {
            f(i, values.as_mut_ptr(), values.len())
        })?;
        finite(&self.name, call, what, values)
    }

    fn count(
        &mut self,
        call: &'static str,
        pick: fn(&Fmi3MeFunctions) -> Fmi3GetCountFn,
    ) -> Result<usize, SlaveError> {
        let f = pick(&self.me(call)?);
        let mut n = 0usize;
        // SAFETY: the FMU writes one size_t.
        self.call(call, |_, i| unsafe { f(i, &mut n) })?;
        Ok(n)
    }
}

fn flag(value: Fmi3Boolean) -> bool {
    value != FMI3_FALSE
}

impl ModelExchange for Fmi3Instance {
    fn set_time(&mut self, time: f64) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3SetTime";
        let f = self.me(CALL)?.set_time;
        // SAFETY: a plain value.
        self.call(CALL, |_, i| unsafe { f(i, time) })
    }

    fn set_continuous_states(&mut self, states: &[f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3SetContinuousStates";
        let f = self.me(CALL)?.set_continuous_states;
        // SAFETY: `states` holds `states.len()` floats.
        self.call(CALL, |_, i| unsafe { f(i, states.as_ptr(), states.len()) })
    }

    fn get_derivatives(&mut self, derivatives: &mut [f64]) -> Result<(), SlaveError> {
        self.get_vector(
            "fmi3GetContinuousStateDerivatives",
            "derivative",
            |f| f.get_continuous_state_derivatives,
            derivatives,
        )
    }

    fn get_event_indicators(&mut self, indicators: &mut [f64]) -> Result<(), SlaveError> {
        if indicators.is_empty() {
            return Ok(());
        }
        self.get_vector(
            "fmi3GetEventIndicators",
            "event indicator",
            |f| f.get_event_indicators,
            indicators,
        )
    }

    fn get_continuous_states(&mut self, states: &mut [f64]) -> Result<(), SlaveError> {
        self.get_vector(
            "fmi3GetContinuousStates",
            "state",
            |f| f.get_continuous_states,
            states,
        )
    }

    fn get_nominals_of_continuous_states(
        &mut self,
        nominals: &mut [f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3GetNominalsOfContinuousStates";
        self.get_vector(
            CALL,
            "nominal",
            |f| f.get_nominals_of_continuous_states,
            nominals,
        )?;
        match nominals.iter().position(|n| *n == 0.0) {
            Some(i) => Err(self.error(
                CALL,
                "a zero nominal",
                format!("the nominal of state {i} is 0, which leaves no absolute tolerance"),
            )),
            None => Ok(()),
        }
    }

    fn enter_event_mode(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3EnterEventMode";
        let f = self.me(CALL)?.enter_event_mode;
        // SAFETY: the instance is live.
        self.call(CALL, |_, i| unsafe { f(i) })
    }

    fn update_discrete_states(&mut self) -> Result<EventUpdate, SlaveError> {
        const CALL: &str = "fmi3UpdateDiscreteStates";
        let f = self.me(CALL)?.update_discrete_states;
        let mut need_update = FMI3_FALSE;
        let mut terminate = FMI3_FALSE;
        let mut nominals_changed = FMI3_FALSE;
        let mut values_changed = FMI3_FALSE;
        let mut next_defined = FMI3_FALSE;
        let mut next = 0.0;
        // SAFETY: six out-pointers to locals.
        self.call(CALL, |_, i| unsafe {
            f(
                i,
                &mut need_update,
                &mut terminate,
                &mut nominals_changed,
                &mut values_changed,
                &mut next_defined,
                &mut next,
            )
        })?;
        let next = flag(next_defined).then_some(next);
        if let Some(t) = next.filter(|t| !t.is_finite()) {
            return Err(self.error(
                CALL,
                "a next event time that is not finite",
                format!("nextEventTime = {t}"),
            ));
        }
        Ok(EventUpdate {
            discrete_states_need_update: flag(need_update),
            terminate_simulation: flag(terminate),
            nominals_changed: flag(nominals_changed),
            values_changed: flag(values_changed),
            next_event_time: next,
        })
    }

    fn enter_continuous_time_mode(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmi3EnterContinuousTimeMode";
        let f = self.me(CALL)?.enter_continuous_time_mode;
        // SAFETY: the instance is live.
        self.call(CALL, |_, i| unsafe { f(i) })
    }

    fn completed_integrator_step(
        &mut self,
        no_set_fmu_state_prior: bool,
    ) -> Result<(bool, bool), SlaveError> {
        const CALL: &str = "fmi3CompletedIntegratorStep";
        let f = self.me(CALL)?.completed_integrator_step;
        let mut enter_event_mode = FMI3_FALSE;
        let mut terminate = FMI3_FALSE;
        // SAFETY: a plain value and two out-pointers to locals.
        self.call(CALL, |_, i| unsafe {
            f(
                i,
                u8::from(no_set_fmu_state_prior),
                &mut enter_event_mode,
                &mut terminate,
            )
        })?;
        Ok((flag(enter_event_mode), flag(terminate)))
    }

    fn number_of_continuous_states(&mut self) -> Result<Option<usize>, SlaveError> {
        self.count("fmi3GetNumberOfContinuousStates", |f| {
            f.get_number_of_continuous_states
        })
        .map(Some)
    }

    fn number_of_event_indicators(&mut self) -> Result<Option<usize>, SlaveError> {
        self.count("fmi3GetNumberOfEventIndicators", |f| {
            f.get_number_of_event_indicators
        })
        .map(Some)
    }

    fn update_call(&self) -> &'static str {
        "fmi3UpdateDiscreteStates"
    }
}
