//! Whose database it is: a database is migrated only when it is new (no tables, or
//! only an empty migrations table) or its migration history begins with handfit's
//! first migration. Anything else is another application's and is left untouched.
use sqlx::migrate::Migrator;

/// Where sqlx records the migrations applied.
pub const MIGRATIONS_TABLE: &str = "_sqlx_migrations";

/// `None` when the database behind `conn` is new or handfit's; otherwise what it holds
/// instead. `tables_sql` lists the database's tables and views, in its own dialect.
pub async fn inspect<DB>(
    conn: &mut DB::Connection,
    tables_sql: &'static str,
    ours: &Migrator,
) -> Result<Option<String>, sqlx::Error>
where
    DB: sqlx::Database,
    for<'e> &'e mut DB::Connection: sqlx::Executor<'e, Database = DB>,
    for<'q> DB::Arguments<'q>: sqlx::IntoArguments<'q, DB>,
    (String,): for<'r> sqlx::FromRow<'r, DB::Row>,
    (Vec<u8>,): for<'r> sqlx::FromRow<'r, DB::Row>,
{
    let tables: Vec<String> = sqlx::query_scalar(tables_sql).fetch_all(&mut *conn).await?;
    let first: Option<Vec<u8>> = if tables.iter().any(|t| t == MIGRATIONS_TABLE) {
        sqlx::query_scalar("SELECT checksum FROM _sqlx_migrations WHERE version = 1")
            .fetch_optional(&mut *conn)
            .await?
    } else {
        None
    };
    Ok(judge(&tables, first.as_deref(), ours))
}

/// `None` when the database may be migrated; otherwise what it holds instead, for the
/// error. `tables` are the database's tables and views; `first` the checksum its
/// migrations table records for version 1, if any.
pub fn judge(tables: &[String], first: Option<&[u8]>, ours: &Migrator) -> Option<String> {
    if let Some(checksum) = first {
        let ours = ours.iter().find(|m| m.version == 1)?;
        return (*ours.checksum != *checksum)
            .then(|| "its migrations are another application's".to_string());
    }
    let others: Vec<&str> = tables
        .iter()
        .map(String::as_str)
        .filter(|t| *t != MIGRATIONS_TABLE)
        .collect();
    if others.is_empty() {
        return None;
    }
    let shown: Vec<String> = others.iter().take(5).map(|t| format!("{t:?}")).collect();
    let more = if others.len() > 5 {
        format!(" and {} more", others.len() - 5)
    } else {
        String::new()
    };
    Some(format!(
        "it holds tables handfit did not make: {}{more}",
        shown.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_new_and_own_databases_are_migrated() {
        let m = &super::super::sqlite::MIGRATOR;
        let ours = m.iter().next().unwrap().checksum.to_vec();
        let t = |names: &[&str]| names.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(judge(&[], None, m), None);
        assert_eq!(judge(&t(&["_sqlx_migrations"]), None, m), None);
        assert_eq!(
            judge(&t(&["_sqlx_migrations", "base_persons"]), Some(&ours), m),
            None
        );
        let found = judge(&t(&["_sqlx_migrations", "users"]), None, m).unwrap();
        assert!(found.contains("\"users\""), "{found}");
        let found = judge(&t(&["_sqlx_migrations", "users"]), Some(b"other"), m).unwrap();
        assert!(found.contains("another application"), "{found}");
        let many = t(&["a", "b", "c", "d", "e", "f", "g"]);
        assert!(judge(&many, None, m).unwrap().ends_with("and 2 more"));
    }
}
