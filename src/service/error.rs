//! The one error type of the service layer, and its one mapping to what a client sees
//! ([`Problem`]): REST and WebSocket both go through [`ServiceError::problem`].
use crate::error_chain::chain;
use crate::estimation::EstimationError;
use crate::problem::{Problem, ProblemCode, echo};
use crate::store::StoreError;

/// What the calibration service refuses or fails at.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The request's content is wrong; the text says what.
    #[error("{0}")]
    Invalid(String),
    /// The estimation layer refused the request's data.
    #[error("{context}{}", if context.is_empty() { "" } else { ": " })]
    Estimation {
        /// Where, e.g. `frame 3`; empty when the error says it all.
        context: String,
        #[source]
        source: EstimationError,
    },
    /// The request is well formed but its data cannot be used (a measured hand size
    /// outside the human range, an enrollment trial the model cannot take); the text
    /// says what. Answered 422.
    #[error("{0}")]
    Unprocessable(String),
    #[error("no {what} with id {}", echo(id))]
    NotFound { what: &'static str, id: String },
    #[error("{0}")]
    Conflict(String),
    /// Fewer base persons than `what` needs.
    #[error("{what} needs at least {need} base persons; the server has {got}")]
    InsufficientBasePersons {
        what: &'static str,
        got: usize,
        need: usize,
    },
    #[error("{0}")]
    Unauthorized(String),
    #[error("{0}")]
    Forbidden(String),
    #[error("the server already has its maximum of {max} streaming sessions")]
    TooManySessions { max: usize },
    /// The client has used up its allowance of `what` (a rate limit of
    /// [`crate::service::limits`]); the next one is allowed in `retry_after_s`.
    #[error("too many {what} from this client: at most {limit}; try again in {retry_after_s} s")]
    RateLimited {
        what: &'static str,
        limit: crate::config::RateLimit,
        retry_after_s: u32,
    },
    #[error("{0}")]
    Unavailable(String),
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A fault of ours; `context` says what was being done.
    #[error("{context}")]
    Internal {
        context: &'static str,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// What the estimation layer's `InsufficientBasePersons` is about: it is raised only
/// while generating a model from base persons.
const PERSONALIZED: &str = "a personalized calibration";

impl From<EstimationError> for ServiceError {
    fn from(source: EstimationError) -> ServiceError {
        ServiceError::Estimation {
            context: String::new(),
            source,
        }
    }
}

impl ServiceError {
    pub fn invalid(detail: impl Into<String>) -> ServiceError {
        ServiceError::Invalid(detail.into())
    }

    pub fn internal(
        context: &'static str,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> ServiceError {
        ServiceError::Internal {
            context,
            source: Box::new(source),
        }
    }

    /// The same error with `what:` in front of what it says.
    pub fn context(self, what: impl std::fmt::Display) -> ServiceError {
        match self {
            ServiceError::Estimation { context, source } => ServiceError::Estimation {
                context: if context.is_empty() {
                    what.to_string()
                } else {
                    format!("{what}: {context}")
                },
                source,
            },
            ServiceError::Invalid(d) => ServiceError::Invalid(format!("{what}: {d}")),
            ServiceError::Unprocessable(d) => ServiceError::Unprocessable(format!("{what}: {d}")),
            other => other,
        }
    }

    /// The client's view of this error. Faults of the server are logged here, with
    /// their whole chain of causes, and answered with a generic sentence.
    pub fn problem(&self) -> Problem {
        use ProblemCode as C;
        let p = |code, detail: String| Problem::new(code, detail);
        match self {
            ServiceError::Invalid(d) => p(C::InvalidInput, d.clone()),
            ServiceError::Unprocessable(d) => p(C::UnprocessableInput, d.clone()),
            ServiceError::Estimation { context, source } => {
                let detail = if context.is_empty() {
                    source.to_string()
                } else {
                    format!("{context}: {source}")
                };
                match source {
                    EstimationError::InsufficientBasePersons { got, need } => p(
                        C::InsufficientBasePersons,
                        ServiceError::InsufficientBasePersons {
                            what: PERSONALIZED,
                            got: *got,
                            need: *need,
                        }
                        .to_string(),
                    ),
                    // Equal hand sizes, or an estimator the calibration has no model
                    // for: the request is sound, the stored data cannot serve it.
                    EstimationError::EqualHandSizes { .. }
                    | EstimationError::Unavailable { .. } => p(C::Conflict, detail),
                    _ => p(C::InvalidInput, detail),
                }
            }
            ServiceError::NotFound { .. } => p(C::NotFound, self.to_string()),
            ServiceError::Conflict(d) => p(C::Conflict, d.clone()),
            ServiceError::InsufficientBasePersons { .. } => {
                p(C::InsufficientBasePersons, self.to_string())
            }
            ServiceError::Unauthorized(d) => p(C::Unauthorized, d.clone()),
            ServiceError::Forbidden(d) => p(C::Forbidden, d.clone()),
            ServiceError::TooManySessions { .. } => Problem {
                retry_after_s: Some(1),
                ..p(C::TooManySessions, self.to_string())
            },
            ServiceError::RateLimited { retry_after_s, .. } => Problem {
                retry_after_s: Some(*retry_after_s),
                ..p(C::RateLimited, self.to_string())
            },
            ServiceError::Unavailable(d) => Problem {
                retry_after_s: Some(1),
                ..p(C::Unavailable, d.clone())
            },
            ServiceError::Store(StoreError::DuplicateName(_))
            | ServiceError::Store(StoreError::DuplicateHandSize { .. })
            | ServiceError::Store(StoreError::DuplicateClient(_)) => {
                p(C::Conflict, self.to_string())
            }
            // Answered with the stored answer by the service; should it get here, the
            // retry will be.
            ServiceError::Store(StoreError::KeyTaken) => Problem {
                retry_after_s: Some(1),
                ..p(
                    C::Conflict,
                    "a request with this Idempotency-Key was being handled at the same time; retry it".into(),
                )
            },
            // The database busy, full, unreachable or slow: retrying can help, so say
            // when. The cause (paths, hosts, the database's message) goes to the log.
            ServiceError::Store(e @ StoreError::Unavailable { kind, .. }) => {
                tracing::warn!(error = %chain(e), "request failed: the database is unavailable");
                Problem {
                    retry_after_s: Some(kind.retry_after_s()),
                    ..p(
                        C::Unavailable,
                        format!("{}; try again later", kind.detail()),
                    )
                }
            }
            ServiceError::Store(_) | ServiceError::Internal { .. } => {
                tracing::error!(error = %chain(self), "request failed");
                p(
                    C::Internal,
                    "the server failed to handle this request; the cause is in its log".into(),
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_maps_to_its_code() {
        let e = ServiceError::from(EstimationError::InsufficientBasePersons { got: 1, need: 2 });
        let p = e.problem();
        assert_eq!(p.code, ProblemCode::InsufficientBasePersons);
        assert_eq!(
            p.detail,
            "a personalized calibration needs at least 2 base persons; the server has 1"
        );
        let e = ServiceError::from(EstimationError::NotFinite {
            what: "sensor 2".into(),
        })
        .context("frame 3");
        assert_eq!(
            e.problem(),
            Problem::invalid_input("frame 3: sensor 2 is not a finite number")
        );
        let long = "x".repeat(5000);
        let p = ServiceError::NotFound {
            what: "calibration",
            id: long,
        }
        .problem();
        assert_eq!(p.code, ProblemCode::NotFound);
        assert!(p.detail.len() < 100, "{}", p.detail);
        let p = ServiceError::internal("t", std::io::Error::other("disk on fire")).problem();
        assert_eq!(p.code, ProblemCode::Internal);
        assert!(!p.detail.contains("fire"));
        assert_eq!(
            ServiceError::TooManySessions { max: 3 }
                .problem()
                .retry_after_s,
            Some(1)
        );
        let busy = ServiceError::from(StoreError::from(sqlx::Error::PoolTimedOut)).problem();
        assert_eq!(busy.code, ProblemCode::Unavailable);
        assert_eq!(busy.retry_after_s, Some(2));
        assert_eq!(
            busy.detail,
            "the database did not answer in time; try again later"
        );
        let p = ServiceError::from(StoreError::Db(sqlx::Error::RowNotFound)).problem();
        assert_eq!(p.code, ProblemCode::Internal);
    }
}
