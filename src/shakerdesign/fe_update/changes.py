"""What an update did to a matrix, entry by entry, and which changes are not physical.

A structural engineer reads an updated stiffness matrix for three things: how much each
diagonal term (a floor's own stiffness) moved, whether a coupling term changed sign (a floor
that pulled its neighbour now pushes it: a different structure, not a corrected one), and
whether a coupling grew by an order of magnitude. :func:`matrix_changes` lists all three.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["MatrixChanges", "matrix_changes", "SIGNIFICANT_COUPLING", "GROWTH_FLAG"]

#: A coupling is significant when its magnitude exceeds this share of the smaller of the two
#: diagonal terms it connects (before or after the update).
SIGNIFICANT_COUPLING = 0.01
#: A coupling growing by this factor or more is flagged.
GROWTH_FLAG = 10.0


@dataclass
class MatrixChanges:
    """Entry-by-entry change of a symmetric matrix (``before`` -> ``after``)."""

    before: np.ndarray
    after: np.ndarray
    dofs: list
    diagonal_ratio: np.ndarray
    sign_changes: list[tuple[int, int]] = field(default_factory=list)
    grown: list[tuple[int, int]] = field(default_factory=list)

    @property
    def flags(self) -> list[str]:
        """One line per non-physical entry (floor labels, values in MN/m for stiffness)."""
        out = []
        d = self.dofs
        for i, j in self.sign_changes:
            out.append(f"K[{d[i]},{d[j]}] changes sign: {self.before[i, j] / 1e6:+.4g} -> "
                       f"{self.after[i, j] / 1e6:+.4g} MN/m")
        for i, j in self.grown:
            out.append(f"K[{d[i]},{d[j]}] grows {abs(self.after[i, j] / self.before[i, j]):.3g}"
                       f"x: {self.before[i, j] / 1e6:+.4g} -> {self.after[i, j] / 1e6:+.4g} MN/m")
        return out

    def to_dict(self) -> dict:
        d = self.dofs
        return {
            "before": self.before.tolist(),
            "after": self.after.tolist(),
            "diagonal_ratio": self.diagonal_ratio.tolist(),
            "sign_changes": [[d[i], d[j]] for i, j in self.sign_changes],
            "grown_tenfold": [[d[i], d[j]] for i, j in self.grown],
            "flags": self.flags,
            "significant_coupling": SIGNIFICANT_COUPLING,
        }

    def table(self) -> str:
        """Every upper-triangle entry: before, after (MN/m), ratio and its flag."""
        lines = ["entry     before MN/m   after MN/m    ratio  flag"]
        sign, grown = set(self.sign_changes), set(self.grown)
        n = self.before.shape[0]
        for i in range(n):
            for j in range(i, n):
                b, a = self.before[i, j], self.after[i, j]
                ratio = a / b if b != 0 else float("inf")
                flag = ("sign" if (i, j) in sign else "") + ("x10" if (i, j) in grown else "")
                lines.append(f"K[{self.dofs[i]},{self.dofs[j]}]  {b / 1e6:12.4f} {a / 1e6:12.4f} "
                             f"{ratio:8.3f}  {flag}")
        return "\n".join(lines)


def matrix_changes(before, after, dofs=None) -> MatrixChanges:
    """Compare two symmetric matrices entry by entry.

    A coupling (i != j) *changes sign* when it is significant after the update (|K_ij| above
    :data:`SIGNIFICANT_COUPLING` of min(K_ii, K_jj)) and its sign differs from a non-zero
    one before (a negligible coupling becoming a significant one of the other sign counts);
    it *grows* when it is significant after and |after / before| >= :data:`GROWTH_FLAG`.

    Examples
    --------
    >>> import numpy as np
    >>> from shakerdesign.fe_update.changes import matrix_changes
    >>> K0 = np.array([[2.0, -1.0, 0.01], [-1.0, 2.0, -1.0], [0.01, -1.0, 1.0]]) * 1e6
    >>> K1 = K0.copy(); K1[0, 2] = K1[2, 0] = -0.3e6
    >>> ch = matrix_changes(K0, K1, dofs=[1, 2, 3])
    >>> ch.sign_changes, ch.grown
    ([(0, 2)], [(0, 2)])
    """
    b = np.asarray(before, dtype=float)
    a = np.asarray(after, dtype=float)
    n = b.shape[0]
    dofs = list(dofs) if dofs is not None else list(range(1, n + 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.diag(a) / np.diag(b)
    sign, grown = [], []
    for i in range(n):
        for j in range(i + 1, n):
            scale_a = SIGNIFICANT_COUPLING * min(abs(a[i, i]), abs(a[j, j]))
            sig_a = abs(a[i, j]) > scale_a
            if sig_a and b[i, j] != 0 and np.sign(a[i, j]) != np.sign(b[i, j]):
                sign.append((i, j))
            if sig_a and (b[i, j] == 0 or abs(a[i, j] / b[i, j]) >= GROWTH_FLAG):
                grown.append((i, j))
    return MatrixChanges(before=b, after=a, dofs=dofs, diagonal_ratio=ratio,
                         sign_changes=sign, grown=grown)
