"""CPython's ``math.hypot(a, b)`` for compiled code (the compiled twin of the robot's distance rule).

numba's ``math.hypot`` is libm's, which differs from CPython's (Modules/mathmodule.c: vector_norm with
scaling, a compensated sum and a corrected square root) in the last bit now and then; the robot's step
uses the distance to its target, so the compiled engine runs this instead (tests/controller/sim/test_compiled_trial.py
checks it against ``math.hypot``).
"""

from __future__ import annotations

import math

from numba.extending import register_jitable


@register_jitable
def _dl_mul(x, y):
    """Veltkamp-Dekker product as CPython's math.hypot does it (Modules/mathmodule.c: dl_mul)."""
    t = x * 134217729.0
    xh = t - (t - x)
    xl = x - xh
    t = y * 134217729.0
    yh = t - (t - y)
    yl = y - yh
    p = xh * yh
    q = xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


def cpython_hypot(a, b):
    """CPython's math.hypot(a, b)."""
    a = abs(a)
    b = abs(b)
    mx = a if a > b else b
    if math.isinf(mx):
        return mx
    if a != a or b != b:
        return math.nan
    if mx == 0.0:
        return mx
    _, e = math.frexp(mx)
    scale = math.ldexp(1.0, -e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    for x in (a, b):
        x *= scale
        hi, lo = _dl_mul(x, x)
        s = csum + hi
        frac2 += hi - (s - csum)
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _dl_mul(-h, h)
    s = csum + hi
    frac2 += hi - (s - csum)
    csum = s
    frac1 += lo
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return h / scale
