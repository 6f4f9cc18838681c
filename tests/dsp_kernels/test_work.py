"""Work arrays: C-contiguous fronts of one buffer per name, grown to the largest shape asked for."""

import numpy as np

from dsp_kernels.work import WorkArrays


def test_a_name_reuses_its_buffer_and_grows_only_when_needed():
    work = WorkArrays()
    a = work.get("w", 3, 100)
    assert a.shape == (3, 100) and a.flags.c_contiguous and a.dtype == np.float64
    b = work.get("w", 3, 60)  # a smaller block: the same memory
    assert b.flags.c_contiguous and np.shares_memory(a, b)
    c = work.get("w", 4, 100)  # larger: a new buffer
    assert c.shape == (4, 100) and not np.shares_memory(a, c)
    assert not np.shares_memory(c, work.get("other", 4, 100))
    assert work.get("w", 0, 100).shape == (0, 100)
