"""Small dense linear algebra whose bits are the same on every host.

LAPACK and BLAS (through numpy and scipy) pick their kernels by the CPU: OpenBLAS runs other
code on AVX-512, AVX2 and older cores, which sums in other orders. The controllers' design
problems are tiny (a 4-state Riccati equation), so they are solved here in plain Python floats,
every operation in a fixed order: Gaussian elimination with partial pivoting, a Lyapunov
equation through its Kronecker form, and the continuous algebraic Riccati equation by
Kleinman's Newton iteration (each step a Lyapunov solve; quadratic convergence from any
stabilizing gain).
"""

from __future__ import annotations

Matrix = list[list[float]]


def matmul(a: Matrix, b: Matrix) -> Matrix:
    """a b, each entry summed in index order."""
    inner, cols = len(b), len(b[0])
    out = []
    for row in a:
        out_row = []
        for j in range(cols):
            acc = 0.0
            for k in range(inner):
                acc += row[k] * b[k][j]
            out_row.append(acc)
        out.append(out_row)
    return out


def transpose(a: Matrix) -> Matrix:
    return [list(column) for column in zip(*a, strict=True)]


def add(a: Matrix, b: Matrix, scale: float = 1.0) -> Matrix:
    """a + scale b."""
    return [
        [x + scale * y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)
    ]


def solve(a: Matrix, b: Matrix) -> Matrix:
    """x with a x = b (a square), by Gaussian elimination with partial pivoting; raises
    ValueError for a singular a."""
    n = len(a)
    m = [list(map(float, row)) + list(map(float, rhs)) for row, rhs in zip(a, b, strict=True)]
    width = len(m[0])
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(m[r][col]))  # first of equal maxima
        if m[pivot][col] == 0.0:
            raise ValueError("singular matrix")
        m[col], m[pivot] = m[pivot], m[col]
        for r in range(col + 1, n):
            factor = m[r][col] / m[col][col]
            if factor != 0.0:
                for c in range(col, width):
                    m[r][c] -= factor * m[col][c]
    x = [[0.0] * (width - n) for _ in range(n)]
    for r in range(n - 1, -1, -1):
        for c in range(width - n):
            acc = m[r][n + c]
            for k in range(r + 1, n):
                acc -= m[r][k] * x[k][c]
            x[r][c] = acc / m[r][r]
    return x


def lyapunov(a: Matrix, q: Matrix) -> Matrix:
    """P with a^T P + P a + q = 0 (a Hurwitz), from the n^2 x n^2 Kronecker system."""
    n = len(a)
    size = n * n
    system = [[0.0] * size for _ in range(size)]
    for i in range(n):
        for j in range(n):
            row = i * n + j  # entry (i, j) of a^T P + P a = sum_k a[k][i] P[k][j] + P[i][k] a[k][j]
            for k in range(n):
                system[row][k * n + j] += a[k][i]
                system[row][i * n + k] += a[k][j]
    rhs = [[-q[i][j]] for i in range(n) for j in range(n)]
    flat = solve(system, rhs)
    p = [[flat[i * n + j][0] for j in range(n)] for i in range(n)]
    return [[0.5 * (p[i][j] + p[j][i]) for j in range(n)] for i in range(n)]  # symmetric


def care_gain(a: Matrix, b: Matrix, q: Matrix, r: Matrix, s: Matrix, k0: Matrix,
              iterations: int = 60) -> tuple[Matrix, Matrix]:  # fmt: skip
    """The LQR gain K (u = -K x) and Riccati solution P of x' = a x + b u with cost
    x'Qx + 2 x'S u + u'R u, by Kleinman's iteration from the stabilizing gain ``k0``: the cost
    of K_i solves a Lyapunov equation for P_i, and K_{i+1} = R^-1 (b' P_i + S'). Stops when
    K repeats to the bit (or after ``iterations``; it converges in about ten)."""
    bt, st = transpose(b), transpose(s)
    k = k0
    p: Matrix = []
    for _ in range(iterations):
        closed = add(a, matmul(b, k), -1.0)
        kt = transpose(k)
        cost = add(add(add(q, matmul(s, k), -1.0), matmul(kt, st), -1.0), matmul(kt, matmul(r, k)))
        p = lyapunov(closed, cost)
        new = solve(r, add(matmul(bt, p), st))
        if new == k:
            break
        k = new
    return k, p
