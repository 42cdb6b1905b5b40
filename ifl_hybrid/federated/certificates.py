"""The credentials of a secure deployment, made and kept: a CA, the SuperLink's TLS certificate, one
key pair per SuperNode (``make_credentials``), written atomically, private keys mode 0600.
``ifl-hybrid credentials`` (cli/credentials.py) is its command; the files and who gets each are in its
help and in docs/deployment.md.
"""

from __future__ import annotations

import datetime
import ipaddress
import re
from pathlib import Path
from typing import Any, NamedTuple

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from ifl_hybrid.atomic_io import write_text_atomic
from ifl_hybrid.errors import ConfigError

ALWAYS_HOSTS = ("localhost", "127.0.0.1")
CA_DAYS = 3650
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_PRIVATE = 0o600


class NodeKeys(NamedTuple):
    """One SuperNode's key files: ``private`` (OpenSSH private key), ``public`` (OpenSSH public key)."""

    private: Path
    public: Path


class Credentials(NamedTuple):
    """The files of a credentials folder; ``written``: those this call created."""

    ca_cert: Path
    ca_key: Path
    server_cert: Path
    server_key: Path
    nodes: dict[str, NodeKeys]
    written: list[Path]


def _check_names(nodes: list[str], hosts: list[str]) -> None:
    for n in nodes:
        if not _NAME.match(n):
            raise ConfigError(f"node name {n!r}: use letters, digits, '-', '_' and '.' (not first)")
    if len(set(nodes)) != len(nodes):
        raise ConfigError(f"node names repeat: {', '.join(nodes)}")
    for h in hosts:
        if not (_is_ip(h) or re.fullmatch(r"[A-Za-z0-9*]([A-Za-z0-9.-]*[A-Za-z0-9])?", h)):
            raise ConfigError(f"--host {h!r} is neither a host name nor an IP address")


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _san(host: str) -> x509.GeneralName:
    return x509.IPAddress(ipaddress.ip_address(host)) if _is_ip(host) else x509.DNSName(host)


def certificate_hosts(path: str | Path) -> list[str]:
    """The DNS names and IP addresses in a certificate's subject alternative names."""
    cert = x509.load_pem_x509_certificate(Path(path).read_bytes())
    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return []
    return [*san.get_values_for_type(x509.DNSName), *(str(ip) for ip in san.get_values_for_type(x509.IPAddress))]


def _pem_key(key: ec.EllipticCurvePrivateKey) -> str:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption()).decode()


def _pem_cert(cert: x509.Certificate) -> str:
    return cert.public_bytes(serialization.Encoding.PEM).decode()


def _builder(subject: str, issuer: x509.Name, public: ec.EllipticCurvePublicKey, days: int) -> x509.CertificateBuilder:
    now = datetime.datetime.now(datetime.UTC)
    return (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, subject)]))
            .issuer_name(issuer).public_key(public).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=days))
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False))


def make_ca(days: int = CA_DAYS) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A self-signed CA (EC P-384) that may sign server certificates only (path length 0)."""
    key = ec.generate_private_key(ec.SECP384R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "ifl-hybrid deployment CA")])
    cert = (_builder("ifl-hybrid deployment CA", name, key.public_key(), days)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .sign(key, hashes.SHA384()))
    return key, cert


def make_server_certificate(ca_key: ec.EllipticCurvePrivateKey, ca_cert: x509.Certificate, hosts: list[str],
                            days: int = 365) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A TLS server certificate for ``hosts`` (DNS names or IP addresses, the first is the CN), signed by the CA."""
    key = ec.generate_private_key(ec.SECP384R1())
    ca_ski = ca_cert.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value
    cert = (_builder(hosts[0], ca_cert.subject, key.public_key(), days)
            .add_extension(x509.SubjectAlternativeName([_san(h) for h in hosts]), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=True, key_cert_sign=False,
                                         crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(ca_ski), critical=False)
            .sign(ca_key, hashes.SHA384()))
    return key, cert


def _public_line(key: Any, name: str) -> str:
    public = key.public_key().public_bytes(serialization.Encoding.OpenSSH, serialization.PublicFormat.OpenSSH)
    return f"{public.decode()} {name}\n"


def make_node_keys(name: str) -> tuple[str, str]:
    """A SuperNode key pair (EC P-384) as Flower reads it: (OpenSSH private key, OpenSSH public key line)."""
    key = ec.generate_private_key(ec.SECP384R1())
    private = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.OpenSSH,
                                serialization.NoEncryption()).decode()
    return private, _public_line(key, name)


def make_credentials(out: str | Path, nodes: list[str], hosts: list[str] | tuple[str, ...] = (), days: int = 365,
                     force: bool = False) -> Credentials:
    """Write (or complete) a credentials folder; see the module docstring for its files."""
    out = Path(out)
    nodes, hosts = list(nodes), list(dict.fromkeys([*hosts, *ALWAYS_HOSTS]))
    _check_names(nodes, hosts)
    if days < 1:
        raise ConfigError(f"--days must be >= 1, got {days}")
    creds = Credentials(out / "ca.crt", out / "ca.key", out / "server.pem", out / "server.key",
                        {n: NodeKeys(out / "nodes" / f"{n}.key", out / "nodes" / f"{n}.pub") for n in nodes}, [])
    written = creds.written

    def put(path: Path, text: str, private: bool = False) -> None:
        write_text_atomic(path, text, mode=_PRIVATE if private else None)
        written.append(path)

    if force or not (creds.ca_cert.is_file() and creds.ca_key.is_file()):
        if not force and (creds.ca_cert.exists() or creds.ca_key.exists()):
            raise ConfigError(f"{out} holds half a CA (ca.crt or ca.key): --force replaces it")
        ca_key, ca_cert = make_ca()
        put(creds.ca_key, _pem_key(ca_key), private=True)
        put(creds.ca_cert, _pem_cert(ca_cert))
    else:
        loaded = serialization.load_pem_private_key(creds.ca_key.read_bytes(), None)
        if not isinstance(loaded, ec.EllipticCurvePrivateKey):
            raise ConfigError(f"{creds.ca_key}: not an EC private key")
        ca_key = loaded
        ca_cert = x509.load_pem_x509_certificate(creds.ca_cert.read_bytes())
    have = (certificate_hosts(creds.server_cert)
            if not force and creds.server_cert.is_file() and creds.server_key.is_file() else [])
    if creds.ca_key in written or not have or any(h not in have for h in hosts):
        key, cert = make_server_certificate(ca_key, ca_cert, list(dict.fromkeys([*hosts, *have])), days)
        put(creds.server_key, _pem_key(key), private=True)
        put(creds.server_cert, _pem_cert(cert))
    for name, keys in creds.nodes.items():
        if force or not keys.private.is_file():
            private, public = make_node_keys(name)
            put(keys.private, private, private=True)
            put(keys.public, public)
        elif not keys.public.is_file():
            put(keys.public, _public_line(serialization.load_ssh_private_key(keys.private.read_bytes(), None), name))
    return creds
