//! One coordinate of the space Θ as the user declares it: a float or an integer in [low, high]
//! (on a linear or a log scale), or one of a few named choices. A parameter without `type` is a
//! float, so specifications written before parameter types read as they always did.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::SpecError;

/// Bounds lie within ±1e100 and high − low ≥ 1e-100 (the GP works in squared distances over
/// squared widths, which must stay finite).
pub const MAX_BOUND: f64 = 1e100;
pub const MIN_WIDTH: f64 = 1e-100;
/// Integer bounds stay where every integer is exactly an f64 (2^53).
pub const MAX_INT_BOUND: f64 = 9_007_199_254_740_992.0;
/// A log-scale parameter spans at least this much in ln(high / low), so its width in the
/// model's coordinates is not zero.
pub const MIN_LOG_WIDTH: f64 = 1e-9;
/// A categorical parameter has 1 to 64 distinct non-empty choices of at most 200 characters.
pub const MAX_CHOICES: usize = 64;
pub const MAX_CHOICE_LEN: usize = 200;

/// What kind of values a parameter takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum ParamType {
    #[default]
    Float,
    Int,
    Categorical,
}

impl ParamType {
    fn is_float(&self) -> bool {
        *self == ParamType::Float
    }
}

/// How a numeric parameter is spread: `log` means the model and the space-filling designs work
/// in ln θ (for values spanning decades); it needs low > 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    #[default]
    Linear,
    Log,
}

impl Scale {
    fn is_linear(&self) -> bool {
        *self == Scale::Linear
    }
}

/// One parameter of Θ: `{"name", "type"?: "float", "low", "high", "scale"?}`, the same with
/// `"type": "int"` (integer bounds), or `{"name", "type": "categorical", "choices": [..]}`.
/// Without `type` a parameter is a float on a linear scale, as before parameter types existed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Param {
    #[schema(min_length = 1)]
    pub name: String,
    /// `float` (the default), `int` or `categorical`.
    #[serde(rename = "type", default, skip_serializing_if = "ParamType::is_float")]
    pub kind: ParamType,
    /// Float and int only (required there): within ±1e100 and high − low ≥ 1e-100; integers
    /// within ±2^53 for int; > 0 on a log scale.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(minimum = -1e100, maximum = 1e100)]
    pub low: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(minimum = -1e100, maximum = 1e100)]
    pub high: Option<f64>,
    /// Float and int only: `linear` (the default) or `log` (needs low > 0 and
    /// ln(high / low) ≥ 1e-9).
    #[serde(default, skip_serializing_if = "Scale::is_linear")]
    pub scale: Scale,
    /// Categorical only (required there): 1 to 64 distinct non-empty strings of at most 200
    /// characters. A choice travels as its string; the engine holds its index.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(min_items = 1, max_items = 64)]
    pub choices: Option<Vec<String>>,
}

impl Param {
    /// A float on a linear scale: what every parameter was before parameter types.
    pub fn float(name: &str, low: f64, high: f64) -> Param {
        Param {
            name: name.into(),
            kind: ParamType::Float,
            low: Some(low),
            high: Some(high),
            scale: Scale::Linear,
            choices: None,
        }
    }

    pub fn int(name: &str, low: i64, high: i64) -> Param {
        Param {
            kind: ParamType::Int,
            ..Param::float(name, low as f64, high as f64)
        }
    }

    pub fn categorical(name: &str, choices: &[&str]) -> Param {
        Param {
            name: name.into(),
            kind: ParamType::Categorical,
            low: None,
            high: None,
            scale: Scale::Linear,
            choices: Some(choices.iter().map(|c| c.to_string()).collect()),
        }
    }

    pub fn log(self) -> Param {
        Param {
            scale: Scale::Log,
            ..self
        }
    }

    /// The lowest value of the engine's numeric form (a categorical's first index, 0).
    pub fn lo(&self) -> f64 {
        self.low.unwrap_or(0.0)
    }

    /// The highest value of the engine's numeric form (a categorical's last index).
    pub fn hi(&self) -> f64 {
        match &self.choices {
            Some(c) => (c.len() - 1) as f64,
            None => self.high.unwrap_or(0.0),
        }
    }

    /// high − low in the engine's numeric form.
    pub fn width(&self) -> f64 {
        self.hi() - self.lo()
    }

    /// True when only whole numbers are valid values (int, and a categorical's index).
    pub fn is_discrete(&self) -> bool {
        self.kind != ParamType::Float
    }

    pub fn is_log(&self) -> bool {
        self.scale == Scale::Log
    }

    /// The choices of a categorical parameter (empty otherwise).
    pub fn choice_names(&self) -> &[String] {
        self.choices.as_deref().unwrap_or(&[])
    }

    /// A value of the numeric form as the user reads it: a choice's name, an int's digits, a
    /// float's shortest round-trip form.
    pub fn value_text(&self, x: f64) -> String {
        match self.kind {
            ParamType::Categorical => {
                let names = self.choice_names();
                names[(x as usize).min(names.len() - 1)].clone()
            }
            ParamType::Int => format!("{}", x as i64),
            ParamType::Float => format!("{x}"),
        }
    }

    /// What values the parameter takes, for tables: "[low, high]", "integers in [low, high]"
    /// or the choices, with "log" where it applies.
    pub fn domain_text(&self) -> String {
        let log = if self.is_log() { ", log scale" } else { "" };
        match self.kind {
            ParamType::Categorical => self.choice_names().join(" | "),
            ParamType::Int => format!("integers in [{}, {}]{log}", self.lo(), self.hi()),
            ParamType::Float => format!("[{}, {}]{log}", self.lo(), self.hi()),
        }
    }

    /// Checks every rule of the parameter's type (the name is checked by the space).
    pub(super) fn check(&self) -> Result<(), SpecError> {
        let bad = |why: String| {
            Err(SpecError::BadParam {
                name: self.name.clone(),
                why,
            })
        };
        if self.kind == ParamType::Categorical {
            if self.low.is_some() || self.high.is_some() || self.scale != Scale::Linear {
                return bad("a categorical parameter takes choices, not low, high or scale".into());
            }
            let Some(choices) = &self.choices else {
                return bad("a categorical parameter needs choices".into());
            };
            if choices.is_empty() || choices.len() > MAX_CHOICES {
                return bad(format!(
                    "choices must be 1 to {MAX_CHOICES} strings, not {}",
                    choices.len()
                ));
            }
            for (i, c) in choices.iter().enumerate() {
                if c.is_empty() || c.chars().count() > MAX_CHOICE_LEN {
                    return bad(format!(
                        "choice {i} must be 1 to {MAX_CHOICE_LEN} characters"
                    ));
                }
                if choices[..i].contains(c) {
                    return bad(format!("choice {c:?} appears twice"));
                }
            }
            return Ok(());
        }
        if self.choices.is_some() {
            return bad("only a categorical parameter takes choices".into());
        }
        let (Some(low), Some(high)) = (self.low, self.high) else {
            return bad("a float or int parameter needs low and high".into());
        };
        let inside = |x: f64| x.abs() <= MAX_BOUND;
        if !(inside(low) && inside(high) && high - low >= MIN_WIDTH) {
            return Err(SpecError::BadInterval {
                name: self.name.clone(),
                low,
                high,
            });
        }
        if self.kind == ParamType::Int {
            let whole = |x: f64| x.fract() == 0.0 && x.abs() <= MAX_INT_BOUND;
            if !(whole(low) && whole(high)) {
                return bad(format!(
                    "an int parameter needs integer bounds within ±2^53 (got low {low}, high {high})"
                ));
            }
        }
        if self.is_log() && !(low > 0.0 && (high / low).ln() >= MIN_LOG_WIDTH) {
            return bad(format!(
                "a log scale needs 0 < low and ln(high / low) >= {MIN_LOG_WIDTH:e} (got low {low}, high {high})"
            ));
        }
        Ok(())
    }
}
