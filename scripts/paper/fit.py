"""scripts/paper/fit.py: the fits the cost model (model.py) is made of.

Least squares by the normal equations, with every coefficient >= 0 (nnls),
and once more without the worst 10% of residuals (robust): a few
parameters each, no numpy (make paper needs only python3).
selfcheck.py plants models these must recover.
"""


def lstsq(X, y):
    """Least squares by the normal equations (a few parameters)."""
    n = len(X[0])
    A = [[sum(r[i] * r[j] for r in X) for j in range(n)] for i in range(n)]
    b = [sum(r[i] * yy for r, yy in zip(X, y)) for i in range(n)]
    for i in range(n):   # ridge-small regularisation keeps degenerate columns solvable
        A[i][i] += 1e-9 * (A[i][i] + 1.0)
    for i in range(n):
        piv = max(range(i, n), key=lambda r: abs(A[r][i]))
        A[i], A[piv] = A[piv], A[i]
        b[i], b[piv] = b[piv], b[i]
        if abs(A[i][i]) < 1e-300:
            continue
        for r in range(i + 1, n):
            m = A[r][i] / A[i][i]
            for c in range(i, n):
                A[r][c] -= m * A[i][c]
            b[r] -= m * b[i]
    x = [0.0] * n
    for i in reversed(range(n)):
        s = b[i] - sum(A[i][j] * x[j] for j in range(i + 1, n))
        x[i] = s / A[i][i] if abs(A[i][i]) > 1e-300 else 0.0
    return x


def nnls(X, y):
    """Least squares with every coefficient >= 0: columns whose coefficient
    comes out negative are dropped (set to 0) and the rest refitted, which
    is enough for these few, well-separated regressors."""
    active = list(range(len(X[0])))
    while True:
        sub = lstsq([[r[i] for i in active] for r in X], y) if active else []
        coef = [0.0] * len(X[0])
        for i, c in zip(active, sub):
            coef[i] = c
        neg = [i for i in active if coef[i] < 0]
        if not neg:
            return coef
        active.remove(min(neg, key=lambda i: coef[i]))


def robust(fit, X, y):
    """fit, then once more without the worst 10% of residuals (the machine
    is shared: a few frames were slowed by cache and memory contention)."""
    c = fit(X, y)
    res = [abs(sum(a * b for a, b in zip(x, c)) - yy) for x, yy in zip(X, y)]
    if len(res) < 10:
        return c
    cut = sorted(res)[int(0.9 * (len(res) - 1))]
    keep = [i for i, r in enumerate(res) if r <= cut]
    return fit([X[i] for i in keep], [y[i] for i in keep])
