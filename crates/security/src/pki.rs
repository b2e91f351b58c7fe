//! Keys, certificates and S/MIME signatures, all by OpenSSL.

use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use openssl::asn1::{Asn1Integer, Asn1Time};
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::error::ErrorStack;
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, PKeyRef, Private};
use openssl::stack::Stack;
use openssl::x509::extension::{BasicConstraints, KeyUsage, SubjectKeyIdentifier};
use openssl::x509::{X509, X509Name, X509NameBuilder};

use crate::SecurityError;

/// When a certificate (and the permissions grant issued with it) is valid, in seconds
/// since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Validity {
    /// Not valid before.
    pub not_before: i64,
    /// Not valid after.
    pub not_after: i64,
}

impl Validity {
    /// From a minute ago for `years` years of 365 days (SROS2 gives 10). The minute is
    /// for clocks a little behind ours: OpenSSL's `time()` is the kernel's coarse clock,
    /// which can still be in the previous second when `SystemTime` is in the next, and a
    /// certificate checked just after it is made must already be valid.
    pub fn years(years: u32) -> Self {
        let now = unix_now();
        Self {
            not_before: now - 60,
            not_after: now + i64::from(years) * 365 * 86_400,
        }
    }

    /// Between two Unix times (an already expired one, for tests of the refusal).
    pub fn between(not_before: i64, not_after: i64) -> Self {
        Self {
            not_before,
            not_after,
        }
    }
}

/// Seconds since the Unix epoch, now.
pub(crate) fn unix_now() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64)
}

/// A new ECDSA P-256 key.
pub(crate) fn new_key() -> Result<PKey<Private>, ErrorStack> {
    let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1)?;
    PKey::from_ec_key(EcKey::generate(&group)?)
}

/// The distinguished name `CN=<common_name>` (SROS2 names an enclave's identity so).
pub(crate) fn common_name(common_name: &str) -> Result<X509Name, ErrorStack> {
    let mut b = X509NameBuilder::new()?;
    b.append_entry_by_nid(Nid::COMMONNAME, common_name)?;
    Ok(b.build())
}

/// Who signs a certificate: a CA's certificate and key, or nobody (self-signed).
pub(crate) type Issuer<'a> = Option<(&'a X509, &'a PKeyRef<Private>)>;

/// A certificate for `key` named `subject`, signed by `issuer` (or by `key`, for a CA's
/// own), SHA-256.
pub(crate) fn certificate(
    subject: &str,
    key: &PKeyRef<Private>,
    issuer: Issuer<'_>,
    validity: Validity,
    is_ca: bool,
) -> Result<X509, ErrorStack> {
    let name = common_name(subject)?;
    let mut b = X509::builder()?;
    b.set_version(2)?;
    let mut serial = BigNum::new()?;
    serial.rand(127, MsbOption::MAYBE_ZERO, false)?;
    b.set_serial_number(Asn1Integer::from_bn(&serial)?.as_ref())?;
    b.set_subject_name(&name)?;
    match issuer {
        Some((cert, _)) => b.set_issuer_name(cert.subject_name())?,
        None => b.set_issuer_name(&name)?,
    }
    b.set_pubkey(key)?;
    b.set_not_before(Asn1Time::from_unix(validity.not_before)?.as_ref())?;
    b.set_not_after(Asn1Time::from_unix(validity.not_after)?.as_ref())?;
    if is_ca {
        b.append_extension(BasicConstraints::new().critical().ca().build()?)?;
        // digitalSignature too: the CA signs the governance and permissions documents
        // itself, and S/MIME verification checks the signer's key usage.
        b.append_extension(
            KeyUsage::new()
                .critical()
                .digital_signature()
                .key_cert_sign()
                .crl_sign()
                .build()?,
        )?;
    } else {
        b.append_extension(BasicConstraints::new().critical().build()?)?;
        b.append_extension(
            KeyUsage::new()
                .critical()
                .digital_signature()
                .key_agreement()
                .build()?,
        )?;
    }
    let ski = SubjectKeyIdentifier::new().build(&b.x509v3_context(None, None))?;
    b.append_extension(ski)?;
    let signer = issuer.map_or(key, |(_, k)| k);
    b.sign(signer, MessageDigest::sha256())?;
    Ok(b.build())
}

/// `document` signed by `cert`/`key` as `openssl smime -sign -text` does: a detached
/// S/MIME signature, the text's line ends in canonical form.
pub(crate) fn sign_smime(
    document: &[u8],
    cert: &X509,
    key: &PKeyRef<Private>,
) -> Result<Vec<u8>, ErrorStack> {
    let flags = Pkcs7Flags::DETACHED | Pkcs7Flags::TEXT;
    let no_extra = Stack::new()?;
    let p7 = Pkcs7::sign(cert, key, &no_extra, document, flags)?;
    p7.to_smime(document, flags)
}

/// Writes `bytes` to a new file `path` with `mode` (an existing file is an error: a
/// keystore's keys are never overwritten).
pub(crate) fn write_new(path: &Path, bytes: &[u8], mode: u32) -> Result<(), SecurityError> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .map_err(SecurityError::io(path))?;
    f.write_all(bytes).map_err(SecurityError::io(path))
}

/// Writes a new certificate (0644) and its key (0600) as PEM files.
pub(crate) fn write_pair(
    cert: &X509,
    cert_path: &Path,
    key: &PKeyRef<Private>,
    key_path: &Path,
) -> Result<(), SecurityError> {
    let key_pem = key
        .private_key_to_pem_pkcs8()
        .map_err(SecurityError::crypto(key_path, "writing a key"))?;
    write_new(key_path, &key_pem, 0o600)?;
    let cert_pem = cert
        .to_pem()
        .map_err(SecurityError::crypto(cert_path, "writing a certificate"))?;
    write_new(cert_path, &cert_pem, 0o644)
}

/// Reads a PEM certificate.
pub(crate) fn read_cert(path: &Path) -> Result<X509, SecurityError> {
    let pem = std::fs::read(path).map_err(SecurityError::io(path))?;
    X509::from_pem(&pem).map_err(SecurityError::crypto(path, "not a PEM certificate"))
}

/// Reads a PEM private key (unencrypted, as SROS2 writes them).
pub(crate) fn read_key(path: &Path) -> Result<PKey<Private>, SecurityError> {
    let pem = std::fs::read(path).map_err(SecurityError::io(path))?;
    PKey::private_key_from_pem(&pem).map_err(SecurityError::crypto(
        path,
        "not an unencrypted PEM private key",
    ))
}
