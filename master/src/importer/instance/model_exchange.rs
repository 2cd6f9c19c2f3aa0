//! The FMI 2.0 Model Exchange calls of an [`Instance`] made with `fmi2ModelExchange`.

use fmi2::abi::*;

use super::Instance;
use crate::importer::library::{Fmi2EventInfo, Fmi2GetVectorFn, Fmi2MeFunctions};
use crate::importer::model_exchange::{finite, EventUpdate, ModelExchange};
use crate::slave::SlaveError;

impl Instance {
    fn me_functions(&self, call: &'static str) -> Result<Fmi2MeFunctions, SlaveError> {
        self.functions(call)?;
        self.library
            .model_exchange_functions()
            .copied()
            .map_err(|e| self.error(call, "not exported", e.to_string()))
    }

    /// A vector the FMU fills: `n` values, each of which must be finite (a NaN in a
    /// derivative or an indicator would silently poison the solver).
    fn get_vector(
        &mut self,
        call: &'static str,
        what: &str,
        pick: fn(&Fmi2MeFunctions) -> Fmi2GetVectorFn,
        values: &mut [f64],
    ) -> Result<(), SlaveError> {
        let f = pick(&self.me_functions(call)?);
        // SAFETY: `values` holds `values.len()` reals for the FMU to write.
        self.call(call, |_, c| unsafe {
            f(c, values.as_mut_ptr(), values.len())
        })?;
        finite(self.name(), call, what, values)
    }
}

fn flag(value: Fmi2Boolean) -> bool {
    value != FMI2_FALSE
}

impl ModelExchange for Instance {
    fn set_time(&mut self, time: f64) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetTime";
        let f = self.me_functions(CALL)?.set_time;
        // SAFETY: a plain value.
        self.call(CALL, |_, c| unsafe { f(c, time) })
    }

    fn set_continuous_states(&mut self, states: &[f64]) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2SetContinuousStates";
        let f = self.me_functions(CALL)?.set_continuous_states;
        // SAFETY: `states` holds `states.len()` reals.
        self.call(CALL, |_, c| unsafe { f(c, states.as_ptr(), states.len()) })
    }

    fn get_derivatives(&mut self, derivatives: &mut [f64]) -> Result<(), SlaveError> {
        self.get_vector(
            "fmi2GetDerivatives",
            "derivative",
            |f| f.get_derivatives,
            derivatives,
        )
    }

    fn get_event_indicators(&mut self, indicators: &mut [f64]) -> Result<(), SlaveError> {
        if indicators.is_empty() {
            return Ok(());
        }
        self.get_vector(
            "fmi2GetEventIndicators",
            "event indicator",
            |f| f.get_event_indicators,
            indicators,
        )
    }

    fn get_continuous_states(&mut self, states: &mut [f64]) -> Result<(), SlaveError> {
        self.get_vector(
            "fmi2GetContinuousStates",
            "state",
            |f| f.get_continuous_states,
            states,
        )
    }

    fn get_nominals_of_continuous_states(
        &mut self,
        nominals: &mut [f64],
    ) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2GetNominalsOfContinuousStates";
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
        const CALL: &str = "fmi2EnterEventMode";
        let f = self.me_functions(CALL)?.enter_event_mode;
        // SAFETY: the component is live.
        self.call(CALL, |_, c| unsafe { f(c) })
    }

    fn update_discrete_states(&mut self) -> Result<EventUpdate, SlaveError> {
        const CALL: &str = "fmi2NewDiscreteStates";
        let f = self.me_functions(CALL)?.new_discrete_states;
        let mut info = Fmi2EventInfo::default();
        // SAFETY: the FMU fills one fmi2EventInfo.
        self.call(CALL, |_, c| unsafe { f(c, &mut info) })?;
        let next = flag(info.next_event_time_defined).then_some(info.next_event_time);
        if let Some(t) = next.filter(|t| !t.is_finite()) {
            return Err(self.error(
                CALL,
                "a next event time that is not finite",
                format!("nextEventTime = {t}"),
            ));
        }
        Ok(EventUpdate {
            discrete_states_need_update: flag(info.new_discrete_states_needed),
            terminate_simulation: flag(info.terminate_simulation),
            nominals_changed: flag(info.nominals_of_continuous_states_changed),
            values_changed: flag(info.values_of_continuous_states_changed),
            next_event_time: next,
        })
    }

    fn enter_continuous_time_mode(&mut self) -> Result<(), SlaveError> {
        const CALL: &str = "fmi2EnterContinuousTimeMode";
        let f = self.me_functions(CALL)?.enter_continuous_time_mode;
        // SAFETY: the component is live.
        self.call(CALL, |_, c| unsafe { f(c) })
    }

    fn completed_integrator_step(
        &mut self,
        no_set_fmu_state_prior: bool,
    ) -> Result<(bool, bool), SlaveError> {
        const CALL: &str = "fmi2CompletedIntegratorStep";
        let f = self.me_functions(CALL)?.completed_integrator_step;
        let mut enter_event_mode = FMI2_FALSE;
        let mut terminate = FMI2_FALSE;
        let no_set = if no_set_fmu_state_prior {
            FMI2_TRUE
        } else {
            FMI2_FALSE
        };
        // SAFETY: a plain value and two out-pointers to locals.
        self.call(CALL, |_, c| unsafe {
            f(c, no_set, &mut enter_event_mode, &mut terminate)
        })?;
        Ok((flag(enter_event_mode), flag(terminate)))
    }

    fn update_call(&self) -> &'static str {
        "fmi2NewDiscreteStates"
    }
}
