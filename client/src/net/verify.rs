//! Trusting exactly one server certificate: the DER bytes given (`--cert FILE`)
//! or the certificate whose SHA-256 is given (`--cert-sha256 HEX`). The server's
//! handshake signature is still checked against that certificate with the
//! crypto provider's algorithms, so only the holder of its key can pass.
//! There is no mode that skips verification.

use std::path::Path;
use std::sync::{Arc, Mutex};

use quiver_protocol::ProtocolError;
use quiver_protocol::fingerprint::{self, Fingerprint};
use rustls::client::danger::{HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier};
use rustls::crypto::CryptoProvider;
use rustls::pki_types::{CertificateDer, ServerName, UnixTime};
use rustls::{CertificateError, DigitallySignedStruct, SignatureScheme};

use super::error::NetError;

/// Which certificate the server must present.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CertPin {
    /// Exactly these DER bytes.
    Der(Vec<u8>),
    /// The certificate whose DER has this SHA-256.
    Sha256(Fingerprint),
}

impl CertPin {
    /// `--cert FILE`: the server's certificate as DER (the `cert.der` the
    /// server writes in its data directory).
    pub fn from_der_file(path: &Path) -> Result<Self, NetError> {
        std::fs::read(path)
            .map(CertPin::Der)
            .map_err(|source| NetError::CertFile {
                path: path.to_path_buf(),
                source,
            })
    }

    /// `--cert-sha256 HEX`: 64 hex digits (`:` separators allowed).
    pub fn from_hex(text: &str) -> Result<Self, ProtocolError> {
        fingerprint::parse(text).map(CertPin::Sha256)
    }

    /// The SHA-256 the server's certificate must have.
    pub fn fingerprint(&self) -> Fingerprint {
        match self {
            CertPin::Der(der) => fingerprint::of(der),
            CertPin::Sha256(f) => *f,
        }
    }

    fn accepts(&self, der: &[u8]) -> bool {
        match self {
            CertPin::Der(expected) => expected.as_slice() == der,
            CertPin::Sha256(expected) => fingerprint::of(der) == *expected,
        }
    }
}

/// The fingerprint of a certificate the pin refused, once the handshake
/// met one: rustls can only say "invalid peer certificate", the person
/// needs the fingerprint the server presents.
#[derive(Clone, Debug, Default)]
pub struct Refused(Arc<Mutex<Option<Fingerprint>>>);

impl Refused {
    pub fn fingerprint(&self) -> Option<Fingerprint> {
        *self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn record(&self, presented: Fingerprint) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = Some(presented);
    }
}

/// A rustls verifier that accepts one pinned certificate.
#[derive(Debug)]
pub struct PinnedServerVerifier {
    pin: CertPin,
    provider: Arc<CryptoProvider>,
    refused: Refused,
}

impl PinnedServerVerifier {
    pub fn new(pin: CertPin, provider: Arc<CryptoProvider>) -> Self {
        Self {
            pin,
            provider,
            refused: Refused::default(),
        }
    }
}

impl ServerCertVerifier for PinnedServerVerifier {
    fn verify_server_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        _intermediates: &[CertificateDer<'_>],
        _server_name: &ServerName<'_>,
        _ocsp_response: &[u8],
        _now: UnixTime,
    ) -> Result<ServerCertVerified, rustls::Error> {
        // The pin names the certificate itself, so neither the name nor a chain
        // to a root adds anything; any other certificate is refused.
        if self.pin.accepts(end_entity.as_ref()) {
            Ok(ServerCertVerified::assertion())
        } else {
            self.refused.record(fingerprint::of(end_entity.as_ref()));
            Err(rustls::Error::InvalidCertificate(
                CertificateError::ApplicationVerificationFailure,
            ))
        }
    }

    fn verify_tls12_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        rustls::crypto::verify_tls12_signature(
            message,
            cert,
            dss,
            &self.provider.signature_verification_algorithms,
        )
    }

    fn verify_tls13_signature(
        &self,
        message: &[u8],
        cert: &CertificateDer<'_>,
        dss: &DigitallySignedStruct,
    ) -> Result<HandshakeSignatureValid, rustls::Error> {
        rustls::crypto::verify_tls13_signature(
            message,
            cert,
            dss,
            &self.provider.signature_verification_algorithms,
        )
    }

    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.provider
            .signature_verification_algorithms
            .supported_schemes()
    }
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
pub fn ring_provider() -> CryptoProvider {
    use rustls::crypto::ring::kx_group::{SECP256R1, SECP384R1, X25519};
    CryptoProvider {
        kx_groups: vec![X25519, SECP256R1, SECP384R1],
        ..rustls::crypto::ring::default_provider()
    }
}

/// The TLS 1.3 client configuration for QUIC: ring, the pinned verifier, `alpn`.
pub fn client_tls(pin: CertPin, alpn: &[u8]) -> Result<rustls::ClientConfig, rustls::Error> {
    client_tls_reporting(pin, alpn).map(|(config, _)| config)
}

/// [`client_tls`], and where a refused certificate's fingerprint will be.
pub fn client_tls_reporting(
    pin: CertPin,
    alpn: &[u8],
) -> Result<(rustls::ClientConfig, Refused), rustls::Error> {
    let provider = Arc::new(ring_provider());
    let verifier = Arc::new(PinnedServerVerifier::new(pin, provider.clone()));
    let refused = verifier.refused.clone();
    let mut config = rustls::ClientConfig::builder_with_provider(provider)
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .dangerous()
        .with_custom_certificate_verifier(verifier)
        .with_no_client_auth();
    config.alpn_protocols = vec![alpn.to_vec()];
    Ok((config, refused))
}
