//! The store's promises, through its library interface, on both backends: what is
//! written is read back to the last bit, refusals are the same on SQLite and
//! PostgreSQL, two stores on one database (replicas) see each other's writes and keep
//! the rules that span rows, session records are kept to the retention, a foreign
//! database is refused and left untouched, and an existing SQLite database made by
//! earlier versions opens with its migration history.

use crate::common::pg;
use crate::common::{formula_fist, formula_profile};
use handfit::estimation::{BasePerson, Sensors, fixed_model};
use handfit::store::{
    CalibrationMode, NewCalibration, Recorded, Retention, SessionRecord, Store, StoreError,
    Unavailable, UsedBasePerson,
};
use std::time::Duration;

/// A fresh, empty database of one backend.
struct Fresh {
    backend: &'static str,
    url: String,
    _dir: Option<tempfile::TempDir>,
}

/// A fresh database of each backend there is: SQLite always, PostgreSQL when the
/// tests have one ([`pg::server`]; otherwise the test says it skips that half).
async fn fresh() -> Vec<Fresh> {
    let dir = tempfile::tempdir().unwrap();
    let mut out = vec![Fresh {
        backend: "sqlite",
        url: format!("sqlite://{}", dir.path().join("t.db").display()),
        _dir: Some(dir),
    }];
    if let Some(server) = pg::server() {
        out.push(Fresh {
            backend: "postgres",
            url: server.fresh_database().await,
            _dir: None,
        });
    }
    out
}

fn profile(name: &str, h: f64) -> BasePerson {
    serde_json::from_value(formula_profile(name, h)).unwrap()
}

fn fist(h: f64) -> Vec<Sensors> {
    let f: Vec<Vec<f64>> = serde_json::from_value(formula_fist(h)).unwrap();
    f.iter().map(|s| Sensors::from_column_slice(s)).collect()
}

fn calibration(base: &BasePerson, base_id: &str, user: &str) -> NewCalibration {
    let model = fixed_model(
        std::slice::from_ref(base),
        0,
        None,
        &fist(base.hand_size_cm),
    )
    .unwrap();
    NewCalibration {
        user: user.into(),
        mode: CalibrationMode::Fixed(base_id.into()),
        base_persons: vec![UsedBasePerson {
            id: base_id.into(),
            hand_size_cm: base.hand_size_cm,
            weight: 1.0,
        }],
        model,
        normalization: None,
        owner: Some("o".into()),
    }
}

/// The id of a new stored calibration (of a new base person).
async fn a_calibration(store: &Store) -> String {
    let base = profile(&format!("b{}", uuid::Uuid::new_v4().simple()), 18.0);
    let row = store
        .insert_base_person(base.clone(), None, &audit(), None)
        .await
        .unwrap();
    store
        .insert_calibration(calibration(&base, &row.id, "u"), &audit(), None)
        .await
        .unwrap()
        .id
}

/// An audit entry for the store's own tests.
fn audit() -> handfit::store::Audit {
    handfit::store::Audit::new(&handfit::store::Actor::default(), "test", None)
}

/// A session record of calibration `cal` (which must be stored: a record of a
/// calibration that is gone is not).
fn session(cal: &str, id: &str, ended_at: &str) -> SessionRecord {
    SessionRecord {
        id: id.into(),
        calibration_id: cal.into(),
        started_at: "2020-01-01T00:00:00.000Z".into(),
        ended_at: ended_at.into(),
        frames: 7,
        errors: 1,
        close_code: Some(1000),
        client: Some("o".into()),
    }
}

#[tokio::test]
async fn base_persons_are_stored_whole_and_refused_alike() {
    for db in fresh().await {
        let b = db.backend;
        let store = Store::open(&db.url).await.unwrap();
        assert_eq!(store.backend(), b);
        assert!(!store.has_held_base_persons().await.unwrap(), "{b}");
        let v0 = store.base_persons_version().await.unwrap();

        // A hand size that is not a short decimal: read back to the last bit.
        let h = 17.0 + std::f64::consts::PI / 100.0;
        let a = store
            .insert_base_person(profile("a", h), None, &audit(), None)
            .await
            .unwrap();
        let got = store.get_base_person(&a.id).await.unwrap().unwrap();
        assert_eq!(got.profile, profile("a", h), "{b}");
        assert_eq!(got.hand_size_cm.to_bits(), h.to_bits(), "{b}");
        assert_eq!(got.motions, vec!["standard", "tripod"], "{b}");
        let v1 = store.base_persons_version().await.unwrap();
        assert!(v1 > v0, "{b}: an insert bumps the version");

        match store
            .insert_base_person(profile("a", 20.0), None, &audit(), None)
            .await
        {
            Err(StoreError::DuplicateName(n)) => assert_eq!(n, "a", "{b}"),
            other => panic!("{b}: {other:?}"),
        }
        match store
            .insert_base_person(profile("near", h + 0.04), None, &audit(), None)
            .await
        {
            Err(StoreError::DuplicateHandSize { name, .. }) => assert_eq!(name, "a", "{b}"),
            other => panic!("{b}: {other:?}"),
        }
        // All or none: the second of two collides with the first.
        let both = [(profile("x", 21.0), None), (profile("y", 21.01), None)];
        assert!(store.insert_base_persons(&both).await.is_err(), "{b}");
        assert_eq!(store.count_base_persons().await.unwrap(), 1, "{b}");
        assert_eq!(
            store.base_persons_version().await.unwrap(),
            v1,
            "{b}: refusals change nothing"
        );

        let c = store
            .insert_base_person(profile("c", 12.5), None, &audit(), None)
            .await
            .unwrap();
        let list = store.list_base_persons().await.unwrap();
        let names: Vec<&str> = list.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["c", "a"], "{b}: by hand size");

        store
            .rename_base_person(&c.id, "c2", &audit())
            .await
            .unwrap()
            .unwrap();
        let renamed = store.get_base_person(&c.id).await.unwrap().unwrap();
        assert_eq!(
            (renamed.name.as_str(), renamed.profile.name.as_str()),
            ("c2", "c2")
        );
        assert!(matches!(
            store.rename_base_person(&c.id, "a", &audit()).await,
            Err(StoreError::DuplicateName(_))
        ));
        assert_eq!(
            store
                .rename_base_person("nope", "z", &audit())
                .await
                .unwrap(),
            None
        );
        let replaced = store
            .replace_base_person(&c.id, profile("c3", 13.0), None, &audit(), None)
            .await
            .unwrap()
            .unwrap();
        assert_eq!(replaced.created_at, c.created_at, "{b}");
        assert_eq!(
            store.get_base_person(&c.id).await.unwrap().unwrap().profile,
            profile("c3", 13.0)
        );
        assert!(matches!(
            store
                .replace_base_person(&c.id, profile("c4", h), None, &audit(), None)
                .await,
            Err(StoreError::DuplicateHandSize { .. })
        ));

        let before = store.base_persons_version().await.unwrap();
        assert!(store.delete_base_person(&a.id, &audit()).await.unwrap());
        assert!(!store.delete_base_person(&a.id, &audit()).await.unwrap());
        assert!(store.delete_base_person(&c.id, &audit()).await.unwrap());
        assert!(store.base_persons_version().await.unwrap() > before, "{b}");
        assert_eq!(store.count_base_persons().await.unwrap(), 0);
        assert!(
            store.has_held_base_persons().await.unwrap(),
            "{b}: deleting them all does not unmark the database"
        );
        assert_eq!(
            store
                .insert_default_base_persons(&[(profile("d", 18.0), None)])
                .await
                .unwrap()
                .map(|r| r.len()),
            None,
            "{b}: the bundled profiles go only into a database that never held any"
        );
        store.close().await;
    }
}

#[tokio::test]
async fn calibrations_and_sessions_round_trip() {
    for db in fresh().await {
        let b = db.backend;
        let store = Store::open(&db.url).await.unwrap();
        let base = profile("base", 18.0);
        let row = store
            .insert_base_person(base.clone(), None, &audit(), None)
            .await
            .unwrap();
        let mut ids = Vec::new();
        for user in ["u1", "u2", "u1"] {
            let cal = store
                .insert_calibration(calibration(&base, &row.id, user), &audit(), None)
                .await
                .unwrap();
            ids.push(cal.id);
            // created_at has milliseconds: keep the order of creation unambiguous.
            tokio::time::sleep(Duration::from_millis(3)).await;
        }
        let got = store.get_calibration(&ids[0]).await.unwrap().unwrap();
        assert_eq!(got.model, calibration(&base, &row.id, "u1").model, "{b}");
        assert_eq!(got.mode, CalibrationMode::Fixed(row.id.clone()));
        assert!(!got.extrapolated);
        let u1: Vec<String> = store
            .list_calibrations(Some("u1"), None, 10)
            .await
            .unwrap()
            .into_iter()
            .map(|c| c.id)
            .collect();
        assert_eq!(u1, [ids[2].clone(), ids[0].clone()], "{b}: newest first");
        assert_eq!(
            store.list_calibrations(None, None, 2).await.unwrap().len(),
            2
        );
        assert!(!store.list_calibrations(None, None, 10).await.unwrap()[0].raw_frames);
        assert!(store.calibration_exists(&ids[1]).await.unwrap());
        assert!(store.delete_calibration(&ids[1], &audit()).await.unwrap());
        assert!(!store.calibration_exists(&ids[1]).await.unwrap(), "{b}");
        assert!(store.get_calibration(&ids[1]).await.unwrap().is_none());

        let rec = session(&ids[0], "s1", "2024-05-01T10:00:00.000Z");
        store.record_session(&rec).await.unwrap();
        // A retry of a write whose answer was lost stores it once.
        store.record_session(&rec).await.unwrap();
        store
            .record_session(&SessionRecord {
                close_code: None,
                ..session(&ids[0], "s2", "2024-05-01T11:00:00.000Z")
            })
            .await
            .unwrap();
        let recent = store.recent_sessions(10).await.unwrap();
        assert_eq!(recent.len(), 2, "{b}");
        assert_eq!(recent[0].id, "s2");
        assert_eq!(recent[0].close_code, None);
        assert_eq!(recent[1], rec, "{b}");

        // A session that ends after its calibration was deleted, or its user erased,
        // leaves no record: it would name a calibration that is gone.
        let late = |cal: &str, id: &str| session(cal, id, "2024-05-01T12:00:00.000Z");
        assert_eq!(
            store.record_session(&late(&ids[1], "s3")).await.unwrap(),
            Recorded::CalibrationGone,
            "{b}"
        );
        let erased = store.erase_user("u1", None, &audit()).await.unwrap();
        assert_eq!(erased.sessions, 2, "{b}: the records of u1's sessions");
        assert_eq!(
            store.record_session(&late(&ids[0], "s4")).await.unwrap(),
            Recorded::CalibrationGone,
            "{b}"
        );
        assert!(store.recent_sessions(10).await.unwrap().is_empty(), "{b}");
        assert_eq!(
            store.record_session(&late(&ids[2], "s5")).await.unwrap(),
            Recorded::CalibrationGone,
            "{b}: ids[2] was u1's too"
        );
        store.close().await;
    }
}

#[tokio::test]
async fn session_records_are_kept_to_the_retention() {
    for db in fresh().await {
        let b = db.backend;
        let store = Store::open_with(
            &db.url,
            Retention {
                max_age: Duration::from_secs(3600),
                max_rows: 5,
            },
        )
        .await
        .unwrap();
        let cal = a_calibration(&store).await;
        let now = std::time::SystemTime::now();
        let at = |ago_s: u64| {
            humantime::format_rfc3339_millis(now - Duration::from_secs(ago_s)).to_string()
        };
        // Two older than an hour, eight within it (two of them ending at the same time).
        for (i, ago) in [7200, 3700, 50, 40, 30, 30, 20, 10, 5, 1]
            .iter()
            .enumerate()
        {
            store
                .record_session(&session(&cal, &format!("s{i}"), &at(*ago)))
                .await
                .unwrap();
        }
        // (The store's own task may have pruned some already.)
        store.prune_sessions().await.unwrap();
        let kept: Vec<String> = store
            .recent_sessions(100)
            .await
            .unwrap()
            .into_iter()
            .map(|s| s.id)
            .collect();
        assert_eq!(kept, ["s9", "s8", "s7", "s6", "s5"], "{b}: the five newest");
        assert_eq!(store.prune_sessions().await.unwrap(), 0, "{b}");
        assert_eq!(store.count_sessions().await.unwrap(), 5);
        store.close().await;
    }
}

#[tokio::test]
async fn a_store_opened_on_a_database_prunes_it_at_once() {
    for db in fresh().await {
        let store = Store::open(&db.url).await.unwrap();
        let cal = a_calibration(&store).await;
        for i in 0..30 {
            store
                .record_session(&session(
                    &cal,
                    &format!("s{i:02}"),
                    "2024-01-01T00:00:00.000Z",
                ))
                .await
                .unwrap();
        }
        store.close().await;
        let store = Store::open_with(
            &db.url,
            Retention {
                max_age: Duration::from_secs(100 * 365 * 24 * 3600),
                max_rows: 10,
            },
        )
        .await
        .unwrap();
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while store.count_sessions().await.unwrap() != 10 {
            assert!(
                std::time::Instant::now() < deadline,
                "{}: not pruned",
                db.backend
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        store.close().await;
    }
}

#[tokio::test]
async fn replicas_see_each_others_writes_and_keep_the_rules_between_them() {
    for db in fresh().await {
        let b = db.backend;
        let stores = [
            Store::open(&db.url).await.unwrap(),
            Store::open(&db.url).await.unwrap(),
            Store::open(&db.url).await.unwrap(),
        ];
        // Three starting at once on a new database: one loads the bundled profiles.
        let bundled = [(profile("p1", 15.0), None), (profile("p2", 25.0), None)];
        let loads = futures_util::future::join_all(
            stores
                .iter()
                .map(|s| s.insert_default_base_persons(&bundled)),
        )
        .await;
        let loaded: Vec<_> = loads.into_iter().map(|r| r.unwrap()).collect();
        assert_eq!(
            loaded.iter().filter(|l| l.is_some()).count(),
            1,
            "{b}: {loaded:?}"
        );
        let v = stores[1].base_persons_version().await.unwrap();
        // Hand sizes 0.01 cm apart from three replicas at once: one is stored.
        let entry = audit();
        let tries = futures_util::future::join_all(stores.iter().enumerate().map(|(i, s)| {
            s.insert_base_person(
                profile(&format!("q{i}"), 20.0 + 0.01 * i as f64),
                None,
                &entry,
                None,
            )
        }))
        .await;
        let stored = tries.iter().filter(|r| r.is_ok()).count();
        assert_eq!(stored, 1, "{b}: {tries:?}");
        for r in &tries {
            if let Err(e) = r {
                assert!(
                    matches!(e, StoreError::DuplicateHandSize { .. }),
                    "{b}: {e:?}"
                );
            }
        }
        // Seen by the others, and by the version they read.
        assert!(stores[0].base_persons_version().await.unwrap() > v);
        assert_eq!(stores[2].count_base_persons().await.unwrap(), 3, "{b}");
        let id = tries
            .iter()
            .find_map(|r| r.as_ref().ok())
            .unwrap()
            .id
            .clone();
        assert!(stores[2].delete_base_person(&id, &audit()).await.unwrap());
        assert!(stores[0].get_base_person(&id).await.unwrap().is_none());
        for s in &stores {
            s.close().await;
        }
    }
}

#[tokio::test]
async fn a_database_that_is_not_handfits_is_refused_and_left_as_it_was() {
    // SQLite: a file of another application.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("other.db");
    {
        let url = format!("sqlite://{}?mode=rwc", file.display());
        let pool = sqlx::SqlitePool::connect(&url).await.unwrap();
        sqlx::query("CREATE TABLE invoices (id INTEGER PRIMARY KEY, total REAL)")
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let bytes = std::fs::read(&file).unwrap();
    let url = format!("sqlite://{}", file.display());
    match Store::open(&url).await {
        Err(e @ StoreError::Foreign { .. }) => {
            let text = e.to_string();
            assert!(text.contains(&file.display().to_string()), "{text}");
            assert!(text.contains("\"invoices\""), "{text}");
        }
        Err(e) => panic!("{e:?}"),
        Ok(_) => panic!("opened a foreign database"),
    }
    assert_eq!(
        std::fs::read(&file).unwrap(),
        bytes,
        "the file was written to"
    );
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["other.db"], "no journal left beside it");

    // PostgreSQL: a database with another application's table.
    let Some(server) = pg::server() else { return };
    let url = server.fresh_database().await;
    let mut conn = <sqlx::PgConnection as sqlx::Connection>::connect(&url)
        .await
        .unwrap();
    sqlx::Executor::execute(&mut conn, "CREATE TABLE invoices (id BIGINT PRIMARY KEY)")
        .await
        .unwrap();
    match Store::open(&url).await {
        Err(e @ StoreError::Foreign { .. }) => {
            assert!(e.to_string().contains("\"invoices\""), "{e}");
        }
        Err(e) => panic!("{e:?}"),
        Ok(_) => panic!("opened a foreign database"),
    }
    let tables: Vec<String> = sqlx::query_scalar(
        "SELECT table_name::text FROM information_schema.tables WHERE table_schema = 'public'",
    )
    .fetch_all(&mut conn)
    .await
    .unwrap();
    assert_eq!(tables, ["invoices"], "nothing was created beside it");
}

/// Checksums (SHA-384 of the files) that databases made before PostgreSQL was added
/// recorded for SQLite's migrations 0001-0003: they must never change.
const RECORDED: [(i64, &str, &str); 3] = [
    (
        1,
        "init",
        "5f807156ca209412a8704d2d651b42447edea2804ad8155b1b15c30adde222c71880aae39454c1920c7049f6025ca237",
    ),
    (
        2,
        "default profiles once",
        "870bb5aa50afd1e2145921843f14aa2589dc501929716685948da71614219ae969fe89d67eb107b1fc05c955b0076f66",
    ),
    (
        3,
        "base persons version",
        "c21eecb72f73f66e73a39fb0a43bc42ff79f2983f0c4defa2921ca15046c06459c74e47cbbdad009274f9920b018f3dc",
    ),
];

#[tokio::test]
async fn an_existing_sqlite_database_opens_with_its_migration_history() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("old.db");
    let url = format!("sqlite://{}", file.display());
    {
        // As the server before this one left it: migrations 0001-0003 applied and
        // recorded, a base person stored.
        let pool = sqlx::SqlitePool::connect(&format!("{url}?mode=rwc"))
            .await
            .unwrap();
        sqlx::query(
            "CREATE TABLE _sqlx_migrations (version BIGINT PRIMARY KEY, description TEXT NOT NULL, installed_on TIMESTAMP NOT NULL DEFAULT CURRENT_TIMESTAMP, success BOOLEAN NOT NULL, checksum BLOB NOT NULL, execution_time BIGINT NOT NULL)",
        )
        .execute(&pool)
        .await
        .unwrap();
        for (i, sql) in [
            include_str!("../../migrations/sqlite/0001_init.sql"),
            include_str!("../../migrations/sqlite/0002_default_profiles_once.sql"),
            include_str!("../../migrations/sqlite/0003_base_persons_version.sql"),
        ]
        .iter()
        .enumerate()
        {
            sqlx::raw_sql(sql).execute(&pool).await.unwrap();
            let (version, description, checksum) = RECORDED[i];
            sqlx::query("INSERT INTO _sqlx_migrations (version, description, success, checksum, execution_time) VALUES (?, ?, 1, ?, 1)")
                .bind(version)
                .bind(description)
                .bind(hex::decode(checksum).unwrap())
                .execute(&pool)
                .await
                .unwrap();
        }
        let p = serde_json::to_string(&profile("old", 18.0)).unwrap();
        sqlx::query("INSERT INTO base_persons VALUES ('id-old', 'old', 18.0, '[\"standard\",\"tripod\"]', ?, NULL, 't', 't')")
            .bind(p)
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let store = Store::open(&url).await.unwrap();
    let old = store.get_base_person("id-old").await.unwrap().unwrap();
    assert_eq!(old.profile, profile("old", 18.0));
    assert!(store.has_held_base_persons().await.unwrap());
    store
        .insert_base_person(profile("new", 20.0), None, &audit(), None)
        .await
        .unwrap();
    store.close().await;
    let pool = sqlx::SqlitePool::connect(&url).await.unwrap();
    let versions: Vec<i64> =
        sqlx::query_scalar("SELECT version FROM _sqlx_migrations ORDER BY version")
            .fetch_all(&pool)
            .await
            .unwrap();
    assert_eq!(versions, [1, 2, 3, 4, 5, 6, 7, 8]);
}

#[tokio::test]
async fn an_unreachable_database_is_named_and_a_lost_one_is_unavailable() {
    // Nothing listens on this port.
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let url = format!("postgres://handfit:secret-pw@127.0.0.1:{port}/handfit");
    let started = std::time::Instant::now();
    match Store::open(&url).await {
        Err(e) => {
            let text = handfit::error_chain::chain(&e);
            assert!(text.contains(&format!("127.0.0.1:{port}")), "{text}");
            assert!(
                !text.contains("secret-pw"),
                "the password is never shown: {text}"
            );
        }
        Ok(_) => panic!("opened a database nobody serves"),
    }
    assert!(started.elapsed() < Duration::from_secs(10));
    match Store::open("mysql://u:pw@h/db").await {
        Err(e @ StoreError::Url { .. }) => assert!(!e.to_string().contains("pw")),
        other => panic!("{:?}", other.err()),
    }

    // A database that goes away after the store opened: operations answer
    // `Unavailable` within the deadline, and the store works again once it is back.
    let Some(cluster) = pg::Cluster::start_or_skip() else {
        return;
    };
    let url = {
        let server_url = cluster.url("postgres");
        let mut admin = <sqlx::PgConnection as sqlx::Connection>::connect(&server_url)
            .await
            .unwrap();
        sqlx::Executor::execute(&mut admin, "CREATE DATABASE lost")
            .await
            .unwrap();
        cluster.url("lost")
    };
    let store = Store::open(&url).await.unwrap();
    store
        .insert_base_person(profile("kept", 18.0), None, &audit(), None)
        .await
        .unwrap();
    cluster.stop();
    let started = std::time::Instant::now();
    let e = store
        .insert_base_person(profile("lost", 19.0), None, &audit(), None)
        .await
        .unwrap_err();
    assert_eq!(
        e.unavailable_kind(),
        Some(Unavailable::Unreachable),
        "{e:?}"
    );
    assert!(store.readiness().await.is_err());
    assert!(started.elapsed() < handfit::store::OPERATION_DEADLINE);
    cluster.run();
    store
        .insert_base_person(profile("after", 19.0), None, &audit(), None)
        .await
        .unwrap();
    store.readiness().await.unwrap();
    assert_eq!(store.count_base_persons().await.unwrap(), 2);
    store.close().await;
}

/// A store on a fresh SQLite file, and a pool of the test's own on that file, for rows
/// it reads or ages behind the store's back.
async fn sqlite_store_with_pool() -> (tempfile::TempDir, Store, sqlx::SqlitePool) {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("t.db").display());
    let store = Store::open(&url).await.unwrap();
    let pool = sqlx::SqlitePool::connect(&url).await.unwrap();
    (dir, store, pool)
}

#[tokio::test]
async fn erasures_are_kept_for_the_polls_then_pruned() {
    let (_dir, store, pool) = sqlite_store_with_pool().await;
    let cal = a_calibration(&store).await;
    let erased = store.erase_user("u", None, &audit()).await.unwrap();
    assert_eq!(erased.calibrations, std::slice::from_ref(&cal));
    // Recent: kept, for every server's next poll.
    assert_eq!(store.prune_erasures().await.unwrap(), 0);
    let seen: Vec<String> = sqlx::query_scalar("SELECT calibration_id FROM erasures")
        .fetch_all(&pool)
        .await
        .unwrap();
    assert_eq!(seen, [cal]);
    // Older than the polls need: pruned.
    sqlx::query("UPDATE erasures SET erased_at = '2000-01-01T00:00:00.000Z'")
        .execute(&pool)
        .await
        .unwrap();
    // The store's own task may prune it first (its first pass runs at open, alongside
    // this test), so what is asserted is that it is gone once the call returns.
    store.prune_erasures().await.unwrap();
    let left: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM erasures")
        .fetch_one(&pool)
        .await
        .unwrap();
    assert_eq!(left, 0);
    pool.close().await;
    store.close().await;
}

#[tokio::test]
async fn audit_entries_are_kept_to_their_retention() {
    for db in fresh().await {
        let b = db.backend;
        let store = Store::open_with_retentions(
            &db.url,
            Retention::DEFAULT,
            Retention {
                max_age: Duration::from_secs(3600),
                max_rows: 3,
            },
        )
        .await
        .unwrap();
        // Four entries: a base person's and three calibrations'.
        let cal = a_calibration(&store).await;
        let base = store
            .get_calibration(&cal)
            .await
            .unwrap()
            .unwrap()
            .base_persons[0]
            .id
            .clone();
        for user in ["u2", "u3"] {
            store
                .insert_calibration(
                    calibration(&profile("x", 18.0), &base, user),
                    &audit(),
                    None,
                )
                .await
                .unwrap();
        }
        let all = |store: &Store| {
            let store = store.clone();
            async move {
                store
                    .list_audit(&handfit::store::AuditQuery {
                        before: None,
                        principal: None,
                        action: None,
                        object: None,
                        limit: 100,
                    })
                    .await
                    .unwrap()
                    .into_iter()
                    .map(|e| e.seq)
                    .collect::<Vec<i64>>()
            }
        };
        let written = all(&store).await;
        // (The store's own task may have pruned some already.)
        store.prune_audit().await.unwrap();
        let kept = all(&store).await;
        assert_eq!(kept.len(), 3, "{b}: {kept:?} of {written:?}");
        let mut newest = written.clone();
        newest.sort_unstable_by(|x, y| y.cmp(x));
        newest.truncate(3);
        assert_eq!(kept, newest, "{b}: the three newest, newest first");
        assert_eq!(store.prune_audit().await.unwrap(), 0, "{b}");

        if b == "sqlite" {
            // Older than the retention's age: pruned, whatever the rows.
            let pool = sqlx::SqlitePool::connect(&db.url).await.unwrap();
            sqlx::query("UPDATE audit SET at = '2000-01-01T00:00:00.000Z' WHERE seq = $1")
                .bind(kept[2])
                .execute(&pool)
                .await
                .unwrap();
            pool.close().await;
            // (Or the store's own task prunes it: gone either way once the call returns.)
            store.prune_audit().await.unwrap();
            assert_eq!(all(&store).await, kept[..2]);
        }
        store.close().await;
    }
}

/// Expired idempotency answers are pruned in batches until none is left, more than one
/// batch of them too; a live answer is kept.
#[tokio::test]
async fn expired_answers_are_pruned_past_one_batch() {
    let (_dir, store, pool) = sqlite_store_with_pool().await;
    // 5002 expired rows (one batch is 5000) and one that expires in 2999.
    sqlx::query(
        "WITH RECURSIVE k(n) AS (SELECT 1 UNION ALL SELECT n + 1 FROM k WHERE n < 5002) \
         INSERT INTO idempotency (key_hash, fingerprint, status, nonce, sealed, object, created_at, expires_at) \
         SELECT 'old' || n, 'f', 201, X'00', X'00', NULL, '2000-01-01T00:00:00.000Z', '2000-01-02T00:00:00.000Z' FROM k",
    )
    .execute(&pool)
    .await
    .unwrap();
    sqlx::query(
        "INSERT INTO idempotency (key_hash, fingerprint, status, nonce, sealed, object, created_at, expires_at) \
         VALUES ('live', 'f', 201, X'00', X'00', NULL, '2000-01-01T00:00:00.000Z', '2999-01-01T00:00:00.000Z')",
    )
    .execute(&pool)
    .await
    .unwrap();
    // (The store's own task may prune some first: what is asserted is what is left.)
    store.prune_idempotency().await.unwrap();
    let left: Vec<String> = sqlx::query_scalar("SELECT key_hash FROM idempotency")
        .fetch_all(&pool)
        .await
        .unwrap();
    assert_eq!(left, ["live"]);
    assert_eq!(store.prune_idempotency().await.unwrap(), 0);
    pool.close().await;
    store.close().await;
}
