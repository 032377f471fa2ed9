"""Running roc-validator offline on a crate written by `dpm crate` (tests only).

Offline the validator serves remote documents only from its HTTP cache (requests-cache, SQLite;
`--cache-path`), and it needs one: the crate's JSON-LD context. A crate for the Provenance Run
Crate 0.5 profile is an RO-Crate 1.1, whose context no installed package ships; the `rocrate`
wheel ships the RO-Crate 1.3 context (rocrate/data/ro-crate.jsonld). The stand-in seeded under
the 1.1 URL is that document with its four bioschemas terms (ComputationalWorkflow,
FormalParameter, input, output) at their RO-Crate 1.1 IRIs (https://bioschemas.org/<term>, where
1.3 has https://bioschemas.org/terms/<term>); every other term dpm crate writes has the same IRI
in both (schema.org's), and sha256 / resourceUsage are defined in the crate's own context.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from importlib.resources import files
from pathlib import Path

CONTEXT_11 = "https://w3id.org/ro/crate/1.1/context"
PROFILE = "provenance-run-crate-0.5"


def context_11() -> bytes:
    doc = json.loads(files("rocrate").joinpath("data/ro-crate.jsonld").read_text())
    ctx = doc["@context"]
    for term, iri in list(ctx.items()):
        if isinstance(iri, str) and iri.startswith("https://bioschemas.org/terms/"):
            ctx[term] = iri.replace("/terms/", "/")
    return json.dumps(doc).encode()


def seed_cache(cache: Path) -> None:
    """Store the context as the validator's cached GET response for CONTEXT_11."""
    import requests
    import requests_cache
    import urllib3

    session = requests_cache.CachedSession(
        str(cache), backend="sqlite", expire_after=-1, allowable_codes=(200, 302, 404)
    )
    body, headers = context_11(), {"Content-Type": "application/ld+json"}
    request = requests.Request("GET", CONTEXT_11, headers={"Accept": "application/ld+json"})
    response = requests.Response()
    response.status_code, response.reason, response.url = 200, "OK", CONTEXT_11
    response._content, response.encoding = body, "utf-8"
    response.headers.update(headers)
    response.request = request.prepare()
    response.raw = urllib3.HTTPResponse(
        body=io.BytesIO(body),
        headers=headers,
        status=200,
        preload_content=False,
        request_url=CONTEXT_11,
    )
    session.cache.save_response(response)


def validate(crate: Path, cache: Path) -> subprocess.CompletedProcess:
    """`rocrate-validator validate -p provenance-run-crate-0.5 -l required --offline`."""
    validator = Path(sys.executable).parent / "rocrate-validator"
    cmd = [str(validator), "validate", "-p", PROFILE, "-l", "required", "--offline"]
    cmd += ["--cache-path", str(cache), "--no-paging", "-v", "-w", "200", str(crate)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)
