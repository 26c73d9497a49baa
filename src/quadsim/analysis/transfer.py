r"""Transfer functions, poles and zeros, controllability, observability, modes (model-spec section 8).

A single-input single-output channel :math:`G(s)=C(sI-A)^{-1}B+D` of a :class:`LinearModel` is first
reduced to its minimal part (states structurally reachable from the input and reaching the
output, then, only if needed, the controllable and observable subspaces by orthogonal block
Krylov iterations), then turned into polynomials with the Faddeev-LeVerrier recursion. For
the integrator chains of the hover model the structural reduction is exact, so
:math:`X/\tau_y=-g/(J_ys^4)` comes out with the coefficients of spec section 8 to round-off.

Optional: :func:`to_control` and :func:`to_control_tf` export to python-control when it is
installed (``pip install control``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from quadsim.analysis.linearize import LinearModel

#: Relative size below which a Krylov direction counts as zero (rank decisions).
RANK_TOL = 1e-9
#: Coefficients below this times the size of their terms are set to zero (round-off).
COEF_TOL = 1e-12


@dataclass(frozen=True, kw_only=True)
class TransferFunction:
    r"""A rational transfer function :math:`G(s)=\mathrm{num}(s)/\mathrm{den}(s)`, den monic.

    Attributes
    ----------
    num, den : ndarray
        Polynomial coefficients, highest power first (``numpy.polyval`` order).
    output, input : str
        Channel names.
    output_unit, input_unit : str
        Units; :math:`G` has units output_unit / input_unit.
    """

    num: np.ndarray
    den: np.ndarray
    output: str
    input: str
    output_unit: str = ""
    input_unit: str = ""

    def __call__(self, s: complex | np.ndarray) -> complex | np.ndarray:
        """Evaluate :math:`G(s)`."""
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    @property
    def poles(self) -> np.ndarray:
        """Roots of the denominator [rad/s]."""
        return np.roots(self.den) if len(self.den) > 1 else np.zeros(0)

    @property
    def zeros(self) -> np.ndarray:
        """Roots of the numerator [rad/s]."""
        return np.roots(self.num) if len(self.num) > 1 and np.any(self.num) else np.zeros(0)

    @property
    def high_frequency_gain(self) -> float:
        """Leading numerator coefficient (den is monic)."""
        return float(self.num[0]) if len(self.num) else 0.0

    @property
    def dc_gain(self) -> float:
        """:math:`G(0)`; ``inf`` (signed) for a pole at the origin, 0 for a zero there."""
        n0 = float(self.num[-1]) if len(self.num) else 0.0
        d0 = float(self.den[-1])
        if d0 == 0.0:
            if n0 == 0.0:  # cancel common factors s
                k = _trailing_zeros(self.num)
                j = _trailing_zeros(self.den)
                if k >= j:
                    return float(self.num[len(self.num) - 1 - j]) / float(self.den[len(self.den) - 1 - j]) if k == j else 0.0
                return float(np.copysign(np.inf, self.num[len(self.num) - 1 - k]))
            return float(np.copysign(np.inf, n0))
        return n0 / d0

    @property
    def is_zero(self) -> bool:
        """True when the input does not reach the output."""
        return not np.any(self.num)

    def __str__(self) -> str:
        return f"{self.output}/{self.input} = ({_poly_text(self.num)}) / ({_poly_text(self.den)})"

    def latex(self) -> str:
        """LaTeX fraction in :math:`s`."""
        return rf"\frac{{{self.output_tex()}}}{{{self.input_tex()}}} = \frac{{{_poly_tex(self.num)}}}{{{_poly_tex(self.den)}}}"

    def output_tex(self) -> str:
        return _name_tex(self.output)

    def input_tex(self) -> str:
        return _name_tex(self.input)


def _trailing_zeros(c: np.ndarray) -> int:
    k = 0
    for v in c[::-1]:
        if v != 0.0:
            break
        k += 1
    return k


_TEX = {"roll": r"\phi", "pitch": r"\theta", "yaw": r"\psi", "thrust": r"\delta T", "tau_x": r"\tau_x",
        "tau_y": r"\tau_y", "tau_z": r"\tau_z"}


def _name_tex(name: str) -> str:
    if name in _TEX:
        return _TEX[name]
    if "_" in name:
        head, tail = name.split("_", 1)
        sub = tail.replace("_", r"\_")
        if head in ("omega", "tau"):
            return "\\" + head + "_{" + sub + "}"
        return r"\mathrm{" + head + "}_{" + sub + "}"
    return name


def _fmt(c: float) -> str:
    return f"{c:.6g}"


def _poly_text(c: np.ndarray) -> str:
    n = len(c) - 1
    terms = []
    for i, v in enumerate(c):
        if v == 0.0:
            continue
        p = n - i
        s = "" if p == 0 else ("s" if p == 1 else f"s^{p}")
        coef = _fmt(v) if (p == 0 or abs(v) != 1.0) else ("-" if v < 0 else "")
        terms.append(f"{coef}{'*' if coef not in ('', '-') and s else ''}{s}")
    return " + ".join(terms).replace("+ -", "- ") or "0"


def _poly_tex(c: np.ndarray) -> str:
    n = len(c) - 1
    terms = []
    for i, v in enumerate(c):
        if v == 0.0:
            continue
        p = n - i
        s = "" if p == 0 else ("s" if p == 1 else f"s^{{{p}}}")
        mant = f"{v:.6g}"
        if "e" in mant:
            a, b = mant.split("e")
            mant = rf"{a}\cdot 10^{{{int(b)}}}"
        coef = mant if (p == 0 or abs(v) != 1.0) else ("-" if v < 0 else "")
        terms.append(f"{coef}\\,{s}" if coef not in ("", "-") and s else f"{coef}{s}")
    return " + ".join(terms).replace("+ -", "- ") or "0"


# ----------------------------------------------------------------------------------------------
# Reduction and polynomials

def _structural_subset(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """States reachable from input column ``b`` and reaching output row ``c`` through nonzero entries of A."""
    n = A.shape[0]
    nz = A != 0.0
    reach = b != 0.0
    frontier = reach.copy()
    while frontier.any():
        new = nz[:, frontier].any(axis=1) & ~reach
        reach |= new
        frontier = new
    seen = c != 0.0
    frontier = seen.copy()
    while frontier.any():
        new = nz[frontier, :].any(axis=0) & ~seen
        seen |= new
        frontier = new
    return np.flatnonzero(reach & seen) if n else np.zeros(0, int)


def krylov_basis(A: np.ndarray, B: np.ndarray, tol: float = RANK_TOL) -> np.ndarray:
    r"""Orthonormal basis of the controllable subspace :math:`\mathrm{span}[B,AB,A^2B,\dots]`.

    Block Krylov iteration with two passes of Gram-Schmidt and an SVD rank decision per
    block; a direction counts if its norm exceeds ``tol`` times the scale of the block that
    produced it.
    """
    n = A.shape[0]
    V = np.zeros((n, 0))
    W = np.array(B, dtype=float).reshape(n, -1)
    scale = max(np.linalg.norm(W), 1e-300)
    for _ in range(n + 1):
        for _ in range(2):
            W = W - V @ (V.T @ W)
        if W.size == 0:
            break
        U, s, _ = np.linalg.svd(W, full_matrices=False)
        r = int(np.sum(s > tol * scale))
        if r == 0 or V.shape[1] >= n:
            break
        Vn = U[:, :r]
        V = np.hstack([V, Vn])
        W = A @ Vn
        scale = max(np.linalg.norm(A, 2), 1e-300)
    return V[:, :n]


def _balanced(A: np.ndarray, B: np.ndarray, C: np.ndarray):
    """Diagonal state scaling (``scipy.linalg.matrix_balance``) for rank decisions."""
    if A.size == 0:
        return A, B, C
    _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return (A * sc[None, :]) / sc[:, None], B / sc[:, None], C * sc[None, :]


def _char_poly(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Characteristic polynomial from the eigenvalues, and the size of its terms (for cleaning).

    LAPACK's balancing isolates the eigenvalues of triangular parts (integrator chains, lags)
    exactly, so their coefficients are exact; the recursion of Faddeev-LeVerrier would lose them
    to cancellation.
    """
    lam = np.linalg.eigvals(A) if A.size else np.zeros(0)
    den = np.real(np.poly(lam)) if lam.size else np.ones(1)
    size = np.poly(-np.abs(lam)).real if lam.size else np.ones(1)
    return den, np.abs(size)


def _faddeev_leverrier(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Polynomials of :math:`c(sI-A)^{-1}b+d`, with :math:`\operatorname{adj}(sI-A)=\sum_k M_ks^{n-k}`,
    :math:`M_1=I`, :math:`M_{k+1}=AM_k+a_kI` (Faddeev-LeVerrier, :math:`a_k` the characteristic coefficients)."""
    n = A.shape[0]
    den, den_size = _char_poly(A)
    num = np.zeros(n + 1)
    num_size = np.zeros(n + 1)
    M = np.zeros((n, n))
    Mabs = np.zeros((n, n))
    Aabs = np.abs(A)
    for k in range(1, n + 1):
        M = A @ M + den[k - 1] * np.eye(n)
        Mabs = Aabs @ Mabs + den_size[k - 1] * np.eye(n)
        num[k] = c @ M @ b
        num_size[k] = np.abs(c) @ Mabs @ np.abs(b)
    num = num + d * den
    num_size = num_size + abs(d) * den_size
    den[np.abs(den) <= COEF_TOL * den_size] = 0.0
    num[np.abs(num) <= COEF_TOL * num_size] = 0.0
    return num + 0.0, den + 0.0


def transfer_function(lm: LinearModel, output: str, input: str) -> TransferFunction:
    r"""The SISO channel ``output``/``input`` of a linear model, reduced to its minimal part.

    Parameters
    ----------
    lm : LinearModel
    output : str
        An output name (see :meth:`LinearModel.with_outputs`; default outputs are the states).
    input : str
        An input name.

    Returns
    -------
    TransferFunction
        Monic denominator; numerator leading zeros stripped.
    """
    i = lm.output_index(output)
    j = lm.input_index(input)
    A = np.asarray(lm.A)
    b = np.asarray(lm.B)[:, j]
    c = np.asarray(lm.C)[i, :]
    d = float(lm.D[i, j])
    idx = _structural_subset(A, b, c)
    Ar, br, cr = A[np.ix_(idx, idx)], b[idx], c[idx]
    if len(idx):
        Ab, Bb, Cb = _balanced(Ar, br[:, None], cr[None, :])
        Vc = krylov_basis(Ab, Bb)
        if Vc.shape[1] < len(idx):
            Ab, Bb, Cb = Vc.T @ Ab @ Vc, Vc.T @ Bb, Cb @ Vc
        Vo = krylov_basis(Ab.T, Cb.T)
        if Vo.shape[1] < Ab.shape[0]:
            Ab, Bb, Cb = Vo.T @ Ab @ Vo, Vo.T @ Bb, Cb @ Vo
        Ar, br, cr = Ab, Bb[:, 0], Cb[0, :]
    num, den = _faddeev_leverrier(Ar, br, cr, d)
    nz = np.flatnonzero(num)
    num = num[nz[0]:] if nz.size else np.zeros(1)
    return TransferFunction(num=num, den=den, output=output, input=input,
                            output_unit=lm.output_units[i], input_unit=lm.input_units[j])


@dataclass(frozen=True, kw_only=True)
class TransferMatrix:
    """All channels of a MIMO linear model: ``entries[i][j]`` is output i over input j."""

    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    entries: tuple[tuple[TransferFunction, ...], ...] = field(repr=False)

    def __getitem__(self, key: tuple[str, str]) -> TransferFunction:
        o, i = key
        return self.entries[self.output_names.index(o)][self.input_names.index(i)]

    def nonzero(self) -> list[TransferFunction]:
        """The channels through which the input reaches the output."""
        return [tf for row in self.entries for tf in row if not tf.is_zero]


def transfer_matrix(lm: LinearModel) -> TransferMatrix:
    """Every output/input channel of ``lm`` (:func:`transfer_function` each)."""
    rows = tuple(tuple(transfer_function(lm, o, i) for i in lm.input_names) for o in lm.output_names)
    return TransferMatrix(output_names=lm.output_names, input_names=lm.input_names, entries=rows)


# ----------------------------------------------------------------------------------------------
# Poles, zeros, structure

def poles(lm: LinearModel) -> np.ndarray:
    """Eigenvalues of A [rad/s] (the MIMO poles before cancellations)."""
    return np.linalg.eigvals(lm.A)


def invariant_zeros(lm: LinearModel) -> np.ndarray:
    r"""Invariant (transmission) zeros of a square system: finite :math:`s` where the Rosenbrock
    matrix :math:`\begin{bmatrix}A-sI&B\\C&D\end{bmatrix}` loses rank (generalized eigenvalues)."""
    n, m = lm.B.shape
    p = lm.C.shape[0]
    if p != m:
        raise ValueError(f"invariant zeros need as many outputs as inputs, got {p} outputs and {m} inputs")
    M = np.block([[lm.A, lm.B], [lm.C, lm.D]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    z = scipy.linalg.eigvals(M, N)
    return z[np.isfinite(z)]


@dataclass(frozen=True, kw_only=True)
class StructureReport:
    """Controllability and observability of a linear model.

    Attributes
    ----------
    controllable_dim, observable_dim : int
        Dimensions of the controllable subspace of (A, B) and of the observable one of (A, C).
    n : int
        Number of states.
    """

    controllable_dim: int
    observable_dim: int
    n: int

    @property
    def controllable(self) -> bool:
        return self.controllable_dim == self.n

    @property
    def observable(self) -> bool:
        return self.observable_dim == self.n


def structure(lm: LinearModel) -> StructureReport:
    """Controllability of (A, B) and observability of (A, C) (the model's chosen outputs).

    Ranks from orthogonal block Krylov iterations on the balanced system (:func:`krylov_basis`),
    more reliable than the rank of :math:`[B, AB, \\dots]` when the scales differ by decades.
    """
    A, B, C = _balanced(lm.A, lm.B, lm.C)
    B = B / np.maximum(np.linalg.norm(B, axis=0), 1e-300)[None, :]
    C = C / np.maximum(np.linalg.norm(C, axis=1), 1e-300)[:, None]
    return StructureReport(controllable_dim=krylov_basis(A, B).shape[1], observable_dim=krylov_basis(A.T, C.T).shape[1],
                           n=lm.A.shape[0])


@dataclass(frozen=True, kw_only=True)
class Mode:
    """One eigenvalue of A with its characteristics.

    Attributes
    ----------
    eigenvalue : complex
        [rad/s].
    natural_frequency : float
        :math:`|\\lambda|` [rad/s].
    damping_ratio : float
        :math:`-\\mathrm{Re}\\lambda/|\\lambda|` (1 for a real stable pole, -1 real unstable, nan at 0).
    time_constant : float
        :math:`1/|\\mathrm{Re}\\lambda|` [s] (inf for a marginal mode).
    shape : dict
        Normalized magnitudes of the eigenvector entries above 1e-3, by state name.
    """

    eigenvalue: complex
    natural_frequency: float
    damping_ratio: float
    time_constant: float
    shape: dict[str, float] = field(repr=False)


def modes(lm: LinearModel) -> tuple[Mode, ...]:
    """Modal analysis of A: eigenvalues, frequencies, damping, time constants, mode shapes.

    Sorted by real part, most unstable first. A defective eigenvalue (the hover model's
    integrator chains, spec 7: :math:`A^4=0`) has one eigenvector per chain only; its shape
    shows the chain's end state.
    """
    lam, vec = np.linalg.eig(lm.A)
    out = []
    for k in np.argsort(-lam.real, kind="stable"):
        l = complex(lam[k])
        wn = abs(l)
        v = np.abs(vec[:, k])
        v = v / (v.max() or 1.0)
        shape = {n: float(a) for n, a in zip(lm.state_names, v) if a > 1e-3}
        out.append(Mode(eigenvalue=l, natural_frequency=wn, damping_ratio=(-l.real / wn) if wn > 0 else float("nan"),
                        time_constant=(1.0 / abs(l.real)) if l.real != 0 else float("inf"), shape=shape))
    return tuple(out)


# ----------------------------------------------------------------------------------------------
# python-control (optional)

def to_control(lm: LinearModel):
    """A ``control.StateSpace`` with the model's state, input and output names (needs python-control)."""
    control = _control()

    return control.ss(lm.A, lm.B, lm.C, lm.D, states=list(lm.state_names), inputs=list(lm.input_names),
                      outputs=list(lm.output_names))


def to_control_tf(tf: TransferFunction):
    """A ``control.TransferFunction`` of one channel (needs python-control)."""
    control = _control()

    return control.tf(tf.num, tf.den, inputs=[tf.input], outputs=[tf.output])


def _control():
    """The ``control`` module, or an ImportError naming the extra that installs it."""
    try:
        import control
    except ImportError:
        raise ImportError("python-control export needs the optional extra 'analysis': "
                          "pip install 'quadsim[analysis]'") from None
    return control
