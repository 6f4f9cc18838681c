"""The bench's white-noise generator: xoshiro256++ bits and the ziggurat's standard normal draws, compiled.

Every noise source of the signal path (sensors, accelerometers, random forces) draws from a
:class:`NormalStream`. It replaces ``numpy.random.Generator.standard_normal`` on the signal path because
numba calls numpy's bit generator through a function pointer per draw and cannot inline it: 10-14 ns
per draw on the bench's 2-core host, the largest single cost of the meter stage (8 noise channels at
24 kHz). Inlined here, with the state in registers, a draw costs a few ns (``benchmarks/campaign.py``
prints it beside numpy's).

* **Bits:** xoshiro256++ (Blackman and Vigna, "Scrambled linear pseudorandom number generators", ACM TOMS
  47(4), 2021; the reference ``xoshiro256plusplus.c``): 256 bits of state, period 2^256 - 1, no
  systematic failures in BigCrush or PractRand. Its state comes from ``numpy.random.SeedSequence`` of
  the source's seed, as numpy seeds its own bit generators, so distinct seeds give independent streams.
* **Normal deviates:** the ziggurat of Marsaglia and Tsang ("The ziggurat method for generating random
  variables", J. Stat. Softw. 5(8), 2000) with 256 layers, in numpy's variant (``random_standard_normal``
  of numpy's ``distributions.c``): one 64-bit word per draw, 8 bits for the layer, 1 for the sign, 52
  for the abscissa; the wedges by rejection, the tail by Marsaglia's exponential method. Given the same
  64-bit words it makes numpy's accept/reject decisions and returns its values to ~2e-14 relative
  (tested against numpy's own stream): the tables are computed here from r, in decimal arithmetic, not
  copied, and numpy's differ from them in the last digits.

A stream does not depend on how the draws are asked for: ``n`` draws then ``m`` are the ``n + m`` draws
of one call (the state advances per word), which keeps every block size's result the same.
"""

from __future__ import annotations

import decimal
import math

import numba
import numpy as np

from dsp_kernels.compiled import call

#: Right edge of the ziggurat's base layer, r, for 256 layers (Marsaglia and Tsang 2000; numpy's
#: ``ziggurat_nor_r``). Each layer's area v = r f(r) + int_r^inf f follows from it.
ZIGGURAT_R = 3.6541528853610088

_MANTISSA = float(2**52)
_U64 = np.uint64


#: pi to 60 digits (for the tables' decimal arithmetic).
_PI = "3.14159265358979323846264338327950288419716939937510582097494"


def _gauss_tail(r: decimal.Decimal) -> decimal.Decimal:
    """int_r^inf exp(-x^2/2) dx = sqrt(pi/2) - sum_n (-1)^n r^(2n+1) / (2^n n! (2n+1)), in the context's
    precision (the alternating series loses ~log10(e^(r^2/2)) ~ 3 digits here)."""
    total, term, n = decimal.Decimal(0), r, 0  # term = (-1)^n r^(2n+1) / (2^n n!)
    while abs(term) > decimal.Decimal(10) ** (-decimal.getcontext().prec):
        total += term / (2 * n + 1)
        n += 1
        term *= -r * r / (2 * n)
    return (decimal.Decimal(_PI) / 2).sqrt() - total


def ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 256-layer ziggurat tables in numpy's layout: ``ki`` (uint64), ``wi``, ``fi`` (float64).

    Layer i >= 1 spans [0, x_i] between the heights f(x_i) and f(x_{i-1}) of f(x) = exp(-x^2/2), with
    x_255 = r and x_0 = 0; layer 0 is the base strip of width v / f(r) (the rectangle [0, r] and the tail).
    ``wi[i]`` = x_i / 2^52 scales a 52-bit abscissa, ``ki[i]`` = 2^52 x_{i-1} / x_i bounds the part of
    layer i wholly under the curve (``ki[0]``: the base's rectangle, r f(r) / v), ``fi[i]`` = f(x_i).

    The recurrence x_{i-1} = sqrt(-2 ln(v / x_i + f(x_i))) runs in 60-digit decimal arithmetic and each
    entry is rounded once: in double precision its rounding grows over the 254 steps to ~1e-13.
    """
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        D = decimal.Decimal
        r = D(ZIGGURAT_R)  # the double nearest r, as numpy takes it
        f = lambda x: (-(x * x) / 2).exp()  # noqa: E731
        v = r * f(r) + _gauss_tail(r)
        m = D(2) ** 52
        x = [D(0)] * 256
        x[255] = r
        for i in range(255, 1, -1):
            x[i - 1] = (-2 * (v / x[i] + f(x[i])).ln()).sqrt()
        q = v / f(r)
        ki = np.zeros(256, dtype=np.uint64)
        ki[0] = int(r / q * m)
        for i in range(2, 256):
            ki[i] = int(x[i - 1] / x[i] * m)
        wi = np.array([float(q / m)] + [float(x[i] / m) for i in range(1, 256)])
        fi = np.array([1.0] + [float(f(x[i])) for i in range(1, 256)])
    return ki, wi, fi


KI, WI, FI = ziggurat_tables()


@numba.njit(inline="always")
def _rotl(x, k):  # pragma: no cover
    return (x << _U64(k)) | (x >> _U64(64 - k))


@numba.njit(inline="always")
def next_word(s0, s1, s2, s3):  # pragma: no cover
    """One xoshiro256++ output and the next state (uint64s; the state in registers, not memory)."""
    result = _rotl(s0 + s3, 23) + s0
    t = s1 << _U64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    return result, s0, s1, s2, s3


@numba.njit(inline="always")
def _unit(word):  # pragma: no cover
    """[0, 1) from a word's top 53 bits (numpy's ``next_double``)."""
    return float(word >> _U64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(inline="always")
def normal_from(s0, s1, s2, s3, ki, wi, fi):  # pragma: no cover
    """One standard normal deviate (numpy's ziggurat) and the next state."""
    while True:
        word, s0, s1, s2, s3 = next_word(s0, s1, s2, s3)
        idx = word & _U64(0xFF)
        word >>= _U64(8)
        rabs = (word >> _U64(1)) & _U64(0x000FFFFFFFFFFFFF)
        x = float(rabs) * wi[idx]
        if word & _U64(1):
            x = -x
        if rabs < ki[idx]:
            return x, s0, s1, s2, s3  # 99.3 % of the draws
        if idx == 0:  # the tail beyond r
            while True:
                w1, s0, s1, s2, s3 = next_word(s0, s1, s2, s3)
                w2, s0, s1, s2, s3 = next_word(s0, s1, s2, s3)
                xx = -(1.0 / ZIGGURAT_R) * math.log1p(-_unit(w1))
                yy = -math.log1p(-_unit(w2))
                if yy + yy > xx * xx:
                    if (rabs >> _U64(8)) & _U64(1):
                        return -(ZIGGURAT_R + xx), s0, s1, s2, s3
                    return ZIGGURAT_R + xx, s0, s1, s2, s3
        else:  # a wedge
            w1, s0, s1, s2, s3 = next_word(s0, s1, s2, s3)
            if (fi[idx - 1] - fi[idx]) * _unit(w1) + fi[idx] < math.exp(-0.5 * x * x):
                return x, s0, s1, s2, s3


@numba.njit(cache=True, nogil=True)
def _fill_normal(state, ki, wi, fi, out):  # pragma: no cover
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for k in range(out.size):
        out[k], s0, s1, s2, s3 = normal_from(s0, s1, s2, s3, ki, wi, fi)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3


@numba.njit(cache=True, nogil=True)
def _fill_words(state, out):  # pragma: no cover
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for k in range(out.size):
        out[k], s0, s1, s2, s3 = next_word(s0, s1, s2, s3)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3


def seeded_state(seed) -> np.ndarray:
    """The 256-bit xoshiro state (4 uint64) of ``seed`` (an int or a sequence of ints, as
    ``numpy.random.default_rng`` takes), from ``numpy.random.SeedSequence``; never all zero."""
    state = np.random.SeedSequence(seed).generate_state(4, np.uint64)
    if not state.any():  # the one state xoshiro cannot leave (probability 2^-256)
        state[0] = 1
    return state


class NormalStream:
    """A stream of standard normal deviates (xoshiro256++ and the ziggurat), seeded like numpy's generators.

    Parameters
    ----------
    seed : int or sequence of int
        As ``numpy.random.default_rng`` takes it (through ``numpy.random.SeedSequence``).

    Compiled kernels that draw as they go take :attr:`state` and advance it in place (see
    :func:`normal_from`); the stream is the same however its draws are split. Not thread-safe: each noise
    source owns its stream.
    """

    def __init__(self, seed):
        self.state = seeded_state(seed)

    def fill(self, out: np.ndarray) -> None:
        """Fill the C-contiguous float64 ``out`` with the next ``out.size`` deviates, in C order."""
        if not (out.flags.c_contiguous and out.dtype == np.float64):
            raise ValueError("out must be a C-contiguous float64 array")
        call(_fill_normal, "fill_normal", self.state, KI, WI, FI, out.reshape(-1))

    def standard_normal(self, shape) -> np.ndarray:
        """The next deviates as a new array of ``shape`` (C order)."""
        out = np.empty(shape)
        self.fill(out)
        return out

    def words(self, n: int) -> np.ndarray:
        """The next ``n`` raw 64-bit outputs (uint64), for tests against the reference generator."""
        out = np.empty(n, dtype=np.uint64)
        call(_fill_words, "fill_words", self.state, out)
        return out
