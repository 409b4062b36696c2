//! The Model Exchange calls of an instance of either FMI version
//! ([`Versioned`]), for the master's solvers ([`crate::me`]): FMI 2.0 through the
//! `fmi` crate, FMI 3.0 through [`Fmi3Instance`](crate::fmi3_instance::Fmi3Instance).
//! The calls both interfaces share are [`Versioned`]'s.

pub use crate::versioned::Versioned;
use crate::versioned::{st2, st3, R};
use fmi::{
    fmi2::instance::{InstanceME, ModelExchange},
    EventFlags,
};

/// What the event iteration's one call reported: FMI 2.0's `fmi2NewDiscreteStates`,
/// FMI 3.0's `fmi3UpdateDiscreteStates`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Discrete {
    pub need_update: bool,
    pub terminate: bool,
    pub next_event_time: Option<f64>,
}

/// A Model Exchange instance of either version.
pub type MeInstance = Versioned<InstanceME>;

impl MeInstance {
    pub fn set_time(&mut self, t: f64) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.set_time(t)),
            Versioned::Fmi3(i) => st3(i.set_time(t)),
        }
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.set_continuous_states(x)),
            Versioned::Fmi3(i) => st3(i.set_continuous_states(x)),
        }
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.get_derivatives(dx)),
            Versioned::Fmi3(i) => st3(i.get_derivatives(dx)),
        }
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.get_continuous_states(x)),
            Versioned::Fmi3(i) => st3(i.get_continuous_states(x)),
        }
    }

    pub fn get_nominals(&mut self, x: &mut [f64]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.get_nominals_of_continuous_states(x)),
            Versioned::Fmi3(i) => st3(i.get_nominals(x)),
        }
    }

    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> R {
        if z.is_empty() {
            return Ok(());
        }
        match self {
            Versioned::Fmi2(i) => match i.get_event_indicators(z) {
                Ok(true) => Ok(()),
                Ok(false) => Err("fmi2Discard".into()),
                Err(e) => Err(e.to_string()),
            },
            Versioned::Fmi3(i) => st3(i.get_event_indicators(z)),
        }
    }

    pub fn enter_event_mode(&mut self) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.enter_event_mode()),
            Versioned::Fmi3(i) => st3(i.enter_event_mode()),
        }
    }

    pub fn enter_continuous_time_mode(&mut self) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.enter_continuous_time_mode()),
            Versioned::Fmi3(i) => st3(i.enter_continuous_time_mode()),
        }
    }

    pub fn update_discrete_states(&mut self) -> std::result::Result<Discrete, String> {
        match self {
            Versioned::Fmi2(i) => {
                let mut flags = EventFlags::default();
                st2(i.new_discrete_states(&mut flags))?;
                Ok(Discrete {
                    need_update: flags.discrete_states_need_update,
                    terminate: flags.terminate_simulation,
                    next_event_time: flags.next_event_time,
                })
            }
            Versioned::Fmi3(i) => {
                let (s, d) = i.update_discrete_states();
                st3(s).map(|_| d)
            }
        }
    }

    /// (enterEventMode, terminateSimulation).
    pub fn completed_integrator_step(&mut self) -> std::result::Result<(bool, bool), String> {
        match self {
            Versioned::Fmi2(i) => {
                let (mut event, mut stop) = (false, false);
                st2(i.completed_integrator_step(true, &mut event, &mut stop))?;
                Ok((event, stop))
            }
            Versioned::Fmi3(i) => {
                let (s, event, stop) = i.completed_integrator_step();
                st3(s).map(|_| (event, stop))
            }
        }
    }
}
