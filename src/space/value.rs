//! θ as the user writes and reads it: a number for a float, an integer for an int, a string
//! for a categorical parameter; as an array in space order (`theta`) or an object keyed by name
//! (`params`). The engine holds θ in its numeric form (an int as an integer-valued f64, a
//! category as its index); this file is the one place the two are converted.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::{ParamType, Space, SpecError};

/// One coordinate of θ on the wire: an integer (int parameters; accepted for floats too), a
/// number (float; an int also accepts a whole number such as 3.0) or a string (one of a
/// categorical parameter's choices).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[serde(untagged)]
pub enum ParamValue {
    Int(i64),
    Float(f64),
    Choice(String),
}

/// Read straight from the JSON token: an untagged derive would buffer every coordinate and
/// build an error for each float it first tries as an integer, on the hot path of `/observe`.
impl<'de> Deserialize<'de> for ParamValue {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = ParamValue;

            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or a string")
            }

            fn visit_i64<E>(self, v: i64) -> Result<ParamValue, E> {
                Ok(ParamValue::Int(v))
            }

            fn visit_u64<E>(self, v: u64) -> Result<ParamValue, E> {
                Ok(i64::try_from(v).map_or(ParamValue::Float(v as f64), ParamValue::Int))
            }

            fn visit_f64<E>(self, v: f64) -> Result<ParamValue, E> {
                Ok(ParamValue::Float(v))
            }

            fn visit_str<E>(self, v: &str) -> Result<ParamValue, E> {
                Ok(ParamValue::Choice(v.to_string()))
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// θ keyed by parameter name.
pub type Params = BTreeMap<String, ParamValue>;

impl Space {
    /// The engine's numeric θ of the user's values in space order, every rule checked.
    pub fn theta_from_values(&self, values: &[ParamValue]) -> Result<Vec<f64>, SpecError> {
        if values.len() != self.dim() {
            return Err(SpecError::ThetaLength {
                got: values.len(),
                want: self.dim(),
            });
        }
        let theta = values
            .iter()
            .enumerate()
            .map(|(index, v)| self.numeric(index, v))
            .collect::<Result<Vec<f64>, SpecError>>()?;
        self.check_theta(&theta)?;
        Ok(theta)
    }

    /// The engine's numeric θ of a `params` object: every parameter once, no other key.
    pub fn theta_from_params(&self, params: &Params) -> Result<Vec<f64>, SpecError> {
        if let Some(extra) = params
            .keys()
            .find(|k| !self.params().iter().any(|p| &p.name == *k))
        {
            return Err(SpecError::UnknownParam(extra.clone()));
        }
        let values = self
            .params()
            .iter()
            .map(|p| {
                params
                    .get(&p.name)
                    .cloned()
                    .ok_or_else(|| SpecError::MissingParam(p.name.clone()))
            })
            .collect::<Result<Vec<ParamValue>, SpecError>>()?;
        self.theta_from_values(&values)
    }

    /// The user's values of a numeric θ, in space order.
    pub fn values(&self, theta: &[f64]) -> Vec<ParamValue> {
        self.params()
            .iter()
            .zip(theta)
            .map(|(p, &x)| match p.kind {
                ParamType::Float => ParamValue::Float(x),
                ParamType::Int => ParamValue::Int(x as i64),
                ParamType::Categorical => {
                    let names = p.choice_names();
                    ParamValue::Choice(names[(x as usize).min(names.len() - 1)].clone())
                }
            })
            .collect()
    }

    /// The user's values of a numeric θ, keyed by parameter name.
    pub fn params_of(&self, theta: &[f64]) -> Params {
        self.params()
            .iter()
            .map(|p| p.name.clone())
            .zip(self.values(theta))
            .collect()
    }

    /// One coordinate's value as text (CSV cells, tables): a choice's name, an int's digits, a
    /// float's shortest round-trip form.
    pub fn value_text(&self, index: usize, x: f64) -> String {
        self.params()[index].value_text(x)
    }

    fn numeric(&self, index: usize, v: &ParamValue) -> Result<f64, SpecError> {
        let p = &self.params()[index];
        let wrong = |want: &str| SpecError::ThetaType {
            index,
            name: p.name.clone(),
            want: want.to_string(),
        };
        match (p.kind, v) {
            (ParamType::Categorical, ParamValue::Choice(c)) => {
                let names = p.choice_names();
                names
                    .iter()
                    .position(|n| n == c)
                    .map(|i| i as f64)
                    .ok_or_else(|| SpecError::UnknownChoice {
                        index,
                        name: p.name.clone(),
                        value: c.clone(),
                        choices: names.to_vec(),
                    })
            }
            (ParamType::Categorical, _) => Err(wrong("one of its choices (a string)")),
            (_, ParamValue::Choice(_)) => Err(wrong("a number")),
            (ParamType::Float, ParamValue::Int(i)) => Ok(*i as f64),
            (ParamType::Float, ParamValue::Float(x)) => Ok(*x),
            (ParamType::Int, ParamValue::Int(i)) => Ok(*i as f64),
            (ParamType::Int, ParamValue::Float(x)) if x.fract() == 0.0 => Ok(*x),
            (ParamType::Int, ParamValue::Float(x)) => Err(SpecError::ThetaNotInteger {
                index,
                name: p.name.clone(),
                value: *x,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::Param;
    use super::*;

    fn space() -> Space {
        Space::new(
            vec![
                Param::float("t", -1.0, 2.0),
                Param::int("n", 1, 8).log(),
                Param::categorical("metal", &["Fe", "Co", "Ni"]),
            ],
            vec![1],
            None,
        )
        .unwrap()
    }

    fn parse(json: &str) -> Vec<ParamValue> {
        serde_json::from_str(json).unwrap()
    }

    #[test]
    fn json_tokens_become_values_as_an_untagged_reading_would() {
        let big = u64::MAX.to_string();
        assert_eq!(
            parse(&format!(r#"[-3, 7, 0.25, 1e3, {big}, "Co"]"#)),
            vec![
                ParamValue::Int(-3),
                ParamValue::Int(7),
                ParamValue::Float(0.25),
                ParamValue::Float(1000.0),
                ParamValue::Float(u64::MAX as f64),
                ParamValue::Choice("Co".into()),
            ]
        );
        for bad in ["[true]", "[null]", "[[1]]", r#"[{"a": 1}]"#] {
            let err = serde_json::from_str::<Vec<ParamValue>>(bad).unwrap_err();
            assert!(
                err.to_string().contains("a number or a string"),
                "{bad}: {err}"
            );
        }
    }

    #[test]
    fn values_round_trip_through_json() {
        let s = space();
        let theta = s.theta_from_values(&parse(r#"[0.5, 3, "Ni"]"#)).unwrap();
        assert_eq!(theta, vec![0.5, 3.0, 2.0]);
        let back = serde_json::to_string(&s.values(&theta)).unwrap();
        assert_eq!(back, r#"[0.5,3,"Ni"]"#);
        let named = serde_json::to_string(&s.params_of(&theta)).unwrap();
        assert_eq!(named, r#"{"metal":"Ni","n":3,"t":0.5}"#);
        let from_named: Params = serde_json::from_str(&named).unwrap();
        assert_eq!(s.theta_from_params(&from_named).unwrap(), theta);
        // A float given as an integer, an int given as a whole float.
        assert_eq!(
            s.theta_from_values(&parse(r#"[2, 3.0, "Fe"]"#)).unwrap(),
            vec![2.0, 3.0, 0.0]
        );
    }

    #[test]
    fn refuses_values_the_parameter_cannot_take() {
        let s = space();
        let err = |json: &str| s.theta_from_values(&parse(json)).unwrap_err();
        assert!(matches!(
            err(r#"[0.5, 3.5, "Fe"]"#),
            SpecError::ThetaNotInteger { index: 1, .. }
        ));
        let unknown = err(r#"[0.5, 3, "Cu"]"#);
        assert!(matches!(unknown, SpecError::UnknownChoice { index: 2, .. }));
        assert!(
            unknown.to_string().contains(r#"["Fe", "Co", "Ni"]"#),
            "{unknown}"
        );
        assert!(matches!(
            err(r#"[0.5, 3, 1]"#),
            SpecError::ThetaType { index: 2, .. }
        ));
        assert!(matches!(
            err(r#"["0.5", 3, "Fe"]"#),
            SpecError::ThetaType { index: 0, .. }
        ));
        assert!(matches!(
            err(r#"[0.5, 9, "Fe"]"#),
            SpecError::ThetaOutside { index: 1, .. }
        ));
        assert!(matches!(
            err(r#"[0.5, 0, "Fe"]"#),
            SpecError::ThetaOutside { index: 1, .. }
        ));
        assert!(matches!(
            err(r#"[0.5, 3]"#),
            SpecError::ThetaLength { got: 2, want: 3 }
        ));
        let named = |json: &str| {
            s.theta_from_params(&serde_json::from_str(json).unwrap())
                .unwrap_err()
        };
        assert_eq!(
            named(r#"{"t": 0.5, "n": 3}"#),
            SpecError::MissingParam("metal".into())
        );
        assert_eq!(
            named(r#"{"t": 0.5, "n": 3, "metal": "Fe", "x": 1}"#),
            SpecError::UnknownParam("x".into())
        );
    }
}
