//! The Model Exchange calls of an instance (FMI 2.0, chapter 3): the host's solver sets
//! time and continuous states and reads derivatives; event mode is where tunable
//! parameters change. The model has no events of its own: no event indicators, no
//! time events, and its discrete states never need an update.
//!
//! Every call checks its state and arguments before it changes anything; a refused
//! call changes nothing (the states stay those of the last call that took them).

use super::{allowed, Core, Instance, Outcome, Status, S};
use crate::{Error, Model};
use model_description::{Causality, VarType};

/// What `fmi2NewDiscreteStates` reports (the fields of `fmi2EventInfo`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EventInfo {
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_of_continuous_states_changed: bool,
    pub values_of_continuous_states_changed: bool,
    pub next_event_time: Option<f64>,
}

/// The first non-finite value of `x`, as `(index, value)`.
fn non_finite(x: &[f64]) -> Option<(usize, f64)> {
    x.iter().copied().enumerate().find(|(_, v)| !v.is_finite())
}

impl<M: Model> Instance<M> {
    /// `nx` of a call on the continuous states: this model's number of states.
    fn check_nx(&self, func: &str, what: &str, n: usize) -> Result<(), Error> {
        let nx = M::STATES.len();
        if n == nx {
            Ok(())
        } else {
            Err(Error::Argument(format!(
                "{func}: {what} = {n}, but {} has {nx} continuous states; nothing done",
                M::info().model_name
            )))
        }
    }

    /// The model, built (once initialisation has begun, the states with it).
    fn built(&mut self, func: &str) -> Result<&mut Core<M>, Error> {
        self.ensure_model(func)?;
        Ok(&mut self.core)
    }

    /// Builds the model if its parameters changed, as a read of outputs would.
    fn ensure_model(&mut self, func: &str) -> Result<(), Error> {
        if self.core.model.is_none() || self.core.model_stale {
            self.ensure_outputs().map_err(|e| Error::Model(format!("{func}: cannot build the model: {e}")))?;
        }
        Ok(())
    }

    pub fn set_time(&mut self, t: f64) -> Outcome {
        const F: &str = "fmi2SetTime";
        let f = self.api.name(F);
        self.check_state(allowed::SET_TIME, F)?;
        if !t.is_finite() {
            return Err(Error::Argument(format!("{f}: time = {t} is not finite; the time stays {}", self.core.time)));
        }
        // Any time, earlier ones too: a solver steps back to retry or to find an event.
        self.core.time = t;
        self.core.outputs_dirty = true;
        Ok(Status::Ok)
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> Outcome {
        const F: &str = "fmi2SetContinuousStates";
        let f = self.api.name(F);
        self.check_state(allowed::SET_CONTINUOUS_STATES, F)?;
        self.check_nx(f, "nx", x.len())?;
        if let Some((k, v)) = non_finite(x) {
            return Err(Error::Argument(format!(
                "{f}: x[{k}] (\"{}\") = {v} is not a finite number; no state was changed",
                state_name::<M>(k)
            )));
        }
        self.core.x.copy_from_slice(x);
        self.core.outputs_dirty = true;
        Ok(Status::Ok)
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Outcome {
        const F: &str = "fmi2GetContinuousStates";
        let f = self.api.name(F);
        self.check_state(allowed::GET_CONTINUOUS_STATES, F)?;
        self.check_nx(f, "nx", x.len())?;
        let c = self.built(F)?;
        x.copy_from_slice(&c.x);
        Ok(Status::Ok)
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Outcome {
        const F: &str = "fmi2GetDerivatives";
        let f = self.api.name(F);
        self.check_state(allowed::GET_DERIVATIVES, F)?;
        self.check_nx(f, "nx", dx.len())?;
        let c = self.built(F)?;
        let model = c.model.as_mut().ok_or(Error::Internal("fmi2GetDerivatives: no model"))?;
        model.derivatives(&c.store, c.time, &c.x, dx);
        if let Some((k, v)) = non_finite(dx) {
            return Err(Error::Model(format!(
                "{f}: the derivative of \"{}\" is {v} at t = {} s (the states are too large for the model)",
                state_name::<M>(k),
                c.time
            )));
        }
        Ok(Status::Ok)
    }

    pub fn get_event_indicators(&mut self, n: usize) -> Outcome {
        const F: &str = "fmi2GetEventIndicators";
        let f = self.api.name(F);
        self.check_state(allowed::GET_CONTINUOUS_STATES, F)?;
        if n != 0 {
            return Err(Error::Argument(format!(
                "{f}: ni = {n}, but {} has no event indicators (numberOfEventIndicators=\"0\")",
                M::info().model_name
            )));
        }
        Ok(Status::Ok)
    }

    pub fn get_nominals(&mut self, nominals: &mut [f64]) -> Outcome {
        const F: &str = "fmi2GetNominalsOfContinuousStates";
        let f = self.api.name(F);
        self.check_state(allowed::GET_NOMINALS, F)?;
        self.check_nx(f, "nx", nominals.len())?;
        nominals.copy_from_slice(M::NOMINALS);
        Ok(Status::Ok)
    }

    pub fn enter_event_mode(&mut self) -> Outcome {
        self.check_state(allowed::ENTER_EVENT_MODE, "fmi2EnterEventMode")?;
        self.core.state = S::EventMode;
        Ok(Status::Ok)
    }

    /// `fmi2NewDiscreteStates`: the model has no discrete states; a tunable parameter
    /// set in this event mode was applied when it was set (the continuous states kept).
    pub fn new_discrete_states(&mut self) -> Result<EventInfo, Error> {
        self.check_state(allowed::NEW_DISCRETE_STATES, "fmi2NewDiscreteStates")?;
        Ok(EventInfo::default())
    }

    pub fn enter_continuous_time_mode(&mut self) -> Outcome {
        self.check_state(allowed::ENTER_CONTINUOUS_TIME_MODE, "fmi2EnterContinuousTimeMode")?;
        self.core.state = S::ContinuousTimeMode;
        Ok(Status::Ok)
    }

    /// `fmi2CompletedIntegratorStep`: (enterEventMode, terminateSimulation), never
    /// either (no state events, no step events).
    pub fn completed_integrator_step(&mut self) -> Result<(bool, bool), Error> {
        self.check_state(allowed::COMPLETED_INTEGRATOR_STEP, "fmi2CompletedIntegratorStep")?;
        Ok((false, false))
    }

    /// `fmi2GetDirectionalDerivative` of a Model Exchange instance: `dz = J dv`, the
    /// unknowns outputs or state derivatives, the knowns inputs or states.
    pub fn directional_derivative(&mut self, unknowns: &[u32], knowns: &[u32], dv: &[f64], dz: &mut [f64]) -> Outcome {
        const F: &str = "fmi2GetDirectionalDerivative";
        let f = self.api.name(F);
        self.check_state(allowed::DERIVATIVES, F)?;
        if !self.me || !M::DIRECTIONAL_DERIVATIVES {
            return Err(Error::Unsupported(format!(
                "{f}: not supported by {} as {}: providesDirectionalDerivative=\"false\"",
                M::info().model_identifier,
                if self.me { "Model Exchange" } else { "Co-Simulation" }
            )));
        }
        let info = M::info();
        let real = |vr: u32| info.index_of(vr).map(|i| &info.variables[i]).filter(|v| v.ty == VarType::Real);
        for &vr in unknowns {
            let ok = real(vr).is_some_and(|v| v.causality == Causality::Output) || M::DERIVATIVES.contains(&vr);
            if !ok {
                return Err(Error::Argument(format!(
                    "{f}: vUnknown_ref {vr} is not an output or a state derivative of {}",
                    info.model_name
                )));
            }
        }
        for (&vr, &d) in knowns.iter().zip(dv) {
            let ok = real(vr).is_some_and(|v| v.causality == Causality::Input) || M::STATES.contains(&vr);
            if !ok {
                return Err(Error::Argument(format!(
                    "{f}: vKnown_ref {vr} is not an input or a continuous state of {}",
                    info.model_name
                )));
            }
            if !d.is_finite() {
                return Err(Error::Argument(format!("{f}: dvKnown for value reference {vr} = {d} is not finite")));
            }
        }
        let c = self.built(F)?;
        let model = c.model.as_mut().ok_or(Error::Internal("fmi2GetDirectionalDerivative: no model"))?;
        model
            .directional_derivative(&c.store, c.time, &c.x, unknowns, knowns, dv, dz)
            .map_err(|e| Error::Model(format!("{f}: {e}")))?;
        Ok(Status::Ok)
    }
}

/// The name of continuous state `k`, for messages.
fn state_name<M: Model>(k: usize) -> &'static str {
    let info = M::info();
    M::STATES
        .get(k)
        .and_then(|&vr| info.index_of(vr))
        .map(|i| match &info.variables[i].name {
            std::borrow::Cow::Borrowed(s) => *s,
            std::borrow::Cow::Owned(_) => "?",
        })
        .unwrap_or("?")
}
