"""Benchmark of the model's validation (a script, not a test): eigenvalue checks vs ours.

The baseline validates M, K, C the plain way: ``eigvalsh`` of each (M positive definite, K and C
positive semi-definite) plus the generalised eigenproblem K phi = w^2 M phi for rigid-body
modes: four eigenvalue decompositions. Ours
(:class:`shakerdesign.model.building.BuildingModel`) uses a
Cholesky factor for M and C and reads K's definiteness from the one generalised eigenproblem,
computing eigenvalues only for the message of a failure. Both accept the same models; the script
checks that they agree on a good chain and print the wall-time ratio per size.

Run: ``PYTHONPATH=src python benchmarks/bench_model_checks.py [n ...]`` (default 200 500 1000).
The machine is shared: take the ratios, not the seconds.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import scipy.linalg as sla

from shakerdesign.model.building import BuildingModel, shear_building


def baseline_checks(M, K, C) -> None:
    """Four eigenvalue decompositions, as validation did it before."""
    assert np.linalg.eigvalsh(M)[0] > 0
    k = np.linalg.eigvalsh(K)
    assert k[0] >= -1e-9 * abs(k[-1])
    c = np.linalg.eigvalsh(C)
    assert c[0] >= -1e-9 * abs(c[-1])
    lam = sla.eigh(K, M, eigvals_only=True)
    assert lam[0] > 1e-12 * lam[-1]


def best_of(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main(sizes) -> None:
    print(f"{'DOFs':>6} {'baseline s':>11} {'ours s':>9} {'ratio':>7}")
    for n in sizes:
        chain = shear_building(np.full(n, 1e5), np.full(n, 2e8))
        M, K = chain.M, chain.K
        C = 1e-3 * K + 0.05 * M
        base = best_of(lambda: baseline_checks(M, K, C))  # noqa: B023 - run now, in the loop
        ours = best_of(lambda: BuildingModel(M, K, C))  # noqa: B023
        print(f"{n:>6} {base:>11.3f} {ours:>9.3f} {base / ours:>7.2f}", flush=True)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [200, 500, 1000])
