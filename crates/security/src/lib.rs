//! SROS2 keystores written without the Python tools (`sros2` is not on PyPI), and the
//! check an enclave's files get before a node hands them to DDS Security. Knows no ROS
//! beyond SROS2's file layout; which node may use which topic is the caller's
//! ([`Permissions`]).
//!
//! The layout is SROS2's:
//!
//! ```text
//! KEYSTORE/public/{identity_ca,permissions_ca}.cert.pem
//! KEYSTORE/private/{identity_ca,permissions_ca}.key.pem        (0600)
//! KEYSTORE/enclaves/governance.{xml,p7s}
//! KEYSTORE/enclaves/<enclave>/cert.pem, key.pem (0600), permissions.{xml,p7s},
//!     and links to governance.p7s and both CA certificates
//! ```
//!
//! Keys are ECDSA P-256 (what RustDDS and Fast DDS both take); documents are signed as
//! S/MIME (`openssl smime -sign -text`), which is what DDS Security asks for.
//!
//! ```
//! use maddpg_security::{EnclaveName, Keystore, Permissions, Validity, check_enclave};
//! let dir = std::env::temp_dir().join(format!("ks-doc-{}", std::process::id()));
//! let ks = Keystore::create(&dir).unwrap();
//! let name = EnclaveName::new("/talker").unwrap();
//! let perms = Permissions::new().publish("rt/chatter").subscribe("rt/*");
//! let enclave = ks.create_enclave(&name, &perms, Validity::years(10)).unwrap();
//! check_enclave(&enclave).unwrap();
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

mod check;
mod documents;
mod keystore;
mod pki;

pub use check::{EnclaveFiles, check_enclave};
pub use documents::{Permissions, governance_xml, permissions_xml};
pub use keystore::{EnclaveName, Keystore, enclave_dir};
pub use pki::Validity;

use std::path::PathBuf;

#[cfg(test)]
mod test_support {
    /// An empty folder of the system's temporary one for test `name`.
    pub(crate) fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("maddpg-security-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }
}

/// The enclave files DDS Security reads, by SROS2's names.
pub const ENCLAVE_FILES: [&str; 6] = [
    IDENTITY_CA_CERT,
    PERMISSIONS_CA_CERT,
    GOVERNANCE_P7S,
    CERT,
    KEY,
    PERMISSIONS_P7S,
];
/// The identity CA's certificate.
pub const IDENTITY_CA_CERT: &str = "identity_ca.cert.pem";
/// The permissions CA's certificate.
pub const PERMISSIONS_CA_CERT: &str = "permissions_ca.cert.pem";
/// The signed governance document.
pub const GOVERNANCE_P7S: &str = "governance.p7s";
/// The enclave's identity certificate.
pub const CERT: &str = "cert.pem";
/// The enclave's private key.
pub const KEY: &str = "key.pem";
/// The enclave's signed permissions document.
pub const PERMISSIONS_P7S: &str = "permissions.p7s";

/// What went wrong with a keystore or an enclave, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// OpenSSL refused (a malformed key or certificate, a failed signature).
    #[error("{}: {what}: {source}", path.display())]
    Crypto {
        /// The file concerned.
        path: PathBuf,
        /// What was being done.
        what: String,
        /// OpenSSL's errors.
        source: openssl::error::ErrorStack,
    },
    /// A file that is there but not what DDS Security needs.
    #[error("{}: {reason}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A bad enclave name.
    #[error(
        "invalid enclave name '{name}': {reason} (an enclave is an absolute path of tokens of letters, digits and '_', e.g. /maddpg/trainer)"
    )]
    EnclaveName {
        /// The name given.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

impl SecurityError {
    fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }

    fn crypto(
        path: impl Into<PathBuf>,
        what: &str,
    ) -> impl FnOnce(openssl::error::ErrorStack) -> Self {
        let (path, what) = (path.into(), what.to_string());
        move |source| Self::Crypto { path, what, source }
    }

    fn invalid(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            path: path.into(),
            reason: reason.into(),
        }
    }
}
