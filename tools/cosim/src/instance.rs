//! What the master needs of a co-simulation instance: the FMI 2.0 Co-Simulation calls
//! it makes, by value reference and type. The importer's [`crate::fmu::Slave`]
//! implements it over an FMU's binary; anything else that implements it (an in-process
//! model, a test's toy) runs in the same master.

use crate::error::{fail, Error, ErrorKind, Result};
use crate::variables::{Kind, Value, Var};

/// How a communication step ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepEnd {
    Done,
    /// The instance asked to end the simulation at this time (FMI 2.0 `fmi2Terminated`
    /// after `fmi2Discard`; the time is its `fmi2LastSuccessfulTime`).
    Terminated(f64),
}

/// One instance in a system, in the FMI 2.0 Co-Simulation call sequence: values set,
/// [`Instance::setup`] (setup experiment, enter initialisation mode), values exchanged,
/// [`Instance::exit_init`], then [`Instance::do_step`] from each communication point,
/// and [`Instance::terminate`]. Booleans are FMI's `fmi2Boolean` (0 or 1), Integers and
/// Enumerations `i32`.
pub trait Instance {
    /// The instance name (the element's name in the system).
    fn name(&self) -> &str;
    /// The variables, as the model description declares them.
    fn variables(&self) -> &[Var];
    /// The variable called `name`.
    fn var(&self, name: &str) -> Result<&Var> {
        match self.variables().iter().find(|v| v.name == name) {
            Some(v) => Ok(v),
            None => fail!(Connection, "{} has no variable '{name}'", self.name()),
        }
    }

    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()>;
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()>;
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()>;
    /// Reads String variables (copies: an FMU's buffer lives only until its next call).
    fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> Result<()>;
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()>;
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()>;
    fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Result<()>;
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()>;

    /// One value, converted to the variable's type ([`scalar`]).
    fn set(&mut self, var: &Var, value: &Value) -> Result<()> {
        let vr = [var.vr];
        match scalar(self.name(), var, value)? {
            Scalar::Real(x) => self.set_real(&vr, &[x]),
            Scalar::Integer(i) => self.set_integer(&vr, &[i]),
            Scalar::Boolean(b) => self.set_boolean(&vr, &[b as i32]),
            Scalar::String(s) => self.set_string(&vr, &[s]),
        }
    }

    /// `fmi2SetupExperiment(start, stop)` and `fmi2EnterInitializationMode`.
    fn setup(&mut self, start: f64, stop: f64) -> Result<()>;
    fn exit_init(&mut self) -> Result<()>;
    /// One communication step from `t` by `h`.
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepEnd>;
    fn terminate(&mut self) -> Result<()>;

    /// The times of the events the instance reported since the last call (FMI 3.0: its
    /// early returns from steps), in order. None for most instances.
    fn take_events(&mut self) -> Vec<f64> {
        Vec::new()
    }
}

/// A value in the form the variable's type takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scalar<'v> {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(&'v str),
}

/// `value` for `var`: any number for a Real, a whole number for an Integer or an
/// Enumeration, 0/1 or a Boolean for a Boolean, text for a String; anything else is
/// refused naming the instance, the variable and the value.
pub fn scalar<'v>(instance: &str, var: &Var, value: &'v Value) -> Result<Scalar<'v>> {
    Ok(match (var.kind, value) {
        (Kind::String, Value::String(text)) => Scalar::String(text),
        (Kind::Real, Value::Real(_) | Value::Integer(_) | Value::Boolean(_)) => Scalar::Real(value.as_f64()),
        (Kind::Integer | Kind::Enumeration, Value::Integer(i)) => Scalar::Integer(*i),
        (Kind::Integer | Kind::Enumeration, Value::Real(x)) if x.fract() == 0.0 && x.abs() < 2.1e9 => {
            Scalar::Integer(*x as i32)
        }
        (Kind::Boolean, Value::Boolean(b)) => Scalar::Boolean(*b),
        (Kind::Boolean, Value::Real(x)) if *x == 0.0 || *x == 1.0 => Scalar::Boolean(*x == 1.0),
        (k, v) => {
            return Err(Error::new(ErrorKind::Settable(format!(
                "{instance}: cannot set the {} variable '{}' to {v:?}",
                k.name(),
                var.name
            ))))
        }
    })
}
