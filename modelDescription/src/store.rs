//! The values of all variables of one instance, indexed by value reference: what the
//! generated `Params::from_store` reads and `Outputs::write` writes, and what the FMI
//! plumbing (`fmi2-slave`) keeps per instance.

use crate::{ModelInfo, Start, Value, VarType};

#[derive(Debug, Clone)]
pub struct Store {
    info: &'static ModelInfo,
    values: Vec<Value>,
}

impl Store {
    /// Every variable at its start value from the model description (0, false or ""
    /// where it has none).
    pub fn from_start(info: &'static ModelInfo) -> Self {
        let values = info
            .variables
            .iter()
            .map(|v| match (v.ty, &v.start) {
                (VarType::Real, Some(Start::Real(x))) => Value::Real(*x),
                (VarType::Integer, Some(Start::Integer(i))) => Value::Integer(*i),
                (VarType::Boolean, Some(Start::Boolean(b))) => Value::Boolean(*b),
                (VarType::String, Some(Start::String(s))) => Value::String(s.to_string()),
                (VarType::Real, _) => Value::Real(0.0),
                (VarType::Integer, _) => Value::Integer(0),
                (VarType::Boolean, _) => Value::Boolean(false),
                (VarType::String, _) => Value::String(String::new()),
            })
            .collect();
        Store { info, values }
    }

    #[inline]
    pub fn info(&self) -> &'static ModelInfo {
        self.info
    }

    #[inline]
    pub fn values(&self) -> &[Value] {
        &self.values
    }

    #[inline]
    pub fn get(&self, vr: u32) -> Option<&Value> {
        self.info.index_of(vr).map(|i| &self.values[i])
    }

    /// A Real by value reference (NaN if `vr` is not a Real: generated constants are).
    #[inline]
    pub fn real(&self, vr: u32) -> f64 {
        match self.values.get(vr as usize) {
            Some(Value::Real(x)) => *x,
            _ => f64::NAN,
        }
    }

    #[inline]
    pub fn integer(&self, vr: u32) -> i32 {
        match self.values.get(vr as usize) {
            Some(Value::Integer(i)) => *i,
            _ => 0,
        }
    }

    #[inline]
    pub fn boolean(&self, vr: u32) -> bool {
        matches!(self.values.get(vr as usize), Some(Value::Boolean(true)))
    }

    /// Writes a Real output (no checks: for the model's own outputs).
    #[inline]
    pub fn set_real(&mut self, vr: u32, x: f64) {
        if let Some(Value::Real(slot)) = self.values.get_mut(vr as usize) {
            *slot = x;
        }
    }

    #[inline]
    pub fn set_integer(&mut self, vr: u32, i: i32) {
        if let Some(Value::Integer(slot)) = self.values.get_mut(vr as usize) {
            *slot = i;
        }
    }

    #[inline]
    pub fn set_boolean(&mut self, vr: u32, b: bool) {
        if let Some(Value::Boolean(slot)) = self.values.get_mut(vr as usize) {
            *slot = b;
        }
    }

    /// A String by value reference ("" if `vr` is not a String).
    #[inline]
    pub fn string(&self, vr: u32) -> &str {
        match self.values.get(vr as usize) {
            Some(Value::String(s)) => s,
            _ => "",
        }
    }

    /// Writes a String output (no checks: for the model's own outputs).
    #[inline]
    pub fn set_string(&mut self, vr: u32, text: &str) {
        if let Some(Value::String(slot)) = self.values.get_mut(vr as usize) {
            if slot != text {
                slot.clear();
                slot.push_str(text);
            }
        }
    }

    /// Replaces a value of the same type (the caller checked it; for the FMI plumbing).
    #[doc(hidden)]
    #[inline]
    pub fn put(&mut self, index: usize, v: Value) {
        self.values[index] = v;
    }

    /// Replaces a Real (the caller checked that variable `index` is one).
    #[inline(always)]
    #[doc(hidden)]
    pub fn put_real(&mut self, index: usize, x: f64) {
        if let Some(Value::Real(slot)) = self.values.get_mut(index) {
            *slot = x;
        }
    }

    /// Builds a store from deserialised values; they must match the variables' types.
    #[doc(hidden)]
    pub fn from_values(info: &'static ModelInfo, values: Vec<Value>) -> Result<Self, String> {
        if values.len() != info.variables.len() {
            return Err(format!("{} values for {} variables", values.len(), info.variables.len()));
        }
        for (v, x) in info.variables.iter().zip(&values) {
            if v.ty != x.ty() {
                return Err(format!("value of \"{}\" has the wrong type", v.name));
            }
        }
        Ok(Store { info, values })
    }
}
