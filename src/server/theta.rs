//! θ on the wire, both ways: requests give `theta` (an array in space order) or `params` (an
//! object keyed by parameter name), and every answer that carries θ gives both. Conversion to
//! and from the engine's numeric form is the space's (`space::value`).

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::error::AppError;
use crate::error_code::ErrorCode;
use crate::space::{ParamValue, Params, Space};

/// θ as an answer gives it.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub(crate) struct ThetaView {
    /// In space order: a number for a float, an integer for an int, a string for a category.
    pub(crate) theta: Vec<ParamValue>,
    /// The same values keyed by parameter name.
    #[schema(value_type = std::collections::BTreeMap<String, ParamValue>)]
    pub(crate) params: Params,
}

impl ThetaView {
    pub(crate) fn new(space: &Space, theta: &[f64]) -> ThetaView {
        ThetaView {
            theta: space.values(theta),
            params: space.params_of(theta),
        }
    }
}

/// One θ of a list (a discretization): the array in space order or the object by name.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(untagged)]
pub(crate) enum ThetaIn {
    Values(Vec<ParamValue>),
    #[schema(value_type = std::collections::BTreeMap<String, ParamValue>)]
    Named(Params),
}

impl ThetaIn {
    pub(crate) fn parse(self, space: &Space) -> Result<Vec<f64>, AppError> {
        Ok(match self {
            ThetaIn::Values(v) => space.theta_from_values(&v)?,
            ThetaIn::Named(p) => space.theta_from_params(&p)?,
        })
    }
}

/// The θ of a request that gives `theta` or `params`: exactly one of them.
pub(crate) fn parse_either(
    space: &Space,
    theta: Option<Vec<ParamValue>>,
    params: Option<Params>,
) -> Result<Vec<f64>, AppError> {
    match (theta, params) {
        (Some(v), None) => ThetaIn::Values(v).parse(space),
        (None, Some(p)) => ThetaIn::Named(p).parse(space),
        (Some(_), Some(_)) => Err(AppError::invalid(
            ErrorCode::InvalidTheta,
            "give theta or params, not both",
        )),
        (None, None) => Err(AppError::invalid(
            ErrorCode::InvalidTheta,
            "give theta (an array in space order) or params (an object by name)",
        )),
    }
}
