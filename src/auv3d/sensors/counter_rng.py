"""Counter-based random numbers for the compiled sensor models.

A sensor model's draw is a pure function of the episode's key and a counter that names the
draw (the step, and which number of that step), not the next value of a stateful generator:

    z = mix64(key + (counter + 1) * GAMMA),   u = ((z >> 11) + 1/2) / 2**53 in (0, 1)

`mix64` is the finaliser of SplitMix64 (Steele, Lea and Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014; the constants are Stafford's "Mix13" variant
that Java's `SplittableRandom` uses), so the uniforms of one key, in counter order, are
exactly the SplitMix64 stream seeded with that key; it passes BigCrush. Reading them by
counter is what makes them free of order: every vehicle of a batch draws its own numbers
inside the parallel step, in whatever order the threads reach them, and an episode's noise
is the same with any thread count, with nothing drawn in Python and no buffer of draws.

Normals come from Marsaglia and Tsang's ziggurat ("The ziggurat method for generating
random variables", J. Stat. Softw. 5(8), 2000; 256 layers), exact in distribution: one
64-bit word picks a layer (8 bits), a sign (1 bit) and a position (53 bits); in 98.8 % of
draws that position lies in the layer's rectangle under the density and is the number, else
the wedge or the tail beyond r = 3.654 is tested with further words. Those further words are
the counter's own sub-stream (`_normal_slow`), so a rejection never shifts
another draw's counter. `normal_ppf` (inversion) serves where one uniform must carry
several models (`sensors.sonar_noise`). Keys come from the environment's own generator at
each reset (`episode_keys`), so the same seed gives the same noise.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["episode_keys", "mix64", "normal", "normal_ppf", "uniform"]

GAMMA = np.uint64(0x9E3779B97F4A7C15)  # 2**64 / golden ratio, odd: SplitMix64's increment
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_ONE = np.uint64(1)
_TO_UNIT = 2.0**-53


@njit(cache=True, inline="always")
def mix64(z):
    """SplitMix64's output function of a uint64 z (a bijection on 64-bit words)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")
def _word(key, counter):
    """The 64 random bits of draw `counter` (int >= 0) of the stream `key` (uint64):
    SplitMix64's output number counter + 1 after seeding with key."""
    return mix64(key + (np.uint64(counter) + _ONE) * GAMMA)


@njit(cache=True, inline="always")
def _open_unit(z):
    """The top 53 bits of the word z as a number in the open interval (0, 1)."""
    return (float(z >> _S11) + 0.5) * _TO_UNIT


@njit(cache=True, inline="always")
def uniform(key, counter):
    """Uniform on the open interval (0, 1), number `counter` (int >= 0) of the stream `key`
    (uint64)."""
    return _open_unit(_word(key, counter))


# Acklam's rational approximation of the inverse normal CDF (relative error < 1.2e-9)
_A = (-3.969683028665376e01, 2.209460984245205e02, -2.759285104469687e02,
      1.383577518672690e02, -3.066479806614716e01, 2.506628277459239e00)  # fmt: skip
_B = (-5.447609879822406e01, 1.615858368580409e02, -1.556989798598866e02,
      6.680131188771972e01, -1.328068155288572e01)  # fmt: skip
_C = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e00,
      -2.549732539343734e00, 4.374664141464968e00, 2.938163982698783e00)  # fmt: skip
_D = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00, 3.754408661907416e00)
_P_LOW = 0.02425


@njit(cache=True)
def _tail(q):
    num = ((((_C[0] * q + _C[1]) * q + _C[2]) * q + _C[3]) * q + _C[4]) * q + _C[5]
    return num / ((((_D[0] * q + _D[1]) * q + _D[2]) * q + _D[3]) * q + 1.0)


@njit(cache=True)
def normal_ppf(v):
    """Inverse standard-normal CDF Phi^-1(v) for v in (0, 1) (Acklam's approximation)."""
    v = min(max(v, 1e-12), 1.0 - 1e-12)
    if v < _P_LOW:
        return _tail(math.sqrt(-2.0 * math.log(v)))
    if v > 1.0 - _P_LOW:
        return -_tail(math.sqrt(-2.0 * math.log(1.0 - v)))
    q = v - 0.5
    r = q * q
    num = (((((_A[0] * r + _A[1]) * r + _A[2]) * r + _A[3]) * r + _A[4]) * r + _A[5]) * q
    return num / (((((_B[0] * r + _B[1]) * r + _B[2]) * r + _B[3]) * r + _B[4]) * r + 1.0)


def _ziggurat_tables(layers: int = 256, r: float = 3.6541528853610088):
    """Layer edges x (layers + 1,) and densities f(x) = exp(-x^2 / 2) of a ziggurat of
    `layers` equal areas v over the standard normal density (Marsaglia and Tsang, 2000):
    x[0] = v / f(r) is the base layer's width (its rectangle plus the tail beyond r),
    x[1] = r, f(x[i + 1]) = f(x[i]) + v / x[i], x[layers] = 0."""
    f = lambda t: math.exp(-0.5 * t * t)  # noqa: E731
    tail = math.sqrt(math.pi / 2.0) * math.erfc(r / math.sqrt(2.0))  # integral of f beyond r
    v = r * f(r) + tail
    x = np.zeros(layers + 1)
    x[0], x[1] = v / f(r), r
    for i in range(1, layers - 1):
        x[i + 1] = math.sqrt(-2.0 * math.log(v / x[i] + f(x[i])))
    return x, np.exp(-0.5 * x * x)


_ZX, _ZF = _ziggurat_tables()
_ZR = float(_ZX[1])
_LAYER, _S8 = np.uint64(255), np.uint64(8)
GAMMA2 = np.uint64(0xD1B54A32D192ED03)  # another odd constant: the retries' sub-streams


@njit(cache=True)
def _normal_slow(key, counter, x, i, neg):
    """The ziggurat's rare paths (1.2 % of draws): x, drawn in layer i, failed its layer's
    rectangle test. Its further words are the draw's own sub-stream: word k >= 1 is
    mix64(w + k GAMMA2), w the draw's first word."""
    w = _word(key, counter)
    attempt = 1
    while True:
        if i == 0:  # the tail beyond r (Marsaglia 1964)
            while True:
                a = -math.log(_open_unit(mix64(w + np.uint64(attempt) * GAMMA2))) / _ZR
                b = -math.log(_open_unit(mix64(w + np.uint64(attempt + 1) * GAMMA2)))
                attempt += 2
                if 2.0 * b > a * a:
                    return -(_ZR + a) if neg else _ZR + a
        u = _open_unit(mix64(w + np.uint64(attempt) * GAMMA2))
        attempt += 1
        if _ZF[i + 1] + u * (_ZF[i] - _ZF[i + 1]) < math.exp(-0.5 * x * x):  # in the wedge
            return -x if neg else x
        z = mix64(w + np.uint64(attempt) * GAMMA2)  # rejected: a new layer, sign, position
        attempt += 1
        i = int(z & _LAYER)
        neg = ((z >> _S8) & _ONE) == _ONE
        x = float(z >> _S11) * _TO_UNIT * _ZX[i]
        if x < _ZX[i + 1]:
            return -x if neg else x


@njit(cache=True, inline="always")
def normal(key, counter):
    """Standard normal number `counter` of the stream `key` (the ziggurat)."""
    z = _word(key, counter)
    i = int(z & _LAYER)
    neg = ((z >> _S8) & _ONE) == _ONE
    x = float(z >> _S11) * _TO_UNIT * _ZX[i]
    if x < _ZX[i + 1]:
        return -x if neg else x
    return _normal_slow(key, counter, x, i, neg)


def episode_keys(rng: np.random.Generator, out: np.ndarray) -> None:
    """Fill `out` (uint64 array) with an episode's stream keys: one integer drawn from the
    environment's generator `rng`, spread over the keys by SplitMix64 (a key per stream, so
    streams never share counters). One draw whatever out's size: the environment's later
    draws do not depend on how many streams a model has."""
    seed = np.uint64(rng.integers(2**63))
    with np.errstate(over="ignore"):  # uint64 arithmetic wraps, as intended
        for j in range(out.size):
            out.flat[j] = mix64(seed + np.uint64(j + 1) * GAMMA)
