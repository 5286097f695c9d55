import numpy as np
import pytest

from baltazar_drake.affordances.variables import (
    Dataset, Role, Variable, default_roots, load_table, order_states)
from baltazar_drake.errors import BaltazarError


def write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_real_table_loads_as_it_is(real_trials):
    assert real_trials.n_rows == 254
    assert real_trials.names == ["Action", "Color", "Shape", "Size", "ObjVel", "ObjHandVel",
                                 "HandVel", "Contact"]           # the Exp index is dropped
    assert real_trials.variable("Action").role is Role.ACTION
    assert real_trials.variable("Shape").role is Role.FEATURE
    assert real_trials.variable("Contact").role is Role.EFFECT
    assert real_trials.variable("Size").states == ("small", "medium", "big")
    counts = np.bincount(real_trials.codes[:, 0])
    assert dict(zip(real_trials.variable("Action").states, counts)) == \
        {"grasp": 105, "tap": 107, "touch": 42}


def test_a_table_has_the_catalogues_roots_unless_told(real_trials_path):
    """As `baltazar learn` without --roots: Action and the object features are roots."""
    default = load_table(real_trials_path)
    assert [v.name for v in default.variables if v.role.interventional] == \
        ["Action", "Color", "Shape", "Size"]
    assert not any(v.role.interventional for v in load_table(real_trials_path, roots=()).variables)


def test_states_ordered_by_magnitude_else_alphabetically():
    assert order_states(["long", "short", "none"]) == ("none", "short", "long")
    assert order_states(["fast", "slow", "medium"]) == ("slow", "medium", "fast")
    assert order_states(["tap", "grasp", "touch"]) == ("grasp", "tap", "touch")


def test_tsv_csv_parquet_give_the_same_dataset(tmp_path):
    text = "A,E\ngrasp,long\ntap,short\ngrasp,short\n"
    a = load_table(write(tmp_path, text), roots=["A"])
    b = load_table(write(tmp_path, text.replace(",", "\t"), "t.tsv"), roots=["A"])
    assert a.names == b.names and np.array_equal(a.codes, b.codes)
    a.to_frame().to_parquet(tmp_path / "t.parquet")
    c = load_table(tmp_path / "t.parquet", roots=["A"])
    assert np.array_equal(a.codes, c.codes)


@pytest.mark.parametrize("text, roots, message", [
    ("A,E\ngrasp,long\ntap,short\n", ["Missing"], "missing column 'Missing'"),
    ("A,E\n", [], "no rows"),
    ("A,E\ngrasp,long\ntap,\ntap,short\n", [], "column 'E', row 2"),
    ("A,E\ngrasp,long\ntap,long\n", [], "column 'E' has a single state 'long'"),
])
def test_bad_tables_give_clear_errors(tmp_path, text, roots, message):
    with pytest.raises(BaltazarError, match=message):
        load_table(write(tmp_path, text), roots=roots)


def test_unknown_state_against_fixed_variables_names_row(tmp_path):
    variables = [Variable("A", ("grasp", "tap"), Role.ACTION), Variable("E", ("short", "long"))]
    path = write(tmp_path, "A,E\ngrasp,long\ntouch,short\n")
    with pytest.raises(BaltazarError, match=r"column 'A', row 2: unknown state 'touch'"):
        load_table(path, variables=variables)


def test_missing_file_and_one_state_variable():
    with pytest.raises(BaltazarError, match="no such file"):
        load_table("/nonexistent/table.csv")
    with pytest.raises(BaltazarError, match="at least two states"):
        Variable("X", ("only",))


def test_dataset_shape_mismatch_and_default_roots():
    with pytest.raises(BaltazarError, match="do not match"):
        Dataset((Variable("A", ("a", "b")),), np.zeros((3, 2), dtype=int))
    assert default_roots(["Action", "Color", "ObjVel", "Contact", "H"]) == ["Action", "Color", "H"]


def test_hidden_cells_are_saved_empty_and_load_unobserved(tmp_path):
    data = Dataset((Variable("A", ("x", "y")), Variable("B", ("u", "v", "w"))),
                   np.array([[0, 2], [1, 0], [1, 1]]))
    hidden = data.hide(["B"], [0, 2])
    np.testing.assert_array_equal(hidden.codes, [[0, -1], [1, 0], [1, -1]])
    np.testing.assert_array_equal(data.codes[:, 1], [2, 0, 1])         # a copy
    assert hidden.to_frame()["B"].tolist() == ["", "u", ""]
    assert hidden.states_of(0) == {"A": "x"}
    hidden.save(tmp_path / "t.csv")
    again = load_table(tmp_path / "t.csv", variables=data.variables, allow_missing=True)
    np.testing.assert_array_equal(again.codes, hidden.codes)
    assert (data.hide(["A", "B"], slice(1, 2)).codes[1] == -1).all()
    with pytest.raises(BaltazarError, match="no variable 'C'"):
        data.hide(["C"])


def test_declared_states_make_a_constant_column_a_variable(tmp_path):
    path = write(tmp_path, "Action,Size,E\ngrasp,small,long\ngrasp,big,short\n")
    data = load_table(path, roots=["Action", "Size"],
                      states={"Action": ("grasp", "tap", "touch"), "E": ("short", "long")})
    assert data.variable("Action").states == ("grasp", "tap", "touch")
    assert data.variable("Action").role is Role.ACTION
    assert data.variable("Size").states == ("small", "big")       # not declared: as seen
    assert data.codes[:, 0].tolist() == [0, 0]
    with pytest.raises(BaltazarError, match=r"column 'Action', row 1: unknown state 'grasp'"):
        load_table(path, states={"Action": ("tap", "touch")})
    with pytest.raises(BaltazarError, match="single state 'grasp' in every row; it carries no "
                       "information unless its states are declared"):
        load_table(path)


def test_the_catalogue_declares_what_the_robot_chooses():
    from baltazar_drake.affordances.variables import catalogue_states
    states = catalogue_states()
    assert states == {"Action": ("grasp", "tap", "touch"),
                      "Height": tuple(f"h{i}" for i in range(10))}
