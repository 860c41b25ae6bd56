//! Fitting a base person from a recording (METHOD.md section 6).
use super::{BasePerson, EstimationError, FitDiagnostics, Recording};

pub fn fit_base_person(rec: &Recording) -> Result<(BasePerson, FitDiagnostics), EstimationError> {
    unimplemented!()
}
