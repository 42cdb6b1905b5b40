"""Deployment credentials: what Flower's own loaders and a strict X.509 verifier accept, file modes, re-runs."""

from __future__ import annotations

import ipaddress
import stat

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.serialization import load_ssh_private_key, load_ssh_public_key
from cryptography.x509.verification import PolicyBuilder, Store, VerificationError

from ifl_hybrid.cli import main
from ifl_hybrid.federated.certificates import certificate_hosts, make_credentials


def _verify(creds, host: str) -> None:
    """Verify the server certificate for ``host`` against the CA as a TLS client would (RFC 5280 profile)."""
    ca = x509.load_pem_x509_certificate(creds.ca_cert.read_bytes())
    cert = x509.load_pem_x509_certificate(creds.server_cert.read_bytes())
    name = x509.IPAddress(ipaddress.ip_address(host)) if host[0].isdigit() else x509.DNSName(host)
    PolicyBuilder().store(Store([ca])).build_server_verifier(name).verify(cert, [])


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # typer (imported by flwr.cli) uses deprecated click helpers
def test_files_flower_accepts_and_a_verifying_certificate(tmp_path):
    from flwr.cli.supernode.register import try_load_public_key
    from flwr.supercore.primitives.asymmetric import public_key_to_bytes, uses_nist_ec_curve

    creds = make_credentials(tmp_path / "c", ["robot1", "robot2"], hosts=["server.example.org", "10.1.2.3"])
    for path in (creds.ca_key, creds.server_key, *(k.private for k in creds.nodes.values())):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    assert sorted(p.name for p in (tmp_path / "c").rglob("*")) == sorted(
        ["ca.crt", "ca.key", "server.pem", "server.key", "nodes", "robot1.key", "robot1.pub", "robot2.key",
         "robot2.pub"])  # no temporary files left
    for host in ("localhost", "127.0.0.1", "server.example.org", "10.1.2.3"):
        _verify(creds, host)
    with pytest.raises(VerificationError):
        _verify(creds, "other.example.org")
    # SuperNode keys: what `flower-supernode --auth-supernode-private-key` and `flwr supernode register` load
    seen = set()
    for name, keys in creds.nodes.items():
        private = load_ssh_private_key(keys.private.read_bytes(), None)
        public = load_ssh_public_key(keys.public.read_bytes())
        assert isinstance(private, ec.EllipticCurvePrivateKey) and isinstance(public, ec.EllipticCurvePublicKey)
        assert uses_nist_ec_curve(public) and private.curve.name == "secp384r1"
        assert try_load_public_key(keys.public) == public_key_to_bytes(private.public_key())
        assert keys.public.read_text().startswith("ecdsa-sha2-nistp384 ")
        assert keys.public.read_text().strip().endswith(name)
        seen.add(keys.public.read_text())
    assert len(seen) == 2


def test_rerun_keeps_adds_reissues_and_force_replaces(tmp_path):
    out = tmp_path / "c"
    first = make_credentials(out, ["robot1"])
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    again = make_credentials(out, ["robot1", "robot2"])
    assert again.written == [again.nodes["robot2"].private, again.nodes["robot2"].public]
    assert all(p.read_bytes() == b for p, b in before.items())
    first.nodes["robot1"].public.unlink()  # a lost public key is derived again from the private key
    assert make_credentials(out, ["robot1"]).written == [first.nodes["robot1"].public]
    assert first.nodes["robot1"].public.read_bytes() == before[first.nodes["robot1"].public]
    # a new host: a new server certificate from the same CA, with the old names kept
    wider = make_credentials(out, [], hosts=["server.example.org"])
    assert wider.written == [wider.server_key, wider.server_cert]
    assert first.ca_cert.read_bytes() == before[first.ca_cert]
    assert set(certificate_hosts(wider.server_cert)) == {"server.example.org", "localhost", "127.0.0.1"}
    _verify(wider, "server.example.org")
    forced = make_credentials(out, ["robot1"], force=True)
    assert forced.ca_cert.read_bytes() != before[first.ca_cert]
    assert forced.nodes["robot1"].private.read_bytes() != before[first.nodes["robot1"].private]
    _verify(forced, "localhost")


def test_command_and_bad_input(tmp_path, capsys):
    assert main(["credentials", "--out", str(tmp_path / "c"), "--nodes", "robot1,robot2", "--host", "a.example"]) == 0
    out = capsys.readouterr().out
    assert "wrote" in out and "nodes/robot2.pub" in out and "a.example, localhost, 127.0.0.1" in out
    for argv, message in ((["--nodes", "robot 1"], "node name 'robot 1'"), (["--nodes", "a,a"], "node names repeat"),
                          (["--host", "a/b"], "--host 'a/b'"), (["--days", "0"], "--days must be >= 1")):
        assert main(["credentials", "--out", str(tmp_path / "d"), *argv]) == 2
        assert message in capsys.readouterr().err
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "ca.crt").write_text("x")
    assert main(["credentials", "--out", str(tmp_path / "half")]) == 2
    assert "half a CA" in capsys.readouterr().err
