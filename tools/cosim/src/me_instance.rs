//! A Model Exchange instance of either FMI version, behind one set of calls for the
//! master's solvers ([`crate::me`]): FMI 2.0 through the `fmi` crate, FMI 3.0 through
//! [`Fmi3Instance`]. Each call's result is `Ok` (OK or Warning) or the status's name;
//! [`MeInstance::call`] names the call in the instance's own version.

use crate::fmi3_instance::Fmi3Instance;
use crate::fmu::st3;
use fmi::{
    fmi2::{
        instance::{Common, InstanceME, ModelExchange},
        Fmi2Error, Fmi2Res,
    },
    EventFlags,
};
use std::ffi::CString;

type R = std::result::Result<(), String>;

fn st2(r: std::result::Result<Fmi2Res, Fmi2Error>) -> R {
    r.map(|_| ()).map_err(|e| e.to_string())
}

/// What the event iteration's one call reported: FMI 2.0's `fmi2NewDiscreteStates`,
/// FMI 3.0's `fmi3UpdateDiscreteStates`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Discrete {
    pub need_update: bool,
    pub terminate: bool,
    pub next_event_time: Option<f64>,
}

/// Both hold their library's function table; one per Model Exchange element, so not boxed.
#[allow(clippy::large_enum_variant)]
pub enum MeInstance {
    Fmi2(InstanceME),
    Fmi3(Fmi3Instance),
}

impl MeInstance {
    /// The FMI 2.0 call `fmi2` as this instance's version names it.
    pub fn call(&self, fmi2: &'static str) -> &'static str {
        if let MeInstance::Fmi2(_) = self {
            return fmi2;
        }
        match fmi2 {
            "fmi2SetTime" => "fmi3SetTime",
            "fmi2SetContinuousStates" => "fmi3SetContinuousStates",
            "fmi2GetContinuousStates" => "fmi3GetContinuousStates",
            "fmi2GetDerivatives" => "fmi3GetContinuousStateDerivatives",
            "fmi2GetNominalsOfContinuousStates" => "fmi3GetNominalsOfContinuousStates",
            "fmi2GetEventIndicators" => "fmi3GetEventIndicators",
            "fmi2EnterEventMode" => "fmi3EnterEventMode",
            "fmi2NewDiscreteStates" => "fmi3UpdateDiscreteStates",
            "fmi2EnterContinuousTimeMode" => "fmi3EnterContinuousTimeMode",
            "fmi2CompletedIntegratorStep" => "fmi3CompletedIntegratorStep",
            "fmi2GetReal" => "fmi3GetFloat64",
            "fmi2GetInteger" => "fmi3GetInt32",
            "fmi2GetBoolean" => "fmi3GetBoolean",
            "fmi2GetString" => "fmi3GetString",
            "fmi2SetupExperiment" | "fmi2EnterInitializationMode" => "fmi3EnterInitializationMode",
            "fmi2ExitInitializationMode" => "fmi3ExitInitializationMode",
            "fmi2Terminate" => "fmi3Terminate",
            other => other,
        }
    }

    pub fn set_time(&mut self, t: f64) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.set_time(t)),
            MeInstance::Fmi3(i) => st3(i.set_time(t)),
        }
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.set_continuous_states(x)),
            MeInstance::Fmi3(i) => st3(i.set_continuous_states(x)),
        }
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.get_derivatives(dx)),
            MeInstance::Fmi3(i) => st3(i.get_derivatives(dx)),
        }
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.get_continuous_states(x)),
            MeInstance::Fmi3(i) => st3(i.get_continuous_states(x)),
        }
    }

    pub fn get_nominals(&mut self, x: &mut [f64]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.get_nominals_of_continuous_states(x)),
            MeInstance::Fmi3(i) => st3(i.get_nominals(x)),
        }
    }

    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> R {
        if z.is_empty() {
            return Ok(());
        }
        match self {
            MeInstance::Fmi2(i) => match i.get_event_indicators(z) {
                Ok(true) => Ok(()),
                Ok(false) => Err("fmi2Discard".into()),
                Err(e) => Err(e.to_string()),
            },
            MeInstance::Fmi3(i) => st3(i.get_event_indicators(z)),
        }
    }

    pub fn enter_event_mode(&mut self) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.enter_event_mode()),
            MeInstance::Fmi3(i) => st3(i.enter_event_mode()),
        }
    }

    pub fn enter_continuous_time_mode(&mut self) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.enter_continuous_time_mode()),
            MeInstance::Fmi3(i) => st3(i.enter_continuous_time_mode()),
        }
    }

    pub fn update_discrete_states(&mut self) -> std::result::Result<Discrete, String> {
        match self {
            MeInstance::Fmi2(i) => {
                let mut flags = EventFlags::default();
                st2(i.new_discrete_states(&mut flags))?;
                Ok(Discrete {
                    need_update: flags.discrete_states_need_update,
                    terminate: flags.terminate_simulation,
                    next_event_time: flags.next_event_time,
                })
            }
            MeInstance::Fmi3(i) => {
                let (s, d) = i.update_discrete_states();
                st3(s).map(|_| d)
            }
        }
    }

    /// (enterEventMode, terminateSimulation).
    pub fn completed_integrator_step(&mut self) -> std::result::Result<(bool, bool), String> {
        match self {
            MeInstance::Fmi2(i) => {
                let (mut event, mut stop) = (false, false);
                st2(i.completed_integrator_step(true, &mut event, &mut stop))?;
                Ok((event, stop))
            }
            MeInstance::Fmi3(i) => {
                let (s, event, stop) = i.completed_integrator_step();
                st3(s).map(|_| (event, stop))
            }
        }
    }

    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.get_real(vrs, out)),
            MeInstance::Fmi3(i) => st3(i.get_float64(vrs, out)),
        }
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.get_integer(vrs, out)),
            MeInstance::Fmi3(i) => st3(i.get_int32(vrs, out)),
        }
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.get_boolean(vrs, out)),
            MeInstance::Fmi3(i) => st3(i.get_boolean(vrs, out)),
        }
    }

    pub fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> R {
        match self {
            MeInstance::Fmi2(i) => {
                let mut buf = vec![CString::default(); vrs.len()];
                i.get_string(vrs, &mut buf).map_err(|e| e.to_string())?;
                for (o, c) in out.iter_mut().zip(buf) {
                    *o = c.to_string_lossy().into_owned();
                }
                Ok(())
            }
            MeInstance::Fmi3(i) => st3(i.get_string(vrs, out)),
        }
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.set_real(vrs, values)),
            MeInstance::Fmi3(i) => st3(i.set_float64(vrs, values)),
        }
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.set_integer(vrs, values)),
            MeInstance::Fmi3(i) => st3(i.set_int32(vrs, values)),
        }
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(i.set_boolean(vrs, values)),
            MeInstance::Fmi3(i) => st3(i.set_boolean(vrs, values)),
        }
    }

    pub fn set_string(&mut self, vrs: &[u32], values: &[CString]) -> R {
        match self {
            MeInstance::Fmi2(i) => i.set_string(vrs, values).map(|_| ()).map_err(|e| e.to_string()),
            MeInstance::Fmi3(i) => st3(i.set_string(vrs, values)),
        }
    }

    /// The experiment and initialisation mode: (the call that failed, why).
    pub fn enter_initialization_mode(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: f64,
    ) -> std::result::Result<(), (&'static str, String)> {
        match self {
            MeInstance::Fmi2(i) => {
                st2(i.setup_experiment(tolerance, start, Some(stop))).map_err(|e| ("fmi2SetupExperiment", e))?;
                st2(Common::enter_initialization_mode(i)).map_err(|e| ("fmi2EnterInitializationMode", e))
            }
            MeInstance::Fmi3(i) => {
                st3(i.enter_initialization_mode(tolerance, start, stop)).map_err(|e| ("fmi3EnterInitializationMode", e))
            }
        }
    }

    pub fn exit_initialization_mode(&mut self) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(Common::exit_initialization_mode(i)),
            MeInstance::Fmi3(i) => st3(i.exit_initialization_mode()),
        }
    }

    pub fn terminate(&mut self) -> R {
        match self {
            MeInstance::Fmi2(i) => st2(Common::terminate(i)),
            MeInstance::Fmi3(i) => st3(i.terminate()),
        }
    }
}
