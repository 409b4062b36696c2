//! An instance of either FMI version behind one set of calls: FMI 2.0 through the
//! `fmi` crate (`I`, its Co-Simulation or Model Exchange instance), FMI 3.0 through
//! [`Fmi3Instance`]. The calls both interfaces share are here, for the Co-Simulation
//! slave ([`crate::fmu::Slave`]) and the Model Exchange instance
//! ([`crate::me_instance`]) alike. Each call's result is `Ok` (OK or Warning) or the
//! status's name; [`Versioned::call`] names a call in the instance's own version.

use crate::fmi3_instance::Fmi3Instance;
use fmi::fmi2::{instance::Common, Fmi2Error, Fmi2Res};
use std::ffi::CString;

pub(crate) type R = std::result::Result<(), String>;

/// An FMI 2.0 call's result with the status named.
#[inline]
pub(crate) fn st2(r: std::result::Result<Fmi2Res, Fmi2Error>) -> R {
    r.map(|_| ()).map_err(|e| e.to_string())
}

/// An FMI 3.0 status as an FMI 2.0 call's result: OK and Warning go on, the others are
/// named.
#[inline]
pub(crate) fn st3(status: fmi::fmi3::binding::fmi3Status) -> R {
    match status {
        0 | 1 => Ok(()),
        2 => Err("fmi3Discard".into()),
        3 => Err("fmi3Error".into()),
        4 => Err("fmi3Fatal".into()),
        s => Err(format!("the status {s}, which FMI 3.0 does not define")),
    }
}

/// Both hold their library's function table (1.5 and 2.4 kB); there is one per element
/// of a system, so neither is boxed.
#[allow(clippy::large_enum_variant)]
pub enum Versioned<I> {
    Fmi2(I),
    Fmi3(Fmi3Instance),
}

// The master is generic over `Instance`, so it is compiled in the crate that uses it;
// the per-step calls are `#[inline]` so that they inline into its loop across the
// crate boundary.
impl<I: Common> Versioned<I> {
    /// The FMI 2.0 call `fmi2` as this instance's version names it.
    pub fn call(&self, fmi2: &'static str) -> &'static str {
        match self {
            Versioned::Fmi2(_) => fmi2,
            Versioned::Fmi3(_) => model_description::fmi3_function(fmi2),
        }
    }

    #[inline]
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.get_real(vrs, out)),
            Versioned::Fmi3(i) => st3(i.get_float64(vrs, out)),
        }
    }

    #[inline]
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.get_integer(vrs, out)),
            Versioned::Fmi3(i) => st3(i.get_int32(vrs, out)),
        }
    }

    #[inline]
    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.get_boolean(vrs, out)),
            Versioned::Fmi3(i) => st3(i.get_boolean(vrs, out)),
        }
    }

    /// Copies of the strings.
    pub fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> R {
        match self {
            Versioned::Fmi2(i) => {
                let mut buf = vec![CString::default(); vrs.len()];
                let r = i.get_string(vrs, &mut buf).map(|_| ()).map_err(|e| e.to_string());
                for (o, c) in out.iter_mut().zip(buf) {
                    *o = c.to_string_lossy().into_owned();
                }
                r
            }
            Versioned::Fmi3(i) => st3(i.get_string(vrs, out)),
        }
    }

    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.set_real(vrs, values)),
            Versioned::Fmi3(i) => st3(i.set_float64(vrs, values)),
        }
    }

    #[inline]
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.set_integer(vrs, values)),
            Versioned::Fmi3(i) => st3(i.set_int32(vrs, values)),
        }
    }

    #[inline]
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> R {
        match self {
            Versioned::Fmi2(i) => st2(i.set_boolean(vrs, values)),
            Versioned::Fmi3(i) => st3(i.set_boolean(vrs, values)),
        }
    }

    pub fn set_string(&mut self, vrs: &[u32], values: &[CString]) -> R {
        match self {
            Versioned::Fmi2(i) => i.set_string(vrs, values).map(|_| ()).map_err(|e| e.to_string()),
            Versioned::Fmi3(i) => st3(i.set_string(vrs, values)),
        }
    }

    /// The experiment and initialisation mode: `Err` names the call that failed, and why.
    pub fn enter_initialization_mode(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: f64,
    ) -> std::result::Result<(), (&'static str, String)> {
        match self {
            Versioned::Fmi2(i) => {
                st2(i.setup_experiment(tolerance, start, Some(stop))).map_err(|e| ("fmi2SetupExperiment", e))?;
                st2(Common::enter_initialization_mode(i)).map_err(|e| ("fmi2EnterInitializationMode", e))
            }
            Versioned::Fmi3(i) => {
                st3(i.enter_initialization_mode(tolerance, start, stop)).map_err(|e| ("fmi3EnterInitializationMode", e))
            }
        }
    }

    pub fn exit_initialization_mode(&mut self) -> R {
        match self {
            Versioned::Fmi2(i) => st2(Common::exit_initialization_mode(i)),
            Versioned::Fmi3(i) => st3(i.exit_initialization_mode()),
        }
    }

    pub fn terminate(&mut self) -> R {
        match self {
            Versioned::Fmi2(i) => st2(Common::terminate(i)),
            Versioned::Fmi3(i) => st3(i.terminate()),
        }
    }
}
