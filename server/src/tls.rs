//! TLS for both front ends (rustls, ring provider): a certificate chain and its private key
//! from PEM files.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
use tokio_rustls::rustls::ServerConfig;

/// Where the certificate chain and the private key are (PEM).
#[derive(Debug, Clone)]
pub struct TlsFiles {
    pub cert: PathBuf,
    pub key: PathBuf,
}

/// The crypto provider of both sides: ring rather than aws-lc-rs (which needs cmake and a long
/// C build); ring has no post-quantum key exchange, hence the deprecation.
#[allow(deprecated)]
fn provider() -> Arc<tokio_rustls::rustls::crypto::CryptoProvider> {
    Arc::new(tokio_rustls::rustls::crypto::ring::default_provider())
}

/// The PEM texts, read and checked once at start (a bad file is an error naming it).
#[derive(Clone)]
pub struct TlsIdentity {
    key_pem: Vec<u8>,
    certs: Vec<CertificateDer<'static>>,
}

fn read(path: &Path, what: &str) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("{}: cannot read the TLS {what}", path.display()))
}

impl std::fmt::Debug for TlsIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlsIdentity").field("certificates", &self.certs.len()).finish_non_exhaustive()
    }
}

impl TlsIdentity {
    pub fn load(files: &TlsFiles) -> Result<TlsIdentity> {
        let cert_pem = read(&files.cert, "certificate")?;
        let key_pem = read(&files.key, "private key")?;
        let certs = CertificateDer::pem_slice_iter(&cert_pem)
            .collect::<Result<Vec<_>, _>>()
            .with_context(|| format!("{}: not a PEM certificate chain", files.cert.display()))?;
        anyhow::ensure!(!certs.is_empty(), "{}: no certificate in the file", files.cert.display());
        PrivateKeyDer::from_pem_slice(&key_pem)
            .with_context(|| format!("{}: no PEM private key (PKCS#8, PKCS#1 or SEC1) in the file", files.key.display()))?;
        let id = TlsIdentity { key_pem, certs };
        id.http_config().with_context(|| format!("{} and {} do not make a TLS identity", files.cert.display(), files.key.display()))?;
        Ok(id)
    }

    /// The HTTP front end's configuration (HTTP/1.1 over ALPN).
    pub fn http_config(&self) -> Result<Arc<ServerConfig>> {
        let key = PrivateKeyDer::from_pem_slice(&self.key_pem)?;
        let mut cfg = ServerConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()?
            .with_no_client_auth()
            .with_single_cert(self.certs.clone(), key)?;
        cfg.alpn_protocols = vec![b"http/1.1".to_vec()];
        Ok(Arc::new(cfg))
    }

    /// The gRPC front end's configuration (HTTP/2 over ALPN).
    pub fn grpc_config(&self) -> Result<Arc<ServerConfig>> {
        let key = PrivateKeyDer::from_pem_slice(&self.key_pem)?;
        let mut cfg = ServerConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()?
            .with_no_client_auth()
            .with_single_cert(self.certs.clone(), key)?;
        cfg.alpn_protocols = vec![b"h2".to_vec()];
        Ok(Arc::new(cfg))
    }
}

/// A client that trusts the PEM certificate(s) in `ca` (the health check's).
pub fn client_connector(ca: &Path) -> Result<tokio_rustls::TlsConnector> {
    let pem = read(ca, "certificate")?;
    let mut roots = tokio_rustls::rustls::RootCertStore::empty();
    for c in CertificateDer::pem_slice_iter(&pem) {
        roots.add(c.with_context(|| format!("{}: not a PEM certificate", ca.display()))?)?;
    }
    let cfg = tokio_rustls::rustls::ClientConfig::builder_with_provider(provider())
        .with_safe_default_protocol_versions()?
        .with_root_certificates(roots)
        .with_no_client_auth();
    Ok(tokio_rustls::TlsConnector::from(Arc::new(cfg)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/tls").join(name)
    }

    #[test]
    fn the_test_identity_loads_and_bad_files_are_named() {
        let ok = TlsFiles { cert: fixture("cert.pem"), key: fixture("key.pem") };
        TlsIdentity::load(&ok).unwrap();
        let swapped = TlsFiles { cert: fixture("key.pem"), key: fixture("cert.pem") };
        let e = format!("{:#}", TlsIdentity::load(&swapped).err().unwrap());
        assert!(e.contains("key.pem") && e.contains("no certificate"), "{e}");
        let missing = TlsFiles { cert: fixture("nope.pem"), key: fixture("key.pem") };
        let e = format!("{:#}", TlsIdentity::load(&missing).err().unwrap());
        assert!(e.contains("nope.pem") && e.contains("cannot read the TLS certificate"), "{e}");
    }
}
