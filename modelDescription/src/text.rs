//! A variable's value from text: how a start value in the XML is read, and how the
//! tools read a value a user gives (`--set NAME=VALUE`), so that both accept the same
//! texts and say the same about the others.

use crate::{Item, Kind, Value};

/// Reads a value for the variable `name` of type `kind` from `text`: Real and Integer
/// numbers (an Integer also as `2.0` or `1e3`), Booleans `true/false/1/0` in any case,
/// an Enumeration's number or item name (`items`, of the type `declared_type`; any
/// number if it has none), any String (untrimmed). The error names the variable and
/// the text: `k is an Integer; "2.5" is not an integer`.
pub fn parse_value(
    name: &str,
    kind: Kind,
    declared_type: Option<&str>,
    items: &[Item],
    text: &str,
) -> Result<Value, String> {
    let n = name;
    let t = text.trim();
    match kind {
        Kind::Real => t.parse::<f64>().map(Value::Real).map_err(|_| format!("{n} is a Real; {text:?} is not a number")),
        Kind::Integer => {
            parse_integer(t).map(Value::Integer).map_err(|why| format!("{n} is an Integer; {text:?} {why}"))
        }
        Kind::Boolean => match t.to_ascii_lowercase().as_str() {
            "true" | "1" => Ok(Value::Boolean(true)),
            "false" | "0" => Ok(Value::Boolean(false)),
            _ => Err(format!("{n} is a Boolean; {text:?} is not one of true, false, 1, 0")),
        },
        Kind::String => Ok(Value::String(text.to_string())),
        Kind::Enumeration => {
            if let Some(item) = items.iter().find(|i| i.name == t) {
                return Ok(Value::Integer(item.value));
            }
            match parse_integer(t) {
                Ok(v) if items.is_empty() || items.iter().any(|i| i.value == v) => Ok(Value::Integer(v)),
                _ => {
                    let list: Vec<String> = items.iter().map(|i| format!("{} = {}", i.name, i.value)).collect();
                    let of = declared_type.map(|d| format!(" of type {d}")).unwrap_or_default();
                    Err(format!("{n} is an Enumeration{of}; {text:?} is not one of its items ({})", list.join(", ")))
                }
            }
        }
    }
}

fn parse_integer(t: &str) -> Result<i32, &'static str> {
    if let Ok(i) = t.parse::<i32>() {
        return Ok(i);
    }
    let digits = t.strip_prefix(['-', '+']).unwrap_or(t);
    if !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) {
        return Err("is outside the Integer range (32 bits)");
    }
    match t.parse::<f64>() {
        // 2.0 or 1e3 name an integer; 2.5 does not.
        Ok(x) if x.fract() == 0.0 && x.abs() <= i32::MAX as f64 => Ok(x as i32),
        Ok(x) if x.fract() == 0.0 => Err("is outside the Integer range (32 bits)"),
        _ => Err("is not an integer"),
    }
}
