"""Credentials of a secure deployment: a CA, the SuperLink's TLS certificate, one key pair per SuperNode.

    ifl-hybrid credentials --out DIR --nodes robot1,robot2 [--host server.example.org ...]

writes (private keys mode 0600, every file through a temporary file and a rename):

| file | what | who gets it |
|---|---|---|
| ``ca.crt`` / ``ca.key`` | self-signed CA (EC P-384), 10 years | ``ca.crt``: everyone; ``ca.key``: nobody (keep offline) |
| ``server.pem`` / ``server.key`` | SuperLink certificate signed by the CA; SAN ``localhost``, ``127.0.0.1`` and each ``--host`` | the SuperLink (``--ssl-certfile``, ``--ssl-keyfile``, ``--ssl-ca-certfile ca.crt``) |
| ``nodes/NAME.key`` | SuperNode private key, EC P-384, OpenSSH format | that SuperNode (``--auth-supernode-private-key``) |
| ``nodes/NAME.pub`` | its public key, OpenSSH format (``ecdsa-sha2-nistp384 ...``) | the SuperLink's operator (``flwr supernode register NAME.pub CONNECTION``) |

Flower 1.42 reads SuperNode keys with ``cryptography``'s ``load_ssh_private_key`` /
``load_ssh_public_key`` and accepts NIST EC curves only. ``localhost`` and ``127.0.0.1``
are always in the certificate: the SuperLink's own SuperExec connects to it there.

Running the command again keeps what exists: it adds keys for new node names, and
re-issues the server certificate from the same CA when a ``--host`` is new (its old names
are kept; SuperNodes keep their ``ca.crt``). ``--force`` replaces the CA, the certificate
and the named nodes' keys.
"""  # noqa: E501 - rows of a markdown table cannot be wrapped

from __future__ import annotations

import argparse

from ifl_hybrid.federated.certificates import certificate_hosts, make_credentials


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``credentials`` subcommand to ``sub``."""
    p = sub.add_parser("credentials", help="TLS certificate and SuperNode keys for a secure Flower deployment",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, metavar="DIR", help="credentials folder")
    p.add_argument("--nodes", default="", help="SuperNode names, comma-separated (one key pair each)")
    p.add_argument("--host", action="append", default=[], metavar="NAME",
                   help="SuperLink host name or IP address for the certificate (repeatable; localhost and "
                        "127.0.0.1 are always included)")
    p.add_argument("--days", type=int, default=365, help="validity of the server certificate (default 365)")
    p.add_argument("--force", action="store_true", help="replace existing files (a new CA: redistribute ca.crt)")
    p.set_defaults(func=_credentials)


def _credentials(args: argparse.Namespace) -> int:
    nodes = [n.strip() for n in args.nodes.split(",") if n.strip()]
    creds = make_credentials(args.out, nodes, args.host, days=args.days, force=args.force)
    for path in creds.written:
        print(f"wrote {path}")
    kept = [p for p in (creds.ca_cert, creds.server_cert, *(k.private for k in creds.nodes.values()))
            if p not in creds.written]
    for path in kept:
        print(f"kept {path}")
    print(f"SuperLink certificate names: {', '.join(certificate_hosts(creds.server_cert))}")
    return 0
