//! An error with its causes as one line of text, for the log and for the command line:
//! the one walk over `source()` that every layer uses.

/// An error and its causes, `: `-separated, for the log.
pub fn chain(err: &(dyn std::error::Error + 'static)) -> String {
    chain_with(err, ": ")
}

/// An error and its causes, each after `separator`.
pub fn chain_with(err: &(dyn std::error::Error + 'static), separator: &str) -> String {
    let mut out = err.to_string();
    let mut source = err.source();
    while let Some(s) = source {
        out.push_str(separator);
        out.push_str(&s.to_string());
        source = s.source();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("outer")]
    struct Outer(#[source] std::io::Error);

    #[test]
    fn every_cause_is_named_in_order() {
        let e = Outer(std::io::Error::other("inner"));
        assert_eq!(chain(&e), "outer: inner");
        assert_eq!(
            chain_with(&e, "\n  caused by: "),
            "outer\n  caused by: inner"
        );
    }
}
