"""The incremental protocol's figure: both panels drawn from tables, one line per L and protocol."""

import pandas as pd
import pytest

from grainshear.errors import ParameterError
from grainshear.plots import fig_incremental


def table(scale):
    rows = [{"sigma": s, "L": L, "mean": scale * s / L, "mean_err": 0.1 * scale * s / L, "flag_censored": s > 0.2}
            for L in (5, 7) for s in (0.1, 0.2, 0.3)]  # fmt: skip
    return pd.DataFrame(rows)


def test_panels_and_lines():
    fig = fig_incremental(table(0.01), table(1.0), table(2.0), sigma_step=0.01)
    a, b = fig.axes
    assert len(a.lines) >= 2 and len(b.get_legend().get_texts()) == 4  # 2 L x (incremental, single)
    assert a.get_yscale() == "log" and "0.01" in a.get_title()
    fig.canvas.draw()


def test_missing_columns_named():
    with pytest.raises(ParameterError, match="single: needs the columns mean_err"):
        fig_incremental(table(1.0), table(1.0), table(1.0).drop(columns="mean_err"))
