//! The stable identifiers of every refusal, as the API's error bodies carry them.

use serde::Serialize;

macro_rules! error_codes {
    ($($code:ident => $text:literal,)*) => {
        /// A stable snake_case identifier of why a request was refused, e.g. `invalid_theta`.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
        #[serde(rename_all = "snake_case")]
        pub enum ErrorCode {
            $($code,)*
        }

        impl ErrorCode {
            pub const ALL: &[ErrorCode] = &[$(ErrorCode::$code,)*];

            /// The code on the wire.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(ErrorCode::$code => $text,)*
                }
            }
        }
    };
}

error_codes! {
    BackupExists => "backup_exists",
    ConflictingResult => "conflicting_result",
    DuplicateTau => "duplicate_tau",
    Forbidden => "forbidden",
    IdempotencyInFlight => "idempotency_in_flight",
    IdempotencyKeyReused => "idempotency_key_reused",
    Internal => "internal",
    InvalidCount => "invalid_count",
    InvalidDimension => "invalid_dimension",
    InvalidDiscretization => "invalid_discretization",
    InvalidExport => "invalid_export",
    InvalidForm => "invalid_form",
    InvalidIdempotencyKey => "invalid_idempotency_key",
    InvalidLease => "invalid_lease",
    InvalidName => "invalid_name",
    InvalidPoints => "invalid_points",
    InvalidQuery => "invalid_query",
    InvalidReason => "invalid_reason",
    InvalidRequest => "invalid_request",
    InvalidSpec => "invalid_spec",
    InvalidTau => "invalid_tau",
    InvalidTheta => "invalid_theta",
    InvalidValue => "invalid_value",
    InvalidWorker => "invalid_worker",
    InvalidY => "invalid_y",
    InvalidYVar => "invalid_y_var",
    MalformedJson => "malformed_json",
    MethodNotAllowed => "method_not_allowed",
    ModelNotReady => "model_not_ready",
    NotFound => "not_found",
    PayloadTooLarge => "payload_too_large",
    RouteNotFound => "route_not_found",
    StorageUnavailable => "storage_unavailable",
    StudyExists => "study_exists",
    StudyNotFound => "study_not_found",
    TauAboveTrial => "tau_above_trial",
    TrialFinished => "trial_finished",
    TrialNotFound => "trial_not_found",
    TrialTaken => "trial_taken",
    Unauthorized => "unauthorized",
    UnreadableBody => "unreadable_body",
    UnsupportedExport => "unsupported_export",
    UnsupportedMediaType => "unsupported_media_type",
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The wire text written out and serde's snake_case of the variant name agree, so the
    /// code is the same however it is written.
    #[test]
    fn each_code_serialises_as_its_wire_text() {
        for &code in ErrorCode::ALL {
            let json = serde_json::to_string(&code).unwrap();
            assert_eq!(json, format!("\"{}\"", code.as_str()));
        }
        assert_eq!(ErrorCode::InvalidYVar.as_str(), "invalid_y_var");
    }
}
