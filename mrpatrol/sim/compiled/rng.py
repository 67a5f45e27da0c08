"""The two random streams of the Python engine, re-implemented for the compiled engine.

* **CPython's ``random.Random``** (the comm bus's loss draws): MT19937 (Matsumoto &
  Nishimura 1998, "Mersenne Twister: a 623-dimensionally equidistributed uniform
  pseudo-random number generator", ACM TOMACS 8(1)) and ``random()``'s 53-bit float from
  two 32-bit outputs, ``(a·2²⁶ + b) / 2⁵³`` with ``a = x₁ >> 5``, ``b = x₂ >> 6``
  (CPython ``Modules/_randommodule.c``, ``random_random``). The state is taken from
  ``random.Random(seed).getstate()``, so the seeding is CPython's own.
* **numpy's PCG64** behind each robot's ``numpy.random.Generator`` (tie-breaking):
  O'Neill 2014, "PCG: A family of simple fast space-efficient statistically good
  algorithms for random number generation" (XSL-RR 128/64 output, the 128-bit LCG with
  multiplier 0x2360ED051FC65DA44385DF649FCCF645), numpy's 32-bit draw that halves one
  64-bit output (low half first, high half kept for the next call) and
  ``Generator.integers(n)``'s Lemire rejection method (Lemire 2019, "Fast random integer
  generation in an interval", ACM TOMACS 29(1)) on 32 bits for ranges below 2³²; a range
  of one value draws nothing.

State layouts (plain arrays, so the kernels can hold one per robot):

* MT: ``int64[625]`` — the 624 words, then the index;
* PCG: ``uint64[k, 5]`` (one row per robot) — state high, state low, increment high, increment low, and the
  buffered 32-bit half plus 2³² when one is buffered (0 otherwise).
"""

from __future__ import annotations

import random

import numpy as np
from numba import njit

_MASK32 = 0xFFFFFFFF
_U = np.uint64
_MUL_HI = _U(0x2360ED051FC65DA4)
_MUL_LO = _U(0x4385DF649FCCF645)
_M32 = _U(0xFFFFFFFF)
_S32 = _U(32)
_S58 = _U(58)
_S64M = _U(63)
_ONE = _U(1)
_ZERO = _U(0)
_HAS = _U(1 << 32)


# ------------------------------------------------------------------ MT19937
def mt_state(rng: random.Random) -> np.ndarray:
    """A ``random.Random``'s state as the kernels' ``int64[625]``."""
    version, internal, _gauss = rng.getstate()
    if version != 3 or len(internal) != 625:  # pragma: no cover - CPython's format since 2.4
        raise RuntimeError("unexpected random.Random state format")
    return np.array(internal, dtype=np.int64)


@njit(cache=True, nogil=True)
def _mt_twist(mt: np.ndarray) -> None:
    n, m = 624, 397
    for kk in range(n):
        y = (mt[kk] & 0x80000000) | (mt[(kk + 1) % n] & 0x7FFFFFFF)
        v = mt[(kk + m) % n] ^ (y >> 1)
        if y & 1:
            v ^= 0x9908B0DF
        mt[kk] = v
    mt[n] = 0


@njit(cache=True, nogil=True)
def mt_uint32(mt: np.ndarray) -> int:
    """MT19937's next 32-bit output (``genrand_uint32``)."""
    if mt[624] >= 624:
        _mt_twist(mt)
    i = mt[624]
    y = mt[i]
    mt[624] = i + 1
    y ^= y >> 11
    y ^= (y << 7) & 0x9D2C5680
    y ^= (y << 15) & 0xEFC60000
    y ^= y >> 18
    return y & 0xFFFFFFFF


@njit(cache=True, nogil=True)
def mt_random(mt: np.ndarray) -> float:
    """``random.Random.random()``: a float in [0, 1) with 53 random bits."""
    a = mt_uint32(mt) >> 5
    b = mt_uint32(mt) >> 6
    return (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)


# ------------------------------------------------------------------ PCG64
def pcg_state(gen: np.random.Generator) -> np.ndarray:
    """A PCG64-backed ``Generator``'s state as one row ``uint64[5]`` of the kernels' table."""
    st = gen.bit_generator.state
    if st.get("bit_generator") != "PCG64":
        raise RuntimeError(f"the compiled engine replays PCG64 only, not {st.get('bit_generator')}")
    s, inc = st["state"]["state"], st["state"]["inc"]
    buf = (int(st["uinteger"]) & _MASK32) + (1 << 32) if st["has_uint32"] else 0
    return np.array([s >> 64, s & ((1 << 64) - 1), inc >> 64, inc & ((1 << 64) - 1), buf],
                    dtype=np.uint64)


@njit(cache=True, nogil=True)
def _mul64(a, b):
    """Full 64 × 64 → 128-bit product as (high, low) uint64 words."""
    a_lo, a_hi = a & _M32, a >> _S32
    b_lo, b_hi = b & _M32, b >> _S32
    ll = a_lo * b_lo
    lh = a_lo * b_hi
    hl = a_hi * b_lo
    hh = a_hi * b_hi
    mid = (ll >> _S32) + (lh & _M32) + (hl & _M32)
    lo = (ll & _M32) | ((mid & _M32) << _S32)
    hi = hh + (lh >> _S32) + (hl >> _S32) + (mid >> _S32)
    return hi, lo


@njit(cache=True, nogil=True)
def pcg_uint64(st: np.ndarray, a: int):
    """PCG64's next 64-bit output (stream ``a``, row of ``st``): step the LCG, then XSL-RR
    of the new state."""
    hi, lo = st[a, 0], st[a, 1]
    p_hi, p_lo = _mul64(lo, _MUL_LO)
    p_hi = p_hi + lo * _MUL_HI + hi * _MUL_LO
    n_lo = p_lo + st[a, 3]
    carry = _ONE if n_lo < p_lo else _ZERO
    n_hi = p_hi + st[a, 2] + carry
    st[a, 0], st[a, 1] = n_hi, n_lo
    x = n_hi ^ n_lo
    rot = n_hi >> _S58
    return (x >> rot) | (x << ((_S64M + _ONE - rot) & _S64M))


@njit(cache=True, nogil=True)
def pcg_uint32(st: np.ndarray, a: int) -> int:
    """numpy's ``next_uint32`` of PCG64: the low half of a fresh 64-bit output, the high
    half on the next call."""
    if st[a, 4] != _ZERO:
        v = st[a, 4] & _M32
        st[a, 4] = _ZERO
        return np.int64(v)
    x = pcg_uint64(st, a)
    st[a, 4] = (x >> _S32) | _HAS
    return np.int64(x & _M32)


@njit(cache=True, nogil=True)
def pcg_integers(st: np.ndarray, a: int, n: int) -> int:
    """``Generator.integers(n)`` from stream ``a`` (row of ``st``), for 1 ≤ n < 2³¹
    (numpy's 32-bit Lemire path)."""
    rng = n - 1
    if rng == 0:
        return 0
    excl = rng + 1
    m = pcg_uint32(st, a) * excl
    left = m & 0xFFFFFFFF
    if left < excl:
        threshold = (0xFFFFFFFF - rng) % excl
        while left < threshold:
            m = pcg_uint32(st, a) * excl
            left = m & 0xFFFFFFFF
    return m >> 32
