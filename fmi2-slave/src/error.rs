//! Why an FMI call fails: the plumbing's errors, one variant per kind. The `Display` of
//! each is the one line the instance logs with `fmi2Error`, naming the function.
//!
//! A model speaks in text: [`Model`](crate::Model)'s methods return their message as a
//! `String`, which the plumbing puts into [`Error::Model`] with the call it failed in.

use crate::instance::{FmiState, States};
use crate::{serial, Api};

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The call is not allowed in the instance's state (FMI 2.0, section 4.2.4).
    #[error("{func} is not allowed in state {} (allowed in: {})", .api.state_name(*.state), .api.states(*.allowed))]
    State { api: Api, func: &'static str, state: FmiState, allowed: States },
    /// A call that every state but Fatal allows.
    #[error("{func} is not allowed in state Fatal")]
    Fatal { func: &'static str },
    /// An argument outside the function's contract: a NULL array or out-pointer, a
    /// time or step that is not finite or does not follow on, an unknown log category,
    /// an FMU state this instance did not make, a buffer too small.
    #[error("{0}")]
    Argument(String),
    /// A value reference a getter or setter refuses: not a variable of the model, of
    /// another type, not settable in this state, outside its range, or refused by the
    /// model's input check; nothing was applied.
    #[error("{0}")]
    Variable(String),
    /// The model refused its parameters or a tunable change, or failed a step: its own
    /// message, in the context of the call.
    #[error("{0}")]
    Model(String),
    /// `fmi2DeSerializeFMUstate` refused the bytes.
    #[error("{func}: rejected: {reason}")]
    Rejected { func: &'static str, reason: Box<serial::Error> },
    /// A function this FMU exports but does not support (its capability flag is false).
    #[error("{0}")]
    Unsupported(String),
    /// The plumbing found its own bookkeeping broken (no model after initialisation).
    #[error("{0}")]
    Internal(&'static str),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instance::allowed;

    #[test]
    fn a_state_error_names_the_call_the_state_and_where_the_call_is_allowed() {
        // (What a Co-Simulation instance reports: the allowed states of its interface.)
        let e = Error::State {
            api: Api::Fmi2,
            func: "fmi2Terminate",
            state: FmiState::Instantiated,
            allowed: allowed::TERMINATE.and(allowed::CO_SIMULATION),
        };
        assert_eq!(
            e.to_string(),
            "fmi2Terminate is not allowed in state Instantiated (allowed in: StepComplete, StepFailed)"
        );
        let e = Error::State {
            api: Api::Fmi3,
            func: "fmi3Terminate",
            state: FmiState::Instantiated,
            allowed: allowed::TERMINATE.and(allowed::CO_SIMULATION),
        };
        assert_eq!(e.to_string(), "fmi3Terminate is not allowed in state Instantiated (allowed in: StepMode)");
        let e = Error::Rejected { func: "fmi2DeSerializeFMUstate", reason: Box::new(serial::Error::Checksum) };
        assert_eq!(
            e.to_string(),
            "fmi2DeSerializeFMUstate: rejected: checksum mismatch: the bytes were truncated or altered"
        );
    }
}
