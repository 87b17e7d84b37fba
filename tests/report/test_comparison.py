"""The published numbers beside ours: one row per number of paper-values.toml, verdicts, and rows that say
why a number could not be measured."""

import fnmatch
import math
from pathlib import Path

import pytest

from grainshear.report.comparison import (
    AGREES,
    DESIGN,
    DISAGREES,
    NO_ERRORS,
    NOT_A_MEASUREMENT,
    NOT_MEASURED,
    UNINFORMATIVE,
    _verdict,
    comparison_rows,
    comparison_table,
    format_value,
)
from grainshear.study import paper_values


def leaves(paper):
    """(section, key) of every published number, inline tables expanded."""
    out = []
    for sec, body in paper.items():
        for k, v in body.items():
            if isinstance(v, dict) and "value" not in v:
                out += [(sec, f"{k}.{sub}") for sub in v]
            else:
                out.append((sec, k))
    return out


def test_every_published_number_has_a_row(analyses):
    paper = paper_values()
    rows = comparison_rows(paper, analyses)
    keys = {(r.section, r.key) for r in rows}
    assert keys == set(leaves(paper))
    assert len(leaves(paper)) > 25


def test_the_published_values_ship_with_the_package():
    """paper_values() reads the package's data file (installed with it, as pyproject's package-data says)."""
    import tomllib
    from importlib.resources import files

    shipped = files("grainshear") / "data" / "paper-values.toml"
    assert shipped.is_file()
    assert paper_values() == tomllib.loads(shipped.read_text(encoding="utf-8"))
    with open(Path(__file__).resolve().parents[2] / "pyproject.toml", "rb") as fh:
        package_data = tomllib.load(fh)["tool"]["setuptools"]["package-data"]["grainshear"]
    assert any(fnmatch.fnmatch("data/paper-values.toml", pattern) for pattern in package_data)


def test_the_published_values_are_well_formed():
    """Each judged number has a finite value and a positive error; each geometry has its three exponents
    and the range of L it studied."""
    paper = paper_values()
    for section in ("simple_shear_2d", "simple_shear_3d", "riverbed_2d"):
        body = paper[section]
        for key in ("sigma_c", "nu", "beta_over_nu"):
            assert set(body[key]) == {"value", "err"}, (section, key)
            assert math.isfinite(body[key]["value"]) and body[key]["err"] > 0, (section, key)
        lo, hi = body["L"]
        assert 1 <= lo < hi, section
    for sec, key in leaves(paper):
        v = paper[sec]
        for part in key.split("."):
            v = v[part]
        if isinstance(v, dict):
            assert all(math.isfinite(x) for x in v.values()), (sec, key)


def _shared_reference():
    """../shared/reference/paper-values.toml beside some folder above this checkout, or None."""
    for parent in Path(__file__).resolve().parents:
        candidate = parent / "shared" / "reference" / "paper-values.toml"
        if candidate.is_file():
            return candidate
    return None


def test_the_shipped_paper_values_are_the_reference_file():
    """An extra check where the project's shared folder is at hand: the shipped copy is the reference."""
    import tomllib

    ref = _shared_reference()
    if ref is None:
        pytest.skip("no shared/reference/paper-values.toml above this checkout (the shipped copy is checked)")
    assert paper_values() == tomllib.loads(ref.read_text(encoding="utf-8"))


def test_fitted_values_and_verdicts(analyses):
    t = comparison_table(paper_values(), analyses)
    row = t[(t.section == "simple_shear_2d") & (t.key == "sigma_c")].iloc[0]
    f = analyses["shear2d"].fit
    assert row.ours == pytest.approx(f.sigma_c) and row.ours_err == pytest.approx(f.sigma_c_err)
    assert row.paper == 0.11 and row.paper_err == 0.01
    # the one rule: our 95 % interval's side facing the paper as a standard deviation, with the paper's error
    lo, hi = f.ci95["sigma_c"]
    open_low, open_high = f.open_intervals.get("sigma_c", (False, False))
    if open_low if 0.11 < f.sigma_c else open_high:  # the side facing the paper's value reaches the box
        assert row.verdict == NOT_A_MEASUREMENT and math.isnan(row.n_sigma)
    else:
        side = (f.sigma_c - lo) if 0.11 < f.sigma_c else (hi - f.sigma_c)
        expect = abs(f.sigma_c - 0.11) / math.hypot(0.01, side / 1.959964)
        assert row.n_sigma == pytest.approx(expect)
        assert row.verdict == (AGREES if expect <= 1.959964 else DISAGREES)
    for key in ("nu", "beta_over_nu"):
        r = t[(t.section == "simple_shear_2d") & (t.key == key)].iloc[0]
        assert r.verdict in (AGREES, DISAGREES, NOT_A_MEASUREMENT)
    # the study's design rows are not judged
    assert t[(t.key == "L")]["verdict"].eq(DESIGN).all()
    assert (
        t[(t.key == "runs_per_point")]["ours"].tolist()
        == [24, 24, 24][: int((t.key == "runs_per_point").sum())]
    )


def test_microstructure_rows(analyses):
    t = comparison_table(paper_values(), analyses)
    a = t[(t.section == "simple_shear_3d") & (t.key == "fabric_slope_a")].iloc[0]
    assert a.ours == pytest.approx(0.4, abs=0.02)  # the synthetic table has R_xy/R_yy = -0.4 Sigma
    s = t[(t.section == "simple_shear_3d") & (t.key == "stress_ratio_slope")].iloc[0]
    assert s.ours == pytest.approx(-1.0, abs=0.01) and s.verdict in (AGREES, DISAGREES)
    j = t[(t.section == "simple_shear_3d") & (t.key == "phi_J")].iloc[0]
    assert j.ours == pytest.approx(0.643, abs=0.01)


def test_missing_geometry_and_failed_fit_say_why(analyses):
    only2d = {"shear2d": analyses["shear2d"]}
    t = comparison_table(paper_values(), only2d)
    r = t[(t.section == "riverbed_2d") & (t.key == "nu")].iloc[0]
    assert r.verdict == NOT_MEASURED and "not run" in r.note
    import dataclasses

    broken = dataclasses.replace(analyses["shear2d"], fit=None, fit_error="too few points (3 < 14)")
    t = comparison_table(paper_values(), {"shear2d": broken})
    r = t[(t.section == "simple_shear_2d") & (t.key == "nu")].iloc[0]
    assert r.verdict == NOT_MEASURED and "too few points" in r.note and r.ours is None


def test_unknown_published_number_gets_a_row(analyses):
    paper = {"simple_shear_2d": {"new_thing": 3.0}, "other": {"x": 1}}
    t = comparison_table(paper, analyses)
    assert len(t) == 2 and set(t.verdict) == {NOT_MEASURED}
    assert t.note.str.contains("no counterpart").all()


@pytest.mark.parametrize(
    ("args", "verdict"),
    [
        ((1.0, 0.1, 1.05, 0.1), AGREES),
        ((1.0, 0.1, 1.25, 0.1), AGREES),  # 1.8 combined standard deviations: within two
        ((1.0, 0.1, 1.3, 0.1), DISAGREES),  # 2.1
        ((1.0, 0.1, 2.0, 0.1), DISAGREES),
        ((1.0, 0.1, 0.5, 0.9), UNINFORMATIVE),  # within the errors only because ours is larger than its value
        ((1.0, None, 1.0, None), NO_ERRORS),
        ((1.0, 0.1, None, None), NOT_MEASURED),
        ((1.0, 0.1, float("nan"), 0.1), NOT_MEASURED),
    ],
)
def test_verdict(args, verdict):
    assert _verdict(*args)[1] == verdict


def test_format_value():
    assert format_value(0.10912, 0.0051) == "0.1091 ± 0.0051"
    assert format_value(1.7, 0.5) == "1.70 ± 0.50"
    assert format_value(12.3, 4.0) == "12.3 ± 4.0"
    assert format_value([3, 16]) == "3–16"
    assert format_value(None) == "—"
    assert format_value(0.643) == "0.643"
