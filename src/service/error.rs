//! Why a service operation did not happen: the store's, the engine's or the specification's
//! refusal as it was, or one of the service's own.

use crate::engine::EngineError;
use crate::space::SpecError;
use crate::store::StoreError;

#[derive(Debug, Clone, thiserror::Error)]
pub(crate) enum ServiceError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error("no study named {0:?}")]
    StudyNotFound(String),
    /// A bug: the model computation panicked, or a stored row cannot be read back.
    #[error("{0}")]
    Internal(String),
}

pub(crate) type ServiceResult<T> = Result<T, ServiceError>;
