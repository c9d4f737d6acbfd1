"""Tests of fosp_utils.tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fosp_utils.tables import format_value, table


def test_format_value_hand_cases():
    assert format_value(3.14159, ".2f") == "3.14"
    assert format_value(0.0712, ".1%") == "7.1%"
    assert format_value(np.float64(2.5)) == "2.5"
    assert format_value(np.int64(42)) == "42"
    assert format_value(7, "3d") == "  7"
    assert format_value(True) == "yes"
    assert format_value(None) == "–"
    assert format_value(math.nan, ".3f", missing="none") == "none"
    assert format_value(math.inf, ".3f") == "∞"
    assert format_value(-math.inf) == "−∞"
    assert format_value("n = 4") == "n = 4"
    assert format_value(1234.5, lambda v: f"<{v}>") == "<1234.5>"


def test_rows_and_columns_give_the_same_table():
    rows = [{"chi": 0.2, "itae": 4317.2, "stable": True},
            {"chi": 1.0, "itae": math.nan, "stable": False}]
    cols = {"chi": [0.2, 1.0], "itae": [4317.2, math.nan], "stable": [True, False]}
    fmts = {"chi": ".1f", "itae": ".0f"}
    a, b = table(rows, fmts), table(cols, fmts)
    assert a.frame.equals(b.frame)
    assert a.frame.to_dict("list") == {"chi": ["0.2", "1.0"], "itae": ["4317", "–"],
                                       "stable": ["yes", "no"]}
    assert "nan" not in repr(a) and "nan" not in a.to_html()


def test_html_is_a_scrolling_table_with_escaped_cells_and_caption():
    t = table([{"name": "a<b", "v": 1.0}], index="name", caption="x & y")
    h = t._repr_html_()
    assert '<div class="fosp-table-wrap">' in h and "overflow-x:auto" in h
    assert "<caption>x &amp; y</caption>" in h
    assert "a&lt;b" in h and "a<b" not in h
    assert h.count("<tr") == 2                      # header row and one body row
    assert repr(t).splitlines()[0] == "x & y"


def test_index_labels_rows():
    t = table({"structure": ["SIMC", "AMIGO"], "kp": [0.3, 0.2194]}, {"kp": ".3f"},
              index="structure")
    assert list(t.frame.index) == ["SIMC", "AMIGO"]
    assert t.frame.loc["AMIGO", "kp"] == "0.219"
    assert "SIMC" in repr(t) and len(t) == 2


def test_deterministic_html():
    mk = lambda: table({"a": [1.5, 2.5]}).to_html()  # noqa: E731
    assert mk() == mk()


def test_bad_input():
    with pytest.raises(ValueError, match="length"):
        table({"a": [1, 2], "b": [1]})
    with pytest.raises(ValueError, match="row 1"):
        table([{"a": 1}, {"b": 2}])
    with pytest.raises(ValueError, match="formats"):
        table({"a": [1]}, {"z": ".1f"})
    with pytest.raises(ValueError, match="index"):
        table({"a": [1]}, index="z")
