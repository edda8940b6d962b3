//! The server's identity: a self-signed certificate made with rcgen on first
//! start and kept in the data directory (`cert.der`, and `key.der` readable by
//! the owner only), reused on later starts; and the TLS 1.3 configuration for
//! QUIC with ALPN [`ALPN`](quiver_protocol::ALPN).

use std::fs::{self, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use quiver_protocol::ALPN;
use quiver_protocol::fingerprint::{self, Fingerprint};
use rustls::crypto::CryptoProvider;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, PrivatePkcs8KeyDer};

use super::error::NetError;

pub const CERT_FILE: &str = "cert.der";
pub const KEY_FILE: &str = "key.der";

/// The certificate and its key.
#[derive(Debug)]
pub struct Identity {
    pub cert: CertificateDer<'static>,
    pub key: PrivateKeyDer<'static>,
    pub cert_path: PathBuf,
    /// True when this start made them.
    pub created: bool,
}

impl Identity {
    pub fn fingerprint(&self) -> Fingerprint {
        fingerprint::of(self.cert.as_ref())
    }

    /// Loads `cert.der` and `key.der` from `dir`, or makes and writes them when
    /// neither exists. One without the other is an error: nothing is overwritten.
    pub fn load_or_create(dir: &Path) -> Result<Self, NetError> {
        let cert_path = dir.join(CERT_FILE);
        let key_path = dir.join(KEY_FILE);
        let io = |path: &Path, what: &'static str| {
            let path = path.to_path_buf();
            move |source| NetError::Io { path, what, source }
        };
        match (cert_path.exists(), key_path.exists()) {
            (true, true) => {
                let cert = fs::read(&cert_path).map_err(io(&cert_path, "read"))?;
                let key = fs::read(&key_path).map_err(io(&key_path, "read"))?;
                Ok(Self {
                    cert: CertificateDer::from(cert),
                    key: PrivateKeyDer::Pkcs8(PrivatePkcs8KeyDer::from(key)),
                    cert_path,
                    created: false,
                })
            }
            (false, false) => {
                fs::create_dir_all(dir).map_err(io(dir, "create"))?;
                let (cert, signing_key) =
                    self_signed().map_err(|e| NetError::Certificate(e.to_string()))?;
                let key = signing_key.serialize_der();
                write_private(&key_path, &key).map_err(io(&key_path, "write"))?;
                let cert = cert.der().clone();
                fs::write(&cert_path, cert.as_ref()).map_err(io(&cert_path, "write"))?;
                Ok(Self {
                    cert,
                    key: PrivateKeyDer::Pkcs8(PrivatePkcs8KeyDer::from(key)),
                    cert_path,
                    created: true,
                })
            }
            (cert, _) => Err(NetError::Certificate(format!(
                "{} exists but {} does not: restore it, or remove both to make a new identity",
                if cert { &cert_path } else { &key_path }.display(),
                if cert { &key_path } else { &cert_path }.display(),
            ))),
        }
    }
}

/// A new self-signed certificate for `localhost` and `quiver-server`, on a
/// P-256 key: PERF: every handshake costs the server a signature and the
/// client its verification, and ring's P-256 is several times faster than
/// the P-384 that rcgen picks by default (a load test's bots connect by the
/// hundred).
fn self_signed() -> Result<(rcgen::Certificate, rcgen::KeyPair), rcgen::Error> {
    let key = rcgen::KeyPair::generate_for(&rcgen::PKCS_ECDSA_P256_SHA256)?;
    let params =
        rcgen::CertificateParams::new(vec!["localhost".to_string(), "quiver-server".to_string()])?;
    let cert = params.self_signed(&key)?;
    Ok((cert, key))
}

/// Writes a new file readable and writable by its owner only.
fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut options = OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut file = options.open(path)?;
    file.write_all(bytes)?;
    file.sync_all()
}

/// rustls' ring provider. rustls 0.23.48 deprecates it for lacking post-quantum
/// key exchange (only its aws-lc-rs provider has that); the workspace keeps
/// aws-lc-rs out of the build on purpose, so ring it is, for both sides.
///
/// PERF: X25519 is offered first. ring's default order puts P-384 first, and
/// a client sends its key share for its first group: a P-384 key pair and
/// agreement cost each side of a handshake ~11 M instructions, X25519's a
/// few hundred thousand, at the same security (a load test's bots connect by
/// the hundred, against one server).
#[allow(deprecated)]
fn ring_provider() -> CryptoProvider {
    use rustls::crypto::ring::kx_group::{SECP256R1, SECP384R1, X25519};
    CryptoProvider {
        kx_groups: vec![X25519, SECP256R1, SECP384R1],
        ..rustls::crypto::ring::default_provider()
    }
}

/// The QUIC server configuration: TLS 1.3, this identity, ALPN `quiver/1` (a
/// client offering anything else is refused in the handshake).
pub fn server_config(
    identity: &Identity,
    transport: quinn::TransportConfig,
) -> Result<quinn::ServerConfig, NetError> {
    let bad_key = |e: rustls::Error| {
        NetError::Certificate(format!(
            "{} and its key do not make a usable identity: {e}",
            identity.cert_path.display()
        ))
    };
    let mut tls = rustls::ServerConfig::builder_with_provider(Arc::new(ring_provider()))
        .with_protocol_versions(&[&rustls::version::TLS13])
        .map_err(|e| NetError::Certificate(e.to_string()))?
        .with_no_client_auth()
        .with_single_cert(vec![identity.cert.clone()], identity.key.clone_key())
        .map_err(bad_key)?;
    tls.alpn_protocols = vec![ALPN.to_vec()];
    let quic = quinn::crypto::rustls::QuicServerConfig::try_from(tls)
        .map_err(|e| NetError::Certificate(e.to_string()))?;
    let mut config = quinn::ServerConfig::with_crypto(Arc::new(quic));
    config.transport_config(Arc::new(transport));
    Ok(config)
}
