//! A certificate authority and one identity per service, written as PEM files.

use flatflow_bus_zenoh::ZenohTls;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use std::path::{Path, PathBuf};

/// Errors making or finding identities.
#[derive(Debug, thiserror::Error)]
pub enum SecureError {
    /// Certificate generation failed.
    #[error("cannot make the certificate of {name}: {source}")]
    Generate {
        /// The identity.
        name: String,
        /// rcgen's error.
        source: rcgen::Error,
    },
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An identity's files are not there.
    #[error("no identity {name:?} in {dir} (expected {dir}/{name}/cert.pem and key.pem; `flatflow certs {dir}` makes them)")]
    Missing {
        /// The identity.
        name: String,
        /// The directory searched.
        dir: PathBuf,
    },
    /// A name that cannot be a directory and common name.
    #[error("identity name {0:?}: use letters, digits, '-' and '_'")]
    BadName(String),
}

/// The identity `name` in a directory made by [`make_identities`], checked to exist, as
/// the zenoh backend's TLS settings.
pub fn find_identity(dir: &Path, name: &str) -> Result<ZenohTls, SecureError> {
    let d = dir.join(name);
    let id = ZenohTls {
        root_ca: d.join("ca.pem"),
        cert: d.join("cert.pem"),
        key: d.join("key.pem"),
    };
    if [&id.root_ca, &id.cert, &id.key].iter().all(|p| p.is_file()) {
        Ok(id)
    } else {
        Err(SecureError::Missing {
            name: name.into(),
            dir: dir.into(),
        })
    }
}

fn generate(name: &str) -> impl Fn(rcgen::Error) -> SecureError + '_ {
    move |source| SecureError::Generate {
        name: name.into(),
        source,
    }
}

fn write(path: PathBuf, text: &str) -> Result<(), SecureError> {
    let io = |source| SecureError::Io {
        path: path.clone(),
        source,
    };
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io)?;
    }
    std::fs::write(&path, text).map_err(io)?;
    if path.extension().is_some_and(|e| e == "key") || path.ends_with("key.pem") {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).map_err(io)?;
    }
    Ok(())
}

fn check_name(name: &str) -> Result<(), SecureError> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    ok.then_some(())
        .ok_or_else(|| SecureError::BadName(name.into()))
}

/// Makes a fresh CA in `dir/ca/` (`ca.pem`, `ca.key`) and, for each `(name, hosts)`, the
/// identity `dir/<name>/`: a key and a certificate with common name `name`, the host names
/// or addresses `hosts` as subject alternative names (what a client checks when it
/// connects to that identity, e.g. the router's), usable as TLS server and client. Returns
/// the identities in the order given.
pub fn make_identities(
    dir: &Path,
    names: &[(&str, &[&str])],
) -> Result<Vec<ZenohTls>, SecureError> {
    let ca_key = KeyPair::generate().map_err(generate("ca"))?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(generate("ca"))?;
    ca.distinguished_name
        .push(DnType::CommonName, "flatflow CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_cert = ca.self_signed(&ca_key).map_err(generate("ca"))?;
    write(dir.join("ca").join("ca.pem"), &ca_cert.pem())?;
    write(dir.join("ca").join("ca.key"), &ca_key.serialize_pem())?;
    let issuer = Issuer::new(ca, ca_key);
    names
        .iter()
        .map(|(name, hosts)| {
            check_name(name)?;
            let key = KeyPair::generate().map_err(generate(name))?;
            let sans: Vec<String> = hosts.iter().map(|h| h.to_string()).collect();
            let mut p = CertificateParams::new(sans).map_err(generate(name))?;
            p.distinguished_name.push(DnType::CommonName, *name);
            p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
            p.extended_key_usages = vec![
                ExtendedKeyUsagePurpose::ServerAuth,
                ExtendedKeyUsagePurpose::ClientAuth,
            ];
            let cert = p.signed_by(&key, &issuer).map_err(generate(name))?;
            let d = dir.join(name);
            write(d.join("ca.pem"), &ca_cert.pem())?;
            write(d.join("cert.pem"), &cert.pem())?;
            write(d.join("key.pem"), &key.serialize_pem())?;
            find_identity(dir, name)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_identity_gets_its_own_directory_and_a_private_key() {
        let dir = tempfile::tempdir().unwrap();
        let ids = make_identities(
            dir.path(),
            &[("plant", &[]), ("router", &["router", "127.0.0.1"])],
        )
        .unwrap();
        assert_eq!(ids.len(), 2);
        assert_eq!(ids[1], find_identity(dir.path(), "router").unwrap());
        let cert = std::fs::read_to_string(&ids[0].cert).unwrap();
        assert!(cert.starts_with("-----BEGIN CERTIFICATE-----"));
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&ids[0].key).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600, "keys are private");
        assert!(dir.path().join("ca/ca.key").is_file());
    }

    #[test]
    fn a_missing_or_badly_named_identity_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let e = find_identity(dir.path(), "plant").unwrap_err().to_string();
        assert!(e.contains("flatflow certs"), "{e}");
        assert!(make_identities(dir.path(), &[("../x", &[])]).is_err());
    }
}
