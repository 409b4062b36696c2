//! Which FMI version's C API an instance was made through: FMI 2.0 or FMI 3.0
//! (Co-Simulation or Model Exchange in either). One [`Instance`](crate::Instance) serves both; what differs is named
//! here: the functions' names in messages, the states' names, and the magic number of
//! a serialised FMU state (a state of one edition is refused by name by the other).

use crate::instance::{FmiState, States};
use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Api {
    #[default]
    Fmi2,
    Fmi3,
}

impl Api {
    /// The version as the standard writes it.
    pub fn version(self) -> &'static str {
        match self {
            Api::Fmi2 => "FMI 2.0",
            Api::Fmi3 => "FMI 3.0",
        }
    }

    /// The name of the call `fmi2_name` in this API: the FMI 3.0 function that does
    /// what the FMI 2.0 one does (`fmi2SetupExperiment` and `fmi2EnterInitializationMode`
    /// are one call there, `fmi3EnterInitializationMode`).
    pub fn name(self, fmi2_name: &str) -> &str {
        if self == Api::Fmi2 {
            return fmi2_name;
        }
        model_description::fmi3_function(fmi2_name)
    }

    /// The name of `s` in this API's state machine (FMI 3.0 calls FMI 2.0's
    /// stepComplete "Step Mode"; its failed and canceled steps do not exist there).
    pub fn state_name(self, s: FmiState) -> &'static str {
        match (self, s) {
            (Api::Fmi3, FmiState::StepComplete) => "StepMode",
            (_, s) => s.name(),
        }
    }

    /// The states of `set`, `", "`-separated, as this API names them.
    pub fn states(self, set: States) -> StateList {
        StateList(self, set)
    }

    /// The first 8 bytes of a state this API serialises.
    pub fn state_magic(self) -> &'static [u8; 8] {
        match self {
            Api::Fmi2 => crate::serial::MAGIC,
            Api::Fmi3 => crate::serial::MAGIC_FMI3,
        }
    }
}

/// [`Api::states`]: the states of an API that exist in it.
pub struct StateList(Api, States);

impl fmt::Display for StateList {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let StateList(api, set) = *self;
        let mut first = true;
        for s in set.iter() {
            if api == Api::Fmi3 && matches!(s, FmiState::StepFailed | FmiState::StepCanceled) {
                continue;
            }
            if !first {
                f.write_str(", ")?;
            }
            first = false;
            f.write_str(api.state_name(s))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instance::allowed;

    #[test]
    fn fmi3_names_the_calls_and_states_of_its_own_standard() {
        assert_eq!(Api::Fmi2.name("fmi2DoStep"), "fmi2DoStep");
        assert_eq!(Api::Fmi3.name("fmi2DoStep"), "fmi3DoStep");
        assert_eq!(Api::Fmi3.name("fmi2SetupExperiment"), "fmi3EnterInitializationMode");
        assert_eq!(Api::Fmi3.name("fmi2DeSerializeFMUstate"), "fmi3DeserializeFMUState");
        assert_eq!(Api::Fmi3.name("fmi2GetDerivatives"), "fmi3GetContinuousStateDerivatives");
        assert_eq!(Api::Fmi3.name("fmi2NewDiscreteStates"), "fmi3UpdateDiscreteStates");
        // (The sets a Co-Simulation instance reports: those of its interface, the Model
        // Exchange states left out.)
        let cs_terminate = allowed::TERMINATE.and(allowed::CO_SIMULATION);
        assert_eq!(Api::Fmi2.states(cs_terminate).to_string(), "StepComplete, StepFailed");
        assert_eq!(Api::Fmi3.states(cs_terminate).to_string(), "StepMode");
        assert_ne!(Api::Fmi2.state_magic(), Api::Fmi3.state_magic());
    }
}
