"""``bench certs``: mutual TLS certificates and per-process Zenoh profiles with access control.

``make_profiles(out, n_cavs, endpoint)`` writes into ``out``:

* ``ca.pem`` (the run's own certificate authority) and, per process, ``<name>.pem`` /
  ``<name>.key`` signed by it, the common name being the process name: ``router``,
  ``world``, ``coordinator``, ``agent0`` ... ``agent<N-1>``, ``observer``;
* ``<name>.json5``: the Zenoh config of that process - the router listens on ``tls/...``
  with mutual TLS and Zenoh's access control (default deny), every client connects with
  its own certificate.  ``bench run --zenoh-config DIR`` gives each process its file.

What the access control allows (``tricod/*/...``, any run id): the world publishes
``world/**`` and reads ``coord/command``; the coordinator publishes ``coord/command`` and
reads ``world/state`` and every ``agent/*/proposal``; agent i publishes only
``agent/i/proposal`` and reads only ``world/obs/i``; the world and the coordinator publish
``events``; ``observer`` reads everything and publishes nothing.  Every process announces
its own liveliness token and stream end and watches the others'.  Anything else - a
client without a certificate of this CA, an observer or agent publishing a ``Command`` -
is refused by the router (``tests/bench/test_security.py``).
"""

from __future__ import annotations

import datetime
import ipaddress
import json
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

VALID_DAYS = 30


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _write_key(key, path: Path) -> None:
    path.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                       serialization.NoEncryption()))
    path.chmod(0o600)


def _cert(subject: str, issuer: x509.Name, pub, signer, ca: bool, sans: list) -> x509.Certificate:
    now = datetime.datetime.now(datetime.timezone.utc)
    b = (x509.CertificateBuilder().subject_name(_name(subject)).issuer_name(issuer).public_key(pub)
         .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
         .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
         .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))
    if sans:
        b = b.add_extension(x509.SubjectAlternativeName(sans), critical=False)
    return b.sign(signer, hashes.SHA256())


def make_certs(out: Path, names: list[str], hosts: list[str]) -> None:
    """A CA and one certificate per name (CN = name); the router's valid for ``hosts`` (names or IPs)."""
    out.mkdir(parents=True, exist_ok=True)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = _cert("tricod-bench CA", _name("tricod-bench CA"), ca_key.public_key(), ca_key, True, [])
    (out / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    for n in names:
        key = ec.generate_private_key(ec.SECP256R1())
        sans = []
        if n == "router":
            for h in hosts:
                try:
                    sans.append(x509.IPAddress(ipaddress.ip_address(h)))
                except ValueError:
                    sans.append(x509.DNSName(h))
        else:
            sans.append(x509.DNSName(n))
        cert = _cert(n, ca.subject, key.public_key(), ca_key, False, sans)
        (out / f"{n}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        _write_key(key, out / f"{n}.key")


def _rule(rid: str, messages: list[str], keys: list[str], flows: list[str]) -> dict:
    return {"id": rid, "permission": "allow", "flows": flows, "messages": messages,
            "key_exprs": [f"tricod/*/{k}" for k in keys]}


def _publishes(rid: str, keys: list[str]) -> list[dict]:
    return [_rule(rid, ["put"], keys, ["ingress"])]


def _reads(rid: str, keys: list[str]) -> list[dict]:
    """Declaring a subscriber (from the client) and being delivered the samples (to it); not publishing."""
    return [_rule(f"{rid}: subscribe", ["declare_subscriber"], keys, ["ingress"]),
            _rule(f"{rid}: deliver", ["put"], keys, ["egress"])]


def acl(n_cavs: int) -> dict:
    """Zenoh's ``access_control`` block of the router (see the module docstring)."""
    shared = [  # what every process may do: watch liveliness and stream ends
        _rule("watch liveliness", ["declare_liveliness_subscriber", "liveliness_query"], ["alive/**"], ["ingress"]),
        _rule("see liveliness", ["liveliness_token", "reply"], ["alive/**"], ["egress"]),
        # a Zenoh publisher sends only where a subscriber was declared to it; subscriptions may be wider than
        # what the publisher may put (the coordinator's agent/*/proposal, an observer's **)
        _rule("learn of subscribers", ["declare_subscriber"], ["**"], ["egress"]),
        *_reads("stream ends", ["streams/**"])]
    roles = {"world": ("world/0", _publishes("world publishes", ["world/**", "events"])
                       + _reads("world reads", ["coord/command"])),
             "coordinator": ("coordinator/0", _publishes("coordinator publishes", ["coord/command", "events"])
                             + _reads("coordinator reads", ["world/state", "agent/*/proposal"])),
             "observer": (None, _reads("observer reads", ["**"]))}
    for i in range(n_cavs):
        roles[f"agent{i}"] = (f"agent/{i}", _publishes(f"agent{i} publishes", [f"agent/{i}/proposal"])
                              + _reads(f"agent{i} reads", [f"world/obs/{i}"]))
    rules, policies = list(shared), []
    for name, (ident, own) in roles.items():
        if ident is not None:  # its own liveliness token and stream end
            own = own + [_rule(f"{name} is alive", ["liveliness_token"], [f"alive/{ident}"], ["ingress"]),
                         *_publishes(f"{name} ends streams", [f"streams/{ident}"])]
        rules += own
        policies.append({"id": name, "rules": [r["id"] for r in shared + own], "subjects": [name]})
    subjects = [{"id": n, "cert_common_names": [n]} for n in roles]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def make_profiles(out: str | Path, n_cavs: int, endpoint: str) -> list[Path]:
    """Certificates and one Zenoh config per process (see the module docstring); the paths written."""
    out = Path(out).resolve()
    proto, addr = endpoint.split("/", 1)
    if proto != "tls":
        raise ValueError(f"endpoint {endpoint!r}: a secured bus listens on tls/HOST:PORT")
    host = addr.rsplit(":", 1)[0].strip("[]")
    names = ["router", "world", "coordinator", *(f"agent{i}" for i in range(n_cavs)), "observer"]
    make_certs(out, names, sorted({host, "localhost", "127.0.0.1"}))
    files = []
    for n in names:
        tls = {"root_ca_certificate": str(out / "ca.pem"), "enable_mtls": True}
        if n == "router":
            tls |= {"listen_private_key": str(out / "router.key"), "listen_certificate": str(out / "router.pem")}
            conf = {"listen": {"endpoints": [endpoint]}, "transport": {"link": {"tls": tls}},
                    "access_control": acl(n_cavs)}
        else:
            tls |= {"connect_private_key": str(out / f"{n}.key"), "connect_certificate": str(out / f"{n}.pem")}
            conf = {"connect": {"endpoints": [endpoint]}, "transport": {"link": {"tls": tls}}}
        p = out / f"{n}.json5"
        p.write_text(f"// Zenoh config of {n}, written by bench certs (json is json5)\n" + json.dumps(conf, indent=2))
        files.append(p)
    return files
