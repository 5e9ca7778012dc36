"""The shared input checks: what passes, and that every failure names field and value."""

import math
from decimal import Decimal

import numpy as np
import pytest

from cobot_design._validate import (
    finite_array,
    nonnegative,
    positive,
    positive_int,
    real,
    real_array,
)


@pytest.mark.parametrize(
    "value", [0.5, 2, np.float32(0.5), np.int64(3), np.array(1.5), Decimal("0.5")]
)
def test_real_accepts_real_scalars(value):
    out = real("x", value)
    assert type(out) is float and out == float(value)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("1.5", r"^x must be a real number, got '1.5'$"),
        (1 + 2j, r"^x must be a real number, got \(1\+2j\)$"),
        (np.complex128(1), "^x must be a real number"),
        (None, "^x must be a real number, got None$"),
        ([1.0], r"^x must be a real number, got \[1.0\]$"),
        ([[1.0], [1.0, 2.0]], "^x must be a real number"),
        (object(), "^x must be a real number"),
        (math.nan, "^x must be finite, got nan$"),
        (-math.inf, "^x must be finite, got -inf$"),
    ],
)
def test_real_rejects(value, match):
    with pytest.raises(ValueError, match=match):
        real("x", value)


def test_positive_and_nonnegative():
    assert positive("T_s", 1e-3) == 1e-3
    assert nonnegative("b", 0) == 0.0
    with pytest.raises(ValueError, match=r"^T_s must be positive, got 0.0$"):
        positive("T_s", 0)
    with pytest.raises(ValueError, match=r"^b must be non-negative, got -1.0$"):
        nonnegative("b", -1)
    # a non-finite value says so and still says what the field must be
    for check, word in ((positive, "positive"), (nonnegative, "non-negative")):
        with pytest.raises(ValueError, match=rf"^v must be finite, got nan \(v must be {word}\)$"):
            check("v", math.nan)
        not_real = rf"^v must be a real number, got 'a' \(v must be {word}\)$"
        with pytest.raises(ValueError, match=not_real):
            check("v", "a")


def test_real_array_shapes():
    np.testing.assert_array_equal(real_array("q", [1, 2], (2,)), [1.0, 2.0])
    np.testing.assert_array_equal(real_array("q", [[1], [2]], (2,)), [1.0, 2.0])  # column
    assert real_array("X", np.zeros((5, 2)), (None, 2)).shape == (5, 2)
    assert real_array("t", 3.0).shape == ()
    with pytest.raises(ValueError, match=r"^q must have shape \(2,\), got shape \(3,\)$"):
        real_array("q", [1, 2, 3], (2,))
    with pytest.raises(ValueError, match=r"^X must have shape \(n, 2\), got shape \(4, 3\)$"):
        real_array("X", np.zeros((4, 3)), (None, 2))


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (["a", "b"], r"^q must be numeric \(real numbers\), got \['a', 'b'\]$"),
        (["1.0"], r"^q must be numeric \(real numbers\)"),
        ([1j], r"^q must be numeric \(real numbers\)"),
        (None, r"^q must be numeric \(real numbers\), got None$"),
        ([[1.0], [1.0, 2.0]], r"^q must be numeric, got"),
    ],
)
def test_real_array_rejects_non_numbers(value, match):
    with pytest.raises(ValueError, match=match):
        real_array("q", value)


def test_non_finite_messages_point_at_the_entry():
    with pytest.raises(ValueError, match=r"^q must be finite, got \[0.1, nan\] rad$"):
        real_array("q", [0.1, np.nan], unit="rad")
    with pytest.raises(ValueError, match=r"^q must be finite, got q\[1\] = \[nan, 0.0\] rad$"):
        real_array("q", [[0.1, 0.2], [np.nan, 0.0]], unit="rad")
    long = np.zeros(20)
    long[7] = np.inf
    with pytest.raises(ValueError, match=r"^t must be finite, got t\[7\] = inf s$"):
        finite_array("t", long, unit="s")
    with pytest.raises(ValueError, match=r"^w must be finite, got nan$"):
        finite_array("w", np.array(np.nan))
    arr = real_array("q", [np.nan], finite=False)
    assert np.isnan(arr).all()


def test_examples_in_docstrings():
    import doctest

    from cobot_design import _validate

    result = doctest.testmod(_validate)
    assert result.attempted > 0 and result.failed == 0


def test_non_finite_entry_of_a_grid_is_located():
    X = np.zeros((3, 4, 2))
    X[2, 1, 0] = np.nan
    with pytest.raises(ValueError, match=r"^X must be finite, got X\[2, 1, 0\] = nan m$"):
        finite_array("X", X, unit="m")


def test_unknown_keys_is_the_one_check_behind_unknown_key_errors():
    import ast
    from pathlib import Path

    from cobot_design._validate import unknown_keys

    assert unknown_keys({"b": 1, "a": 2}, ["a"]) == ["b"]
    assert unknown_keys(["z", "y", "x"], ["y"], order="given") == ["z", "x"]
    assert unknown_keys({}, []) == []
    with pytest.raises(ValueError, match="order must be"):
        unknown_keys([], [], order="random")
    # no module computes an unknown-key list by hand (sorted(set(a) - set(b)) and kin)
    pkg = Path(__file__).resolve().parents[1] / "cobot_design"
    for path in pkg.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "unknown" for t in node.targets
            ):
                call = node.value
                assert isinstance(call, ast.Call) and getattr(call.func, "id", "") == (
                    "unknown_keys"
                ), f"{path.name}:{node.lineno}: use _validate.unknown_keys"


@pytest.mark.parametrize("value", [10**309, -(10**5000)], ids=["1e309", "-1e5000"])
def test_positive_int_refuses_an_integer_too_large_for_a_float(value):
    # were an OverflowError (float(10**309)) and an unprintable repr
    with pytest.raises(ValueError, match=r"^n_runs must be a positive integer below 2\*\*1023"):
        positive_int("n_runs", value)
    assert positive_int("n_runs", 2**1023 - 1) == 2**1023 - 1
