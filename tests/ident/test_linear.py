"""``quadsim.ident.linear``: a fit without rows."""

from __future__ import annotations

import numpy as np
import pytest

from quadsim.ident.linear import fit_linear


def test_fit_without_rows_names_its_parameters():
    with pytest.raises(ValueError, match=r"no samples to fit cx, cy"):
        fit_linear(np.zeros((0, 2)), np.zeros(0), ("cx", "cy"))
