"""Stage arithmetic of the Runge-Kutta pairs: the scaled error sums.

The DOP853 error norm combines a 5th- and a 3rd-order error vector; both are
summed in one pass over their nonzero stages
(:func:`gearbif.kernels.stages.scaled_error_sumsq_pair`; DP5 passes its one
vector twice). The sums must be those of the definition, one pass per vector
with the full weight rows, bit for bit: the step-size control (and so every
trajectory) depends on them.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearbif.kernels import dop853, dp5
from gearbif.kernels.stages import scaled_error_sumsq_pair


def _definition(y, ynew, K, V, Vnew, KV, with_var_error, E, rtol, atol):
    """(sum of squares, count) of the scaled error vector sum_s E[s] K[s], every stage, in order."""
    acc, count = 0.0, atol.size
    for i in range(atol.size):
        e = 0.0
        for s, w in enumerate(E):
            e += float(w) * float(K[s, i])
        acc += (e / (atol[i] + rtol * max(abs(y[i]), abs(ynew[i])))) ** 2
    if with_var_error:
        for i in range(V.shape[0]):
            for q in range(V.shape[1]):
                e = 0.0
                for s, w in enumerate(E):
                    e += float(w) * float(KV[s, i, q])
                acc += (e / (rtol * (1.0 + max(abs(V[i, q]), abs(Vnew[i, q]))))) ** 2
        count += V.size
    return acc, count


def _stages(rng, n, m, stages=16):
    scale = 10.0 ** rng.integers(-9, 3, size=(stages, 1))
    K = rng.standard_normal((stages, n)) * scale
    KV = rng.standard_normal((stages, n, m)) * scale[:, :, None]
    return K, np.ascontiguousarray(KV)


@pytest.mark.parametrize("with_var_error", [False, True])
@pytest.mark.parametrize("n_ctl", [36, 30])
def test_paired_sums_equal_two_passes_with_full_weights(with_var_error, n_ctl):
    """Also with fewer entries under control than the state has (a tangent vector in it)."""
    rng = np.random.default_rng(11)
    n, m = 36, 3
    for _ in range(20):
        K, KV = _stages(rng, n, m)
        y, ynew = rng.standard_normal(n) * 1e-5, rng.standard_normal(n) * 1e-5
        V, Vnew = rng.standard_normal((n, m)), rng.standard_normal((n, m))
        atol = np.full(n_ctl, 1e-11) * rng.uniform(0.5, 2.0, n_ctl)
        rtol = 1e-8
        s5, c5 = _definition(y, ynew, K, V, Vnew, KV, with_var_error, dop853._E5, rtol, atol)
        s3, c3 = _definition(y, ynew, K, V, Vnew, KV, with_var_error, dop853._E3, rtol, atol)
        p5, p3, count = scaled_error_sumsq_pair(y, ynew, K, V, Vnew, KV, with_var_error,
                                                dop853._ERR_STAGES, dop853._E5_NZ,
                                                dop853._E3_NZ, rtol, atol)
        assert (p5, p3, count) == (s5, s3, c5) and c3 == c5
        assert count == n_ctl + (n * m if with_var_error else 0)
        e, e2, count = scaled_error_sumsq_pair(y, ynew, K, V, Vnew, KV, with_var_error,
                                               dp5._ERR_STAGES, dp5._E_NZ, dp5._NO_SECOND,
                                               rtol, atol)
        assert (e, count) == _definition(y, ynew, K, V, Vnew, KV, with_var_error, dp5._E, rtol,
                                         atol) and e2 == 0.0


def test_the_skipped_stages_have_zero_weight_in_both_vectors():
    kept = np.zeros(dp5._E.size, dtype=bool)
    kept[dp5._ERR_STAGES] = True
    assert np.all(dp5._E[~kept] == 0.0) and np.all(dp5._E[kept] != 0.0)
    kept = np.zeros(dop853._E5.size, dtype=bool)
    kept[dop853._ERR_STAGES] = True
    assert np.all(dop853._E5[~kept] == 0.0) and np.all(dop853._E3[~kept] == 0.0)
    assert np.all((dop853._E5[kept] != 0.0) | (dop853._E3[kept] != 0.0))
    np.testing.assert_array_equal(dop853._E5_NZ, dop853._E5[kept])
    np.testing.assert_array_equal(dop853._E3_NZ, dop853._E3[kept])
