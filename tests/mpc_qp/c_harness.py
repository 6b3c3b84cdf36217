"""Build and run the emitted C (codegen.qp_c) on the host: a stdin-driven harness.

The harness reads ``n`` parameter vectors (np doubles each, text) and prints one line per
vector: ``status iterations u_0 … u_{m−1}`` (the NM entries of the move, 17 significant
digits; the explicit law writes u_0 only).  Modes: 0 = cold start for
every vector (``qp_reset`` first), 1 = warm chain (the solver's own static working set),
2 = explicit law.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from codegen.qp_c import CSource

HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include "PFXqp.h"
int main(int argc, char **argv)
{
    int n = (argc > 2) ? atoi(argv[1]) : 0;
    int mode = (argc > 2) ? atoi(argv[2]) : 0;
    int i, k, q, it, st;
    PFXreal p[PFXNP];
    PFXreal u[PFXNM];
    double v;
    for (i = 0; i < n; ++i) {
        for (k = 0; k < PFXNP; ++k) {
            if (scanf("%lf", &v) != 1) {
                return 2;
            }
            p[k] = (PFXreal)v;
        }
        it = -1;
        for (q = 0; q < PFXNM; ++q) { u[q] = (PFXreal)0; }
        if (mode == 0) {
            PFXqp_reset();
            st = PFXqp_solve(p, u, &it);
        } else if (mode == 1) {
            st = PFXqp_solve(p, u, &it);
        } else {
#ifdef PFXHAS_EXPLICIT
            st = PFXexplicit_eval(p, u);
#else
            st = -1;
#endif
        }
        printf("%d %d", st, it);
        for (q = 0; q < PFXNM; ++q) { printf(" %.17g", (double)u[q]); }
        printf("\n");
    }
    return 0;
}
"""

CFLAGS = ("-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
          "-fsanitize=address,undefined", "-fno-sanitize-recover=all")


def build(src: CSource, prefix: str, workdir: Path, name: str,
          cflags: tuple[str, ...] = CFLAGS) -> Path:
    """Write the sources and the harness into ``workdir`` and compile them with gcc."""
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / src.header_name).write_text(src.header)
    (workdir / src.source_name).write_text(src.source)
    main = workdir / f"{name}_main.c"
    main.write_text(HARNESS.replace("PFX", prefix))
    exe = workdir / name
    subprocess.run(["gcc", *cflags, "-o", str(exe), str(main), str(workdir / src.source_name)],
                   check=True, capture_output=True, text=True)
    return exe


def run(exe: Path, P: np.ndarray, mode: int) -> list[tuple[int, int, float]]:
    """Run the harness on the rows of P; [(status, iterations, u), …] with u a float for one
    input and an (m,) array for m inputs."""
    text = "\n".join(" ".join(repr(float(x)) for x in row) for row in P) + "\n"
    out = subprocess.run([str(exe), str(len(P)), str(mode)], input=text, capture_output=True,
                         text=True, check=True)
    rows = []
    for line in out.stdout.splitlines():
        st, it, *u = line.split()
        uu = np.array([float(v) for v in u])
        rows.append((int(st), int(it), float(uu[0]) if uu.size == 1 else uu))
    assert len(rows) == len(P), out.stderr
    return rows
