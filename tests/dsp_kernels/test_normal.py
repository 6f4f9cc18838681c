"""The bench's noise generator: xoshiro256++ against the reference C code's output, the ziggurat against
numpy's, and the statistics and block-size invariance of the streams the signal path draws."""

import math

import numpy as np
import pytest
from scipy import stats

from dsp_kernels import compiled, noise
from dsp_kernels.normal import FI, KI, WI, ZIGGURAT_R, NormalStream, seeded_state

# The reference implementation (Blackman and Vigna, prng.di.unimi.it/xoshiro256plusplus.c, compiled with
# gcc -O2) from the state {1, 2, 3, 4}: its first ten outputs; then from the state below, five more.
REFERENCE_1234 = [41943041, 58720359, 3588806011781223, 3591011842654386, 9228616714210784205,
                  9973669472204895162, 14011001112246962877, 12406186145184390807, 15849039046786891736,
                  10450023813501588000]
REFERENCE_STATE = [0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB, 0x2545F4914F6CDD1D]
REFERENCE_NEXT = [14095938518193552076, 14455546743859176543, 1600047089004161673, 5840168047650329660,
                  2589329741199761358]


def ziggurat_reference(words) -> tuple[list[float], dict[str, int]]:
    """numpy's ``random_standard_normal`` (numpy/random/src/distributions/distributions.c) transcribed in
    plain Python on the tables of :mod:`dsp_kernels.normal`, fed from an iterator of 64-bit words; also
    counts the draws that took the wedge and the tail paths."""
    words = iter(words)
    unit = lambda w: (w >> 11) * (1.0 / 9007199254740992.0)  # noqa: E731
    ki, wi, fi = [int(k) for k in KI], WI.tolist(), FI.tolist()
    out, paths = [], {"wedge": 0, "tail": 0}
    try:
        while True:
            r = next(words)
            idx = r & 0xFF
            r >>= 8
            rabs = (r >> 1) & 0x000FFFFFFFFFFFFF
            x = rabs * wi[idx]
            if r & 1:
                x = -x
            if rabs < ki[idx]:
                out.append(x)
            elif idx == 0:
                while True:
                    xx = -(1 / ZIGGURAT_R) * math.log1p(-unit(next(words)))
                    yy = -math.log1p(-unit(next(words)))
                    if yy + yy > xx * xx:
                        out.append(-(ZIGGURAT_R + xx) if (rabs >> 8) & 1 else ZIGGURAT_R + xx)
                        paths["tail"] += 1
                        break
            elif (fi[idx - 1] - fi[idx]) * unit(next(words)) + fi[idx] < math.exp(-0.5 * x * x):
                out.append(x)
                paths["wedge"] += 1
    except StopIteration:
        return out, paths


def test_xoshiro256pp_reproduces_the_reference_implementation():
    s = NormalStream(0)
    s.state[:] = np.array([1, 2, 3, 4], dtype=np.uint64)
    assert s.words(10).tolist() == REFERENCE_1234
    s.state[:] = np.array(REFERENCE_STATE, dtype=np.uint64)
    assert s.words(5).tolist() == REFERENCE_NEXT


def test_tables_give_numpys_normal_deviates_from_numpys_words():
    """Fed numpy's PCG64 words, the ziggurat on these tables returns numpy's ``standard_normal``: the same
    accept/reject decisions (a different one would put a value elsewhere, or shift every later one) and
    values within 5e-14 relative (numpy's tables differ from the correctly rounded ones here by up to
    1.7e-14)."""
    words = np.random.PCG64(5).random_raw(60_000).tolist()
    got, paths = ziggurat_reference(words)
    ref = np.random.Generator(np.random.PCG64(5)).standard_normal(len(got))
    np.testing.assert_allclose(got, ref, rtol=5e-14, atol=0)
    assert paths["wedge"] > 100 and paths["tail"] > 0


def test_compiled_stream_is_the_algorithm_on_xoshiro_words():
    """The compiled draws equal the transcription fed with the same stream's words, to the bit."""
    words = NormalStream([7301, 8]).words(300_000).tolist()
    ref, paths = ziggurat_reference(words)
    got = NormalStream([7301, 8]).standard_normal(len(ref))
    np.testing.assert_array_equal(got, ref)
    assert paths["wedge"] > 1000 and paths["tail"] > 10  # every path of the kernel is compared
    assert compiled.first_call_s["fill_normal"] >= 0


@pytest.mark.parametrize("seed", [0, 12345, [3, 1, 4]])
def test_draws_are_standard_normal(seed):
    """Moments, Kolmogorov-Smirnov against N(0, 1), the tail beyond r and lag-1 correlation of 1e6 draws.
    Tolerances: 5 standard errors (mean, variance, tail count, correlation); KS p > 1e-4."""
    n = 1_000_000
    z = NormalStream(seed).standard_normal(n)
    assert abs(z.mean()) < 5 / math.sqrt(n)
    assert abs(z.var() - 1) < 5 * math.sqrt(2 / n)
    assert stats.kstest(z, "norm").pvalue > 1e-4
    p_tail = math.erfc(ZIGGURAT_R / math.sqrt(2))
    assert abs(np.count_nonzero(np.abs(z) > ZIGGURAT_R) - n * p_tail) < 5 * math.sqrt(n * p_tail)
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 5 / math.sqrt(n)


def test_seeds_give_distinct_states_as_numpys_seed_sequence():
    a, b = seeded_state(1), seeded_state([1, 2])
    assert a.dtype == np.uint64 and a.shape == (4,) and not np.array_equal(a, b)
    np.testing.assert_array_equal(a, np.random.SeedSequence(1).generate_state(4, np.uint64))
    assert abs(np.corrcoef(NormalStream(1).standard_normal(10_000), NormalStream(2).standard_normal(10_000))[0, 1]) \
        < 5 / 100


def test_draws_do_not_depend_on_how_they_are_asked_for():
    whole = NormalStream(9).standard_normal(24_000 * 3)
    for block in (240, 1000, 24_000):
        s = NormalStream(9)
        np.testing.assert_array_equal(np.concatenate([s.standard_normal(block) for _ in range(72_000 // block)]),
                                      whole)
    with pytest.raises(ValueError, match="C-contiguous float64"):
        NormalStream(0).fill(np.empty((4, 3)).T)


@pytest.mark.parametrize("n_ch, seed", [(2, [7301, 4]), (6, 99)])
def test_add_white_noise_adds_the_streams_draws_sample_major(n_ch, seed):
    x = np.random.default_rng(5).standard_normal((n_ch, 10_000))
    rms = 0.37
    ref = x + rms * NormalStream(seed).standard_normal((x.shape[1], n_ch)).T
    out = np.empty_like(x)
    noise.add_white_noise(NormalStream(seed), rms, x, out)
    np.testing.assert_array_equal(out, ref)
    # in place, and on a strided view
    y = np.asfortranarray(x)
    noise.add_white_noise(NormalStream(seed), rms, y, y)
    np.testing.assert_array_equal(y, ref)
    assert compiled.first_call_s["add_white_noise"] >= 0


def test_add_white_noise_block_size_invariance_is_exact():
    x = np.zeros((6, 24_000))
    whole = np.empty_like(x)
    noise.add_white_noise(NormalStream(3), 1.0, x, whole)
    for block in (240, 1000, 24_000):
        s = NormalStream(3)
        split = np.empty_like(x)
        for k in range(0, x.shape[1], block):
            noise.add_white_noise(s, 1.0, x[:, k:k + block], split[:, k:k + block])
        np.testing.assert_array_equal(split, whole)
