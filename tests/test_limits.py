"""tcg_bt.limits: numbers read are finite, in range and not bools; tokens quoted cut."""
import pytest

from tcg_bt.errors import InputError, ModelError
from tcg_bt.limits import MAX_INT_DIGITS, MAX_SECONDS, integer, number, token


@pytest.mark.parametrize("value,message", [
    (True, "expected float, got bool"), ("1", "expected float, got str"),
    (float("nan"), "must be finite, got nan"), (10**400, "number out of range"),
    (-2 * MAX_SECONDS, "must be at least -1e+12"), (2 * MAX_SECONDS, "must be at most 1e+12"),
])
def test_number_refuses_what_is_not_a_finite_number_in_range(value, message):
    with pytest.raises(InputError) as err:
        number(value, "x", path="f.yaml", line=3)
    assert message in err.value.reason
    assert (err.value.path, err.value.line, err.value.field) == ("f.yaml", 3, "x")


def test_integer_names_a_huge_value_by_its_digits_and_raises_the_error_asked_for():
    assert integer(7, "n") == 7
    with pytest.raises(ModelError, match=f"an integer of more than {MAX_INT_DIGITS} digits"):
        integer(10**40, "n", error=ModelError)
    with pytest.raises(InputError, match="expected int, got bool"):
        integer(False, "n")


def test_a_token_is_quoted_and_cut_to_forty_characters():
    assert token("abc") == "'abc'"
    assert token("x" * 50) == repr("x" * 40) + "... (50 characters)"
