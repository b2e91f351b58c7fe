//! The check an enclave's files get before a node starts with them: RustDDS reports a
//! bad file late and without its name, and does not look at validity dates.

use std::path::{Path, PathBuf};

use openssl::asn1::Asn1Time;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::stack::Stack;
use openssl::x509::X509;
use openssl::x509::store::X509StoreBuilder;

use crate::pki::{read_cert, read_key};
use crate::{
    CERT, ENCLAVE_FILES, GOVERNANCE_P7S, IDENTITY_CA_CERT, KEY, PERMISSIONS_CA_CERT,
    PERMISSIONS_P7S, SecurityError,
};

/// An enclave whose files passed [`check_enclave`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnclaveFiles {
    /// Its folder.
    pub dir: PathBuf,
    /// Its identity's common name (the enclave's name, as SROS2 issues them).
    pub common_name: String,
}

fn common_name(cert: &X509) -> String {
    cert.subject_name()
        .entries_by_nid(Nid::COMMONNAME)
        .next()
        .map(|e| String::from_utf8_lossy(e.data().as_slice()).into_owned())
        .unwrap_or_default()
}

/// `path`'s certificate is signed by `ca` and valid now.
fn check_certificate(
    path: &Path,
    cert: &X509,
    ca: &X509,
    ca_path: &Path,
) -> Result<(), SecurityError> {
    let ca_key = ca.public_key().map_err(SecurityError::crypto(
        ca_path,
        "reading the CA's public key",
    ))?;
    let signed = cert
        .verify(&ca_key)
        .map_err(SecurityError::crypto(path, "checking the signature"))?;
    if !signed {
        return Err(SecurityError::invalid(
            path,
            format!(
                "not signed by the identity CA ({}): a certificate from another CA? `maddpg security create-enclave KEYSTORE NAME` issues a new one",
                ca_path.display()
            ),
        ));
    }
    let now =
        Asn1Time::days_from_now(0).map_err(SecurityError::crypto(path, "reading the clock"))?;
    if cert.not_after() < now {
        return Err(SecurityError::invalid(
            path,
            format!(
                "expired on {}: `maddpg security create-enclave KEYSTORE NAME` issues a new one",
                cert.not_after()
            ),
        ));
    }
    if cert.not_before() > now {
        return Err(SecurityError::invalid(
            path,
            format!(
                "not valid before {} (is the clock right?)",
                cert.not_before()
            ),
        ));
    }
    Ok(())
}

/// The signed document `path` verifies against the permissions CA: its text.
fn check_signed(path: &Path, ca: &X509, ca_path: &Path) -> Result<Vec<u8>, SecurityError> {
    let bytes = std::fs::read(path).map_err(SecurityError::io(path))?;
    let (p7, content) = Pkcs7::from_smime(&bytes)
        .map_err(SecurityError::crypto(path, "not an S/MIME signed document"))?;
    let mut store = X509StoreBuilder::new().map_err(SecurityError::crypto(path, "verifying"))?;
    store
        .add_cert(ca.clone())
        .map_err(SecurityError::crypto(ca_path, "loading the permissions CA"))?;
    let store = store.build();
    let no_extra = Stack::new().map_err(SecurityError::crypto(path, "verifying"))?;
    let mut text = Vec::new();
    p7.verify(
        &no_extra,
        &store,
        content.as_deref(),
        Some(&mut text),
        Pkcs7Flags::TEXT,
    )
    .map_err(|source| SecurityError::Invalid {
        path: path.to_path_buf(),
        reason: format!(
            "its signature does not verify with the permissions CA ({}): tampered with, or signed by another CA ({source})",
            ca_path.display()
        ),
    })?;
    Ok(text)
}

/// Checks the enclave in `dir` as DDS Security will use it, naming the first bad file:
/// every file is there; the identity certificate is signed by the identity CA, valid
/// now, and matches the key; governance and permissions verify against the
/// permissions CA; the permissions grant is for this identity.
pub fn check_enclave(dir: &Path) -> Result<EnclaveFiles, SecurityError> {
    for f in ENCLAVE_FILES {
        let p = dir.join(f);
        if !p.is_file() {
            return Err(SecurityError::invalid(
                &p,
                "missing (make the enclave with `maddpg security create-enclave KEYSTORE NAME`)",
            ));
        }
    }
    let identity_ca_path = dir.join(IDENTITY_CA_CERT);
    let identity_ca = read_cert(&identity_ca_path)?;
    let permissions_ca_path = dir.join(PERMISSIONS_CA_CERT);
    let permissions_ca = read_cert(&permissions_ca_path)?;
    let cert_path = dir.join(CERT);
    let cert = read_cert(&cert_path)?;
    check_certificate(&cert_path, &cert, &identity_ca, &identity_ca_path)?;
    let key_path = dir.join(KEY);
    let key = read_key(&key_path)?;
    let cert_key = cert
        .public_key()
        .map_err(SecurityError::crypto(&cert_path, "reading the public key"))?;
    if !cert_key.public_eq(&key) {
        return Err(SecurityError::invalid(
            &key_path,
            format!("not the key of {}", cert_path.display()),
        ));
    }
    check_signed(
        &dir.join(GOVERNANCE_P7S),
        &permissions_ca,
        &permissions_ca_path,
    )?;
    let permissions_path = dir.join(PERMISSIONS_P7S);
    let permissions = check_signed(&permissions_path, &permissions_ca, &permissions_ca_path)?;
    let cn = common_name(&cert);
    let subject = format!("<subject_name>CN={cn}</subject_name>");
    if !String::from_utf8_lossy(&permissions).contains(&subject) {
        return Err(SecurityError::invalid(
            &permissions_path,
            format!(
                "grants nothing to this enclave's identity CN={cn} ({})",
                cert_path.display()
            ),
        ));
    }
    Ok(EnclaveFiles {
        dir: dir.to_path_buf(),
        common_name: cn,
    })
}

#[cfg(test)]
mod tests {
    use crate::{EnclaveName, Keystore, Permissions, Validity, check_enclave};
    use std::path::PathBuf;

    use crate::test_support::scratch;

    fn enclave(root: &std::path::Path, name: &str, validity: Validity) -> PathBuf {
        Keystore::create(root)
            .unwrap()
            .create_enclave(
                &EnclaveName::new(name).unwrap(),
                &Permissions::allow_all(),
                validity,
            )
            .unwrap()
    }

    #[test]
    fn a_fresh_enclave_passes() {
        let root = scratch("fresh");
        let dir = enclave(&root, "/maddpg/trainer", Validity::years(10));
        assert_eq!(check_enclave(&dir).unwrap().common_name, "/maddpg/trainer");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_certificate_from_another_ca_is_refused_naming_it() {
        let (a, b) = (scratch("ca-a"), scratch("ca-b"));
        let mine = enclave(&a, "/x", Validity::years(1));
        let theirs = enclave(&b, "/x", Validity::years(1));
        for f in ["cert.pem", "key.pem"] {
            std::fs::copy(theirs.join(f), mine.join(f)).unwrap();
        }
        let e = check_enclave(&mine).unwrap_err().to_string();
        assert!(e.contains("cert.pem") && e.contains("another CA"), "{e}");
        std::fs::remove_dir_all(&a).unwrap();
        std::fs::remove_dir_all(&b).unwrap();
    }

    #[test]
    fn an_expired_certificate_is_refused_naming_it() {
        let root = scratch("expired");
        let now = crate::pki::unix_now();
        let dir = enclave(
            &root,
            "/x",
            Validity::between(now - 10 * 86_400, now - 86_400),
        );
        let e = check_enclave(&dir).unwrap_err().to_string();
        assert!(e.contains("cert.pem") && e.contains("expired"), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn tampered_permissions_are_refused_naming_the_file() {
        let root = scratch("tampered");
        let dir = enclave(&root, "/x", Validity::years(1));
        let p = dir.join("permissions.p7s");
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("<default>DENY</default>"));
        std::fs::write(
            &p,
            text.replace("<default>DENY</default>", "<default>ALLOW</default>"),
        )
        .unwrap();
        let e = check_enclave(&dir).unwrap_err().to_string();
        assert!(
            e.contains("permissions.p7s") && e.contains("does not verify"),
            "{e}"
        );
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_key_that_is_not_the_certificates_is_refused() {
        let root = scratch("key");
        let dir = enclave(&root, "/x", Validity::years(1));
        let other = Keystore::open(&root)
            .unwrap()
            .create_enclave(
                &EnclaveName::new("/y").unwrap(),
                &Permissions::allow_all(),
                Validity::years(1),
            )
            .unwrap();
        std::fs::copy(other.join("key.pem"), dir.join("key.pem")).unwrap();
        let e = check_enclave(&dir).unwrap_err().to_string();
        assert!(e.contains("key.pem") && e.contains("not the key"), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_missing_file_is_named() {
        let root = scratch("missing");
        let dir = enclave(&root, "/x", Validity::years(1));
        std::fs::remove_file(dir.join("governance.p7s")).unwrap();
        let e = check_enclave(&dir).unwrap_err().to_string();
        assert!(e.contains("governance.p7s") && e.contains("missing"), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }
}
