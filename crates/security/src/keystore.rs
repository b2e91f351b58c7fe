//! A keystore in SROS2's layout: its CAs, its governance, its enclaves.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use openssl::pkey::{PKey, Private};
use openssl::x509::X509;

use crate::documents::{Permissions, governance_xml, permissions_xml};
use crate::pki::{self, Validity};
use crate::{
    CERT, GOVERNANCE_P7S, IDENTITY_CA_CERT, KEY, PERMISSIONS_CA_CERT, PERMISSIONS_P7S,
    SecurityError,
};

/// The CAs' certificates stay valid this long (SROS2 gives 10 years).
const CA_YEARS: u32 = 10;

/// An enclave's name: an absolute path such as `/maddpg/trainer` (rcl's rules for a
/// namespace), which is also its folder under `enclaves/` and its certificate's CN.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct EnclaveName(String);

impl EnclaveName {
    /// Checks `name` as rcl checks an enclave name.
    pub fn new(name: &str) -> Result<Self, SecurityError> {
        let bad = |reason: &str| SecurityError::EnclaveName {
            name: name.to_string(),
            reason: reason.to_string(),
        };
        if !name.starts_with('/') {
            return Err(bad("it does not start with '/'"));
        }
        if name == "/" {
            return Ok(Self(name.to_string()));
        }
        if name.ends_with('/') {
            return Err(bad("it ends with '/'"));
        }
        for token in name[1..].split('/') {
            if token.is_empty() {
                return Err(bad("it contains '//'"));
            }
            if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(bad("only letters, digits, '_' and '/' are allowed"));
            }
            if token.starts_with(|c: char| c.is_ascii_digit()) {
                return Err(bad("a token starts with a digit"));
            }
        }
        Ok(Self(name.to_string()))
    }

    /// The name, e.g. `/maddpg/trainer`.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Its folder relative to `enclaves/`.
    fn relative_dir(&self) -> &str {
        self.0.trim_start_matches('/')
    }

    /// How many folders deep it is under `enclaves/` (`/` is 0).
    fn depth(&self) -> usize {
        self.relative_dir()
            .split('/')
            .filter(|t| !t.is_empty())
            .count()
    }
}

impl std::fmt::Display for EnclaveName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A keystore on disk: its CAs loaded, ready to issue enclaves.
pub struct Keystore {
    root: PathBuf,
    identity_ca: (X509, PKey<Private>),
    permissions_ca: (X509, PKey<Private>),
}

fn ca_files(root: &Path, ca: &str) -> (PathBuf, PathBuf) {
    (
        root.join("public").join(format!("{ca}.cert.pem")),
        root.join("private").join(format!("{ca}.key.pem")),
    )
}

fn make_dir(path: &Path, mode: u32) -> Result<(), SecurityError> {
    std::fs::create_dir_all(path).map_err(SecurityError::io(path))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
        .map_err(SecurityError::io(path))
}

/// Replaces `link` by a symbolic link to `target` (relative, so the keystore can move).
fn relink(target: &str, link: &Path) -> Result<(), SecurityError> {
    match std::fs::remove_file(link) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(SecurityError::io(link)(e));
        }
        _ => {}
    }
    std::os::unix::fs::symlink(target, link).map_err(SecurityError::io(link))
}

impl Keystore {
    /// Creates a keystore in `root` (two CAs, the signed governance), or opens the one
    /// already there: keys are never overwritten.
    pub fn create(root: &Path) -> Result<Self, SecurityError> {
        let (present, missing): (Vec<PathBuf>, Vec<PathBuf>) = ["identity_ca", "permissions_ca"]
            .iter()
            .flat_map(|ca| {
                let (c, k) = ca_files(root, ca);
                [c, k]
            })
            .partition(|p| p.exists());
        if missing.is_empty() {
            let ks = Self::open(root)?;
            if !root.join("enclaves").join(GOVERNANCE_P7S).exists() {
                make_dir(&root.join("enclaves"), 0o755)?;
                ks.write_governance()?;
            }
            return Ok(ks);
        }
        if !present.is_empty() {
            return Err(SecurityError::invalid(
                &missing[0],
                "missing from a partial keystore (its other CA files are there): remove the keystore or give another folder",
            ));
        }
        make_dir(&root.join("public"), 0o755)?;
        make_dir(&root.join("private"), 0o700)?;
        make_dir(&root.join("enclaves"), 0o755)?;
        let mut cas = Vec::new();
        for (ca, cn) in [
            ("identity_ca", "maddpg identity CA"),
            ("permissions_ca", "maddpg permissions CA"),
        ] {
            let (cert_path, key_path) = ca_files(root, ca);
            let key = pki::new_key().map_err(SecurityError::crypto(&key_path, "making a key"))?;
            let cert = pki::certificate(cn, &key, None, Validity::years(CA_YEARS), true)
                .map_err(SecurityError::crypto(&cert_path, "making a CA certificate"))?;
            pki::write_pair(&cert, &cert_path, &key, &key_path)?;
            cas.push((cert, key));
        }
        let permissions_ca = cas.pop().expect("two CAs were made");
        let identity_ca = cas.pop().expect("two CAs were made");
        let ks = Self {
            root: root.to_path_buf(),
            identity_ca,
            permissions_ca,
        };
        ks.write_governance()?;
        Ok(ks)
    }

    /// Opens the keystore in `root`.
    pub fn open(root: &Path) -> Result<Self, SecurityError> {
        let load = |ca: &str| -> Result<(X509, PKey<Private>), SecurityError> {
            let (c, k) = ca_files(root, ca);
            if !c.exists() {
                return Err(SecurityError::invalid(
                    &c,
                    "missing: not a keystore (make one with `maddpg security create-keystore DIR`)",
                ));
            }
            Ok((pki::read_cert(&c)?, pki::read_key(&k)?))
        };
        Ok(Self {
            root: root.to_path_buf(),
            identity_ca: load("identity_ca")?,
            permissions_ca: load("permissions_ca")?,
        })
    }

    /// The keystore's folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The folder of enclave `name`.
    pub fn enclave_dir(&self, name: &EnclaveName) -> PathBuf {
        enclave_dir(&self.root, name)
    }

    fn write_governance(&self) -> Result<(), SecurityError> {
        let dir = self.root.join("enclaves");
        let xml = governance_xml();
        let xml_path = dir.join("governance.xml");
        std::fs::write(&xml_path, &xml).map_err(SecurityError::io(&xml_path))?;
        let p7s_path = dir.join(GOVERNANCE_P7S);
        let (cert, key) = &self.permissions_ca;
        let signed = pki::sign_smime(xml.as_bytes(), cert, key)
            .map_err(SecurityError::crypto(&p7s_path, "signing the governance"))?;
        std::fs::write(&p7s_path, signed).map_err(SecurityError::io(&p7s_path))
    }

    /// Makes enclave `name` (its key and certificate, kept if it has them) and writes
    /// its permissions, signed, and the links to the CAs and governance. Returns its
    /// folder.
    pub fn create_enclave(
        &self,
        name: &EnclaveName,
        permissions: &Permissions,
        validity: Validity,
    ) -> Result<PathBuf, SecurityError> {
        if name.depth() == 0 {
            return Err(SecurityError::EnclaveName {
                name: name.to_string(),
                reason: "'/' is the keystore's enclaves/ folder itself, which holds the governance: give each identity a name, e.g. /my_node (and start the node with --enclave /my_node)".into(),
            });
        }
        let dir = self.enclave_dir(name);
        make_dir(&dir, 0o755)?;
        let (cert_path, key_path) = (dir.join(CERT), dir.join(KEY));
        let validity = if let Some(validity) = self.usable_identity(&cert_path, &key_path) {
            validity
        } else {
            for p in [&cert_path, &key_path] {
                let _ = std::fs::remove_file(p);
            }
            let key = pki::new_key().map_err(SecurityError::crypto(&key_path, "making a key"))?;
            let (ca_cert, ca_key) = &self.identity_ca;
            let cert = pki::certificate(
                name.as_str(),
                &key,
                Some((ca_cert, ca_key)),
                validity,
                false,
            )
            .map_err(SecurityError::crypto(
                &cert_path,
                "issuing the identity certificate",
            ))?;
            pki::write_pair(&cert, &cert_path, &key, &key_path)?;
            validity
        };
        let xml = permissions_xml(name.as_str(), permissions, validity);
        let xml_path = dir.join("permissions.xml");
        std::fs::write(&xml_path, &xml).map_err(SecurityError::io(&xml_path))?;
        let p7s_path = dir.join(PERMISSIONS_P7S);
        let (ca_cert, ca_key) = &self.permissions_ca;
        let signed = pki::sign_smime(xml.as_bytes(), ca_cert, ca_key)
            .map_err(SecurityError::crypto(&p7s_path, "signing the permissions"))?;
        std::fs::write(&p7s_path, signed).map_err(SecurityError::io(&p7s_path))?;
        let up = "../".repeat(name.depth());
        relink(&format!("{up}{GOVERNANCE_P7S}"), &dir.join(GOVERNANCE_P7S))?;
        for ca in [IDENTITY_CA_CERT, PERMISSIONS_CA_CERT] {
            relink(&format!("{up}../public/{ca}"), &dir.join(ca))?;
        }
        Ok(dir)
    }
}

impl Keystore {
    /// The validity of the identity in `cert_path`/`key_path` if it can stay: issued by
    /// this keystore's identity CA, not expired, and the key is its key. Otherwise (or
    /// if either file is missing or unreadable) a new one is to be issued.
    fn usable_identity(&self, cert_path: &Path, key_path: &Path) -> Option<Validity> {
        let cert = pki::read_cert(cert_path).ok()?;
        let key = pki::read_key(key_path).ok()?;
        let ca_key = self.identity_ca.0.public_key().ok()?;
        let now = openssl::asn1::Asn1Time::days_from_now(0).ok()?;
        let ours = cert.verify(&ca_key).ok()?
            && cert.not_after() > now
            && cert.public_key().ok()?.public_eq(&key);
        if ours {
            validity_of(&cert, cert_path).ok()
        } else {
            None
        }
    }
}

/// The folder of enclave `name` in the keystore at `root`.
pub fn enclave_dir(root: &Path, name: &EnclaveName) -> PathBuf {
    root.join("enclaves").join(name.relative_dir())
}

/// A certificate's validity as Unix times.
fn validity_of(cert: &X509, path: &Path) -> Result<Validity, SecurityError> {
    let epoch = openssl::asn1::Asn1Time::from_unix(0)
        .map_err(SecurityError::crypto(path, "reading the validity"))?;
    let secs = |t: &openssl::asn1::Asn1TimeRef| -> Result<i64, SecurityError> {
        let d = epoch
            .diff(t)
            .map_err(SecurityError::crypto(path, "reading the validity"))?;
        Ok(i64::from(d.days) * 86_400 + i64::from(d.secs))
    };
    Ok(Validity::between(
        secs(cert.not_before())?,
        secs(cert.not_after())?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::MetadataExt;

    use crate::test_support::scratch;

    #[test]
    fn enclave_names_follow_rcl() {
        for good in ["/", "/a", "/maddpg/s1/ranger_policy"] {
            assert!(EnclaveName::new(good).is_ok(), "{good}");
        }
        for bad in ["", "a", "/a/", "//a", "/a//b", "/1a", "/a-b", "/a b"] {
            assert!(EnclaveName::new(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_keystore_has_sros2s_layout_and_its_keys_are_private() {
        let root = scratch("layout");
        let ks = Keystore::create(&root).unwrap();
        let name = EnclaveName::new("/maddpg/ranger/policy").unwrap();
        let dir = ks
            .create_enclave(&name, &Permissions::allow_all(), Validity::years(1))
            .unwrap();
        assert_eq!(dir, root.join("enclaves/maddpg/ranger/policy"));
        for f in crate::ENCLAVE_FILES {
            assert!(dir.join(f).is_file(), "{f}");
        }
        for key in [
            root.join("private/identity_ca.key.pem"),
            root.join("private/permissions_ca.key.pem"),
            dir.join(KEY),
        ] {
            let mode = std::fs::metadata(&key).unwrap().mode() & 0o777;
            assert_eq!(mode, 0o600, "{}", key.display());
        }
        assert_eq!(
            std::fs::metadata(root.join("private")).unwrap().mode() & 0o777,
            0o700
        );
        // The links resolve to the keystore's own files.
        assert_eq!(
            std::fs::read(dir.join(IDENTITY_CA_CERT)).unwrap(),
            std::fs::read(root.join("public/identity_ca.cert.pem")).unwrap()
        );
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn creating_again_keeps_the_keys_and_rewrites_the_permissions() {
        let root = scratch("again");
        let ks = Keystore::create(&root).unwrap();
        let name = EnclaveName::new("/x").unwrap();
        let dir = ks
            .create_enclave(
                &name,
                &Permissions::new().publish("rt/a"),
                Validity::years(1),
            )
            .unwrap();
        let ca = std::fs::read(root.join("private/identity_ca.key.pem")).unwrap();
        let key = std::fs::read(dir.join(KEY)).unwrap();
        let ks = Keystore::create(&root).unwrap();
        ks.create_enclave(
            &name,
            &Permissions::new().publish("rt/b"),
            Validity::years(1),
        )
        .unwrap();
        assert_eq!(
            std::fs::read(root.join("private/identity_ca.key.pem")).unwrap(),
            ca
        );
        assert_eq!(std::fs::read(dir.join(KEY)).unwrap(), key);
        let xml = std::fs::read_to_string(dir.join("permissions.xml")).unwrap();
        assert!(xml.contains("rt/b") && !xml.contains("rt/a"));
        crate::check_enclave(&dir).unwrap();
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn an_expired_or_foreign_identity_is_issued_again() {
        let (root, other) = (scratch("reissue"), scratch("reissue-other"));
        let ks = Keystore::create(&root).unwrap();
        let name = EnclaveName::new("/x").unwrap();
        let now = crate::pki::unix_now();
        let dir = ks
            .create_enclave(
                &name,
                &Permissions::allow_all(),
                Validity::between(now - 100, now - 10),
            )
            .unwrap();
        assert!(crate::check_enclave(&dir).is_err());
        ks.create_enclave(&name, &Permissions::allow_all(), Validity::years(1))
            .unwrap();
        crate::check_enclave(&dir).unwrap();
        let theirs = Keystore::create(&other)
            .unwrap()
            .create_enclave(&name, &Permissions::allow_all(), Validity::years(1))
            .unwrap();
        std::fs::copy(theirs.join(CERT), dir.join(CERT)).unwrap();
        assert!(crate::check_enclave(&dir).is_err());
        ks.create_enclave(&name, &Permissions::allow_all(), Validity::years(1))
            .unwrap();
        crate::check_enclave(&dir).unwrap();
        std::fs::remove_dir_all(&root).unwrap();
        std::fs::remove_dir_all(&other).unwrap();
    }

    #[test]
    fn the_root_enclave_is_refused_and_the_governance_is_kept() {
        let root = scratch("root-enclave");
        let ks = Keystore::create(&root).unwrap();
        let e = ks
            .create_enclave(
                &EnclaveName::new("/").unwrap(),
                &Permissions::allow_all(),
                Validity::years(1),
            )
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("give each identity a name"), "{e}");
        assert!(root.join("enclaves/governance.p7s").is_file());
        // A governance lost after the CAs were made is written again.
        std::fs::remove_file(root.join("enclaves/governance.p7s")).unwrap();
        Keystore::create(&root).unwrap();
        assert!(root.join("enclaves/governance.p7s").is_file());
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_partial_keystore_is_refused() {
        let root = scratch("partial");
        Keystore::create(&root).unwrap();
        std::fs::remove_file(root.join("private/permissions_ca.key.pem")).unwrap();
        let e = Keystore::create(&root).err().unwrap().to_string();
        assert!(
            e.contains("permissions_ca.key.pem") && e.contains("partial keystore"),
            "{e}"
        );
        std::fs::remove_dir_all(&root).unwrap();
    }
}
