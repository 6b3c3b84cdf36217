"""``sbw-design certify FILE -o NEW``: re-certify a deliberately edited gain file.

Runs the full verification of FILE from its plant and gains (its digest and stored claims are
not trusted: FILE may have been edited on purpose) and writes NEW, an honest v2 file: the
δ-model and every claim recomputed, a new digest, ``provenance.certified_from`` naming FILE
(path, SHA-256 of its bytes, whether its digest was intact). Exit 4 and nothing written when
the verification fails.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from sbw_design.cli import options as opt
from sbw_design.cli.verify import report_lines
from sbw_design.design.gainfile import SCHEMA, check_digest, load_gainfile, write_gainfile
from sbw_design.design.verify import recomputed_claims, verify_gainfile
from sbw_design.errors import VerificationFailed
from sbw_design.io import read_json


def _digest_status(file: Path) -> str:
    data, _ = read_json(file, "FILE", "gain file")
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        return f"no digest ({data.get('schema') if isinstance(data, dict) else 'not v2'})"
    try:
        check_digest(data, str(file))
    except VerificationFailed as exc:
        return "edited: " + str(exc).split("edited after synthesis: ", 1)[-1].split(" (")[0]
    return "intact"


def certify(
    file: Annotated[Path, typer.Argument(help="Gain file to re-certify.")],
    output: Annotated[Path, typer.Option("-o", "--output", help="New gain file.")],
) -> None:
    """Verify FILE from first principles and write an honest, newly digested copy."""
    opt.output_file(output, "--output")
    gf, raw = load_gainfile(file, digest=False)
    status = _digest_status(file)
    v = verify_gainfile(gf, check_claims=False)
    typer.echo("\n".join(report_lines(file, v)))
    if not v.holds:
        raise VerificationFailed(f"{file}: not certified: " + "; ".join(v.reasons)
                                 + " (nothing written)")
    new = replace(gf, delta={k: getattr(v.model, k) for k in ("A", "B", "C", "E", "Bt")},
                  claims=recomputed_claims(v),
                  certificate={**dict(gf.certificate), "verifier": v.to_dict()},
                  provenance={k: x for k, x in gf.provenance.items()
                              if k not in ("created", "tool_version", "command")})
    src = {"path": str(file), "sha256": hashlib.sha256(raw).hexdigest(), "digest": status,
           "schema": gf.read_as}
    write_gainfile(output, new, command="certify", provenance={"certified_from": src})
    typer.echo(f"wrote {output} (certified from {file}: digest {status})")


def register(app: typer.Typer) -> None:
    """Add ``certify``."""
    app.command("certify")(certify)
