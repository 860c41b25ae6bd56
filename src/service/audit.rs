//! The audit log's rules: which actions are recorded and how refusals are, and
//! reading the log. Entries of changes are written by the store in the changes' own
//! transactions (see [`crate::store::audit`]); a change refused by a rule (a duplicate,
//! an unknown id, input that cannot be used) gets an entry of its own with the problem
//! code as its outcome, written after the refusal and only when it can be (a failing
//! database has no room for it). Requests without a valid credential are not recorded:
//! who made them is not known.
use super::auth::Caller;
use super::{Service, ServiceError};
use crate::store::{Audit, AuditQuery, AuditRecord};

/// The actions recorded, as `action` names them.
pub mod action {
    pub const CALIBRATION_CREATE: &str = "calibration.create";
    pub const CALIBRATION_DELETE: &str = "calibration.delete";
    pub const CALIBRATION_ENROLL: &str = "calibration.enroll";
    pub const USER_ERASE: &str = "user.erase";
    pub const BASE_PERSON_CREATE: &str = "base_person.create";
    pub const BASE_PERSON_REPLACE: &str = "base_person.replace";
    pub const BASE_PERSON_RENAME: &str = "base_person.rename";
    pub const BASE_PERSON_DELETE: &str = "base_person.delete";
    pub const CLIENT_CREATE: &str = "client.create";
    pub const CLIENT_DELETE: &str = "client.delete";
    pub const TOKEN_CREATE: &str = "token.create";
    pub const TOKEN_REVOKE: &str = "token.revoke";
}

impl ServiceError {
    /// True for a refusal by the rules (the caller's request), as opposed to a fault.
    fn is_rule_refusal(&self) -> bool {
        use crate::store::StoreError as S;
        matches!(
            self,
            ServiceError::Invalid(_)
                | ServiceError::Estimation { .. }
                | ServiceError::Unprocessable(_)
                | ServiceError::NotFound { .. }
                | ServiceError::Conflict(_)
                | ServiceError::InsufficientBasePersons { .. }
                | ServiceError::Forbidden(_)
                | ServiceError::Store(
                    S::DuplicateName(_) | S::DuplicateHandSize { .. } | S::DuplicateClient(_)
                )
        )
    }
}

impl Service {
    /// The entry a change by `caller` will be recorded with.
    pub(super) fn entry(
        &self,
        caller: &Caller,
        action: &'static str,
        object: Option<&str>,
    ) -> Audit {
        Audit::new(&caller.actor(), action, object)
    }

    /// Passes `result` on; when it is a refusal by the rules, records it first (best
    /// effort: a failure to record is logged).
    pub(super) async fn refused<T>(
        &self,
        entry: &Audit,
        result: Result<T, ServiceError>,
    ) -> Result<T, ServiceError> {
        if let Err(e) = &result
            && e.is_rule_refusal()
        {
            let code = e.problem().code.as_str();
            if let Err(fault) = self.store.audit_refusal(entry, code).await {
                tracing::warn!(error = %crate::error_chain::chain(&fault), action = entry.action, "a refusal could not be recorded in the audit log");
            }
        }
        result
    }

    /// Entries newest first.
    pub async fn audit_log(
        &self,
        mut query: AuditQuery,
        limit: Option<usize>,
    ) -> Result<Vec<AuditRecord>, ServiceError> {
        query.limit = super::input::list_limit(limit)?;
        if let Some(before) = query.before
            && before < 1
        {
            return Err(ServiceError::invalid(format!(
                "before is {before}; it must be a sequence number, 1 or more"
            )));
        }
        Ok(self.store.list_audit(&query).await?)
    }
}
