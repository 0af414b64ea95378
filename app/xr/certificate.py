"""The headset page's TLS certificate: WebXR runs only in a secure context, and a headset reaches the
machine by its LAN address, not by localhost, so the page needs HTTPS.

`server_certificate` takes the user's certificate and key (`--xr-cert`, `--xr-key`), or makes a
self-signed one (ECDSA P-256, valid VALID_DAYS) for this machine's names and addresses, kept in
`cache_dir()/xr/` and made again when it expires or no longer names an address of this machine.
The headset has to trust it once (the README's "With a headset").
"""

from __future__ import annotations

import datetime
import ipaddress
import socket
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from app.errors import HandmapError
from app.paths import cache_dir

VALID_DAYS = 365
RENEW_DAYS = 7  # a kept certificate closer than this to its end is made again
WILDCARDS = ("0.0.0.0", "::", "")  # hosts that bind every address


class CertificateError(HandmapError):
    """A certificate or key that cannot be read or does not fit."""


@dataclass(frozen=True)
class Certificate:
    """A certificate and its key, as PEM files, and what a user checks on the headset."""

    cert: Path
    key: Path
    fingerprint: str  # SHA-256 of the certificate, colon-separated hex
    names: tuple[str, ...]  # the host names and addresses it is valid for
    made: bool  # made by handmap (self-signed), not given by the user


def machine_names(host: str) -> tuple[str, ...]:
    """The names a headset may use for this machine: localhost, 127.0.0.1, the host name, the address
    the server binds (unless a wildcard) and the LAN address of the default route."""
    names = ["localhost", "127.0.0.1", socket.gethostname()]
    if host not in WILDCARDS:
        names.append(host)
    try:  # the address this machine reaches the network from; nothing is sent
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.connect(("192.0.2.1", 9))  # TEST-NET-1: never routed beyond the default gateway
            names.append(probe.getsockname()[0])
    except OSError:
        pass
    return tuple(dict.fromkeys(names))


def _alternative_names(names: tuple[str, ...]) -> x509.SubjectAlternativeName:
    entries: list[x509.GeneralName] = []
    for name in names:
        try:
            entries.append(x509.IPAddress(ipaddress.ip_address(name)))
        except ValueError:
            entries.append(x509.DNSName(name))
    return x509.SubjectAlternativeName(entries)


def _fingerprint(cert: x509.Certificate) -> str:
    return ":".join(f"{b:02X}" for b in cert.fingerprint(hashes.SHA256()))


def _names_of(cert: x509.Certificate) -> tuple[str, ...]:
    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return ()
    return (*san.get_values_for_type(x509.DNSName), *(str(a) for a in san.get_values_for_type(x509.IPAddress)))


def make_certificate(folder: Path, names: tuple[str, ...]) -> Certificate:
    """A new self-signed certificate for `names` in folder/cert.pem, its key in folder/key.pem (mode 600)."""
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"handmap on {socket.gethostname()}")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
        .add_extension(_alternative_names(names), critical=False)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)  # installable as a profile
        .add_extension(x509.ExtendedKeyUsage([x509.oid.ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .sign(key, hashes.SHA256())
    )
    folder.mkdir(parents=True, exist_ok=True)
    key_path, cert_path = folder / "key.pem", folder / "cert.pem"
    key_path.touch(mode=0o600)
    key_path.chmod(0o600)
    key_bytes = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )
    key_path.write_bytes(key_bytes)
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return Certificate(cert_path, key_path, _fingerprint(cert), names, made=True)


def server_certificate(host: str, cert: Path | None = None, key: Path | None = None) -> Certificate:
    """The user's certificate and key (both or neither), else the kept self-signed one, made anew when
    missing, unreadable, near its end or not naming this machine's current addresses."""
    if (cert is None) != (key is None):
        raise CertificateError("give both --xr-cert and --xr-key (PEM files), or neither for a self-signed one")
    if cert is not None and key is not None:
        try:
            loaded = x509.load_pem_x509_certificate(cert.read_bytes())
            serialization.load_pem_private_key(key.read_bytes(), password=None)
        except (OSError, ValueError, TypeError) as e:
            raise CertificateError(f"--xr-cert {cert} / --xr-key {key}: {e} (expected PEM files, the key "
                                   f"without a passphrase)") from None  # fmt: skip
        return Certificate(cert, key, _fingerprint(loaded), _names_of(loaded), made=False)
    folder, names = cache_dir() / "xr", machine_names(host)
    try:
        kept = x509.load_pem_x509_certificate((folder / "cert.pem").read_bytes())
        serialization.load_pem_private_key((folder / "key.pem").read_bytes(), password=None)
    except (OSError, ValueError, TypeError):
        return make_certificate(folder, names)
    left = kept.not_valid_after_utc - datetime.datetime.now(datetime.UTC)
    if left < datetime.timedelta(days=RENEW_DAYS) or not set(names) <= set(_names_of(kept)):
        return make_certificate(folder, names)
    return Certificate(folder / "cert.pem", folder / "key.pem", _fingerprint(kept), _names_of(kept), made=True)
