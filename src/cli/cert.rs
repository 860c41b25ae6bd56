//! `handfit cert`: a certificate authority of its own and a server certificate signed
//! by it, as PEM files for `serve --tls-cert/--tls-key` and, on the clients, for
//! `--ca-file` (or a headset's or browser's trust store). It is for a laptop or a LAN
//! trial, where a browser needs a secure origin (WebXR does) and no public CA can name
//! the machine; a deployment reached from outside uses a certificate of a real CA or a
//! reverse proxy (docs/container.md).
//!
//! Decisions (written here because nothing else states them):
//! - The CA's private key is never written: it signs this one certificate and is
//!   dropped, so nothing on disk can sign another. A new certificate (another host,
//!   a renewal) comes with a new CA, to be trusted again.
//! - The CA may sign end-entity certificates only (path length 0); the server
//!   certificate is for TLS servers only (extended key usage serverAuth).
//! - Both are valid from an hour before now (clocks of a LAN's machines differ) for
//!   `--days` days, 90 by default and at most 825 (the longest some platforms accept
//!   for a certificate of a CA a user installed).
//! - The key is ECDSA P-256, rcgen's default, which every TLS client here speaks.
//! - Files already there are not replaced without `--force`; each file is written
//!   whole (a temporary file renamed into place) and the key is readable by its owner
//!   only.

use super::CliError;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use std::net::IpAddr;
use std::path::{Path, PathBuf};

/// The files written into `--out`.
pub const CA_FILE: &str = "ca.pem";
pub const CERT_FILE: &str = "cert.pem";
pub const KEY_FILE: &str = "key.pem";

/// Longest validity accepted, in days.
const MAX_DAYS: u32 = 825;

#[derive(Debug, clap::Args)]
pub struct CertArgs {
    /// Folder to write ca.pem, cert.pem and key.pem into (made when missing).
    #[arg(long, default_value = "tls")]
    pub out: PathBuf,
    /// Host names and IP addresses the server is reached at (repeat the flag or
    /// separate with commas), e.g. `--host 192.168.1.20,handfit.local`.
    #[arg(
        long = "host",
        value_delimiter = ',',
        default_values = ["localhost", "127.0.0.1", "::1"],
        value_parser = parse_host
    )]
    pub hosts: Vec<Host>,
    /// Days the certificates are valid (1 to 825).
    #[arg(long, default_value_t = 90, value_parser = clap::value_parser!(u32).range(1..=MAX_DAYS as i64))]
    pub days: u32,
    /// Replace files already in the folder.
    #[arg(long)]
    pub force: bool,
}

/// A name a certificate may be issued for: an IP address, or a DNS name (labels of
/// letters, digits and hyphens, optionally a leading `*.` wildcard).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Host(String);

impl Host {
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// `text` as a [`Host`], or what is wrong with it.
pub fn parse_host(text: &str) -> Result<Host, String> {
    let text = text.trim();
    if text.parse::<IpAddr>().is_ok() {
        return Ok(Host(text.to_string()));
    }
    let name = text.strip_prefix("*.").unwrap_or(text);
    let label_ok = |l: &str| {
        (1..=63).contains(&l.len())
            && l.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')
            && !l.starts_with('-')
            && !l.ends_with('-')
    };
    if text.is_empty() || text.len() > 253 || !name.split('.').all(label_ok) {
        return Err(format!(
            "{text:?} is neither an IP address nor a host name (letters, digits, hyphens and dots, such as handfit.local)"
        ));
    }
    Ok(Host(text.to_ascii_lowercase()))
}

/// The three PEM texts of a new CA and a server certificate for `hosts`.
#[derive(Debug)]
pub struct Made {
    pub ca: String,
    pub cert: String,
    pub key: String,
}

/// A new CA and a server certificate for `hosts`, valid for `days` from an hour ago.
pub fn make(hosts: &[Host], days: u32) -> Result<Made, rcgen::Error> {
    let now = time::OffsetDateTime::now_utc();
    let (from, until) = (
        now - time::Duration::hours(1),
        now + time::Duration::days(days.into()),
    );

    let mut ca = CertificateParams::new(Vec::new())?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    ca.distinguished_name.push(
        DnType::CommonName,
        format!("handfit local CA {}", now.date()),
    );
    (ca.not_before, ca.not_after) = (from, until);
    let ca_key = KeyPair::generate()?;
    let ca_pem = ca.self_signed(&ca_key)?.pem();
    let issuer = Issuer::new(ca, ca_key);

    let names: Vec<String> = hosts.iter().map(|h| h.0.clone()).collect();
    let mut server = CertificateParams::new(names)?;
    server.distinguished_name.push(
        DnType::CommonName,
        hosts.first().map_or("handfit", |h| h.as_str()),
    );
    server.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    server.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth];
    server.use_authority_key_identifier_extension = true;
    (server.not_before, server.not_after) = (from, until);
    let key = KeyPair::generate()?;
    let cert = server.signed_by(&key, &issuer)?;
    Ok(Made {
        ca: ca_pem,
        cert: cert.pem(),
        key: key.serialize_pem(),
    })
}

pub fn run(args: CertArgs) -> Result<(), CliError> {
    if args.hosts.is_empty() {
        return Err("give at least one --host".into());
    }
    let files = [CA_FILE, CERT_FILE, KEY_FILE].map(|f| args.out.join(f));
    if !args.force
        && let Some(there) = files.iter().find(|f| f.exists())
    {
        return Err(format!(
            "{} is already there; pass --force to replace it (clients that trust the old ca.pem will not trust the new one)",
            there.display()
        )
        .into());
    }
    let made = make(&args.hosts, args.days)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| format!("cannot make the folder {}: {e}", args.out.display()))?;
    write_whole(&files[2], &made.key, true)?;
    write_whole(&files[1], &made.cert, false)?;
    write_whole(&files[0], &made.ca, false)?;
    let hosts: Vec<&str> = args.hosts.iter().map(Host::as_str).collect();
    println!(
        "wrote {}, {} and {} for {}, valid for {} days",
        files[0].display(),
        files[1].display(),
        files[2].display(),
        hosts.join(", "),
        args.days
    );
    println!(
        "serve with:  handfit serve --tls-cert {} --tls-key {}",
        files[1].display(),
        files[2].display()
    );
    println!(
        "clients trust {} (the tools' --ca-file, curl --cacert, or the device's certificate settings)",
        files[0].display()
    );
    Ok(())
}

/// `text` at `path`, by a temporary file in the same folder renamed into place, so
/// the file is never seen half written; `private`: readable by its owner only.
fn write_whole(path: &Path, text: &str, private: bool) -> Result<(), CliError> {
    use std::io::Write;
    let tmp = path.with_extension("pem.tmp");
    let fail = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
    let mut options = std::fs::File::options();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    if private {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    #[cfg(not(unix))]
    let _ = private;
    let mut file = options.open(&tmp).map_err(fail)?;
    file.write_all(text.as_bytes()).map_err(fail)?;
    file.sync_all().map_err(fail)?;
    drop(file);
    std::fs::rename(&tmp, path).map_err(fail)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts_are_ip_addresses_or_host_names() {
        for ok in [
            "127.0.0.1",
            "::1",
            "192.168.1.20",
            "localhost",
            "handfit.local",
            "*.lan.example",
        ] {
            assert!(parse_host(ok).is_ok(), "{ok}");
        }
        assert_eq!(
            parse_host("Handfit.LOCAL").unwrap().as_str(),
            "handfit.local"
        );
        for bad in [
            "",
            "has space",
            "a..b",
            "-x.lan",
            "x_y",
            "http://host",
            "é.lan",
        ] {
            let e = parse_host(bad).unwrap_err();
            assert!(
                e.contains("neither an IP address nor a host name"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn the_certificate_names_its_hosts_and_its_key_matches() {
        let hosts = ["127.0.0.1", "handfit.local"].map(|h| parse_host(h).unwrap());
        let made = make(&hosts, 30).unwrap();
        assert!(made.ca.starts_with("-----BEGIN CERTIFICATE-----"));
        assert!(made.cert.starts_with("-----BEGIN CERTIFICATE-----"));
        assert!(made.key.starts_with("-----BEGIN PRIVATE KEY-----"));
        // The server takes the pair as it would from --tls-cert/--tls-key.
        let dir = tempfile::tempdir().unwrap();
        let files = crate::config::TlsFiles {
            cert: dir.path().join("c.pem"),
            key: dir.path().join("k.pem"),
        };
        std::fs::write(&files.cert, &made.cert).unwrap();
        std::fs::write(&files.key, &made.key).unwrap();
        crate::tls::load_pair(&files).unwrap();

        // A client trusting ca.pem alone accepts it for each host, and for no other.
        use tokio_rustls::rustls::{self, client::WebPkiServerVerifier, pki_types};
        std::fs::write(dir.path().join("ca.pem"), &made.ca).unwrap();
        let mut roots = rustls::RootCertStore::empty();
        for ca in crate::tls::load_certificates(&dir.path().join("ca.pem")).unwrap() {
            roots.add(ca).unwrap();
        }
        let verifier =
            WebPkiServerVerifier::builder_with_provider(roots.into(), crate::tls::provider())
                .build()
                .unwrap();
        let leaf = crate::tls::load_certificates(&files.cert)
            .unwrap()
            .remove(0);
        let verify = |name: &str| {
            rustls::client::danger::ServerCertVerifier::verify_server_cert(
                verifier.as_ref(),
                &leaf,
                &[],
                &pki_types::ServerName::try_from(name.to_string()).unwrap(),
                &[],
                pki_types::UnixTime::now(),
            )
        };
        verify("127.0.0.1").unwrap();
        verify("handfit.local").unwrap();
        assert!(verify("other.local").is_err());
    }
}
