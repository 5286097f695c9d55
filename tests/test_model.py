import json
import math
from pathlib import Path

import numpy as np
import pytest

from baltazar_drake.affordances.model import AffordanceModel, LearnSettings, learn, parse_edges
from baltazar_drake.affordances.structure import Constraints
from baltazar_drake.affordances.synthetic import playground_trials
from baltazar_drake.errors import BaltazarError


@pytest.fixture(scope="module")
def model():
    return learn(playground_trials(600, seed=4), LearnSettings(seed=1))


def test_auto_uses_exact_with_the_chapter_roots(model):
    assert model.posterior.method == "exact"
    assert set(model.settings.roots) == {"Action", "Height", "Color", "Shape", "Size"}
    assert all(e["probability"] > 0 for e in model.edge_list())
    assert model.variable_edge_probability("Color") < 0.05


def test_auto_uses_mcmc_when_enumeration_is_too_big():
    """Partition MCMC while at most 8 variables are not roots, order MCMC beyond."""
    data = playground_trials(200, seed=2)
    m = learn(data, LearnSettings(roots=("Action",), samples=300, burn_in=50))
    assert m.posterior.method == "mcmc" and m.posterior.diagnostics["sampler"] == "partition"
    for key in ("max_edge_rhat", "min_edge_ess", "max_edge_disagreement_between_chains"):
        assert key in m.posterior.diagnostics
    for free, method in ((4, "exact"), (5, "mcmc"), (8, "mcmc"), (9, "order")):
        c = Constraints(12, frozenset(range(12 - free)))
        assert LearnSettings().resolved_method(c) == method


def test_model_file_round_trip(tmp_path, model):
    path = tmp_path / "model.json"
    model.save(path)
    loaded = AffordanceModel.load(path)
    assert loaded.structure_edges() == model.structure_edges()
    for a, b in zip(loaded.network.cpts, model.network.cpts):
        np.testing.assert_allclose(a, b)
    np.testing.assert_allclose(loaded.posterior.edge_probabilities,
                               model.posterior.edge_probabilities)
    assert loaded.settings == model.settings
    assert "pickle" not in path.read_text()


def test_bif_and_xmlbif_exports_open_in_pgmpy(tmp_path, model):
    from pgmpy.readwrite import BIFReader, XMLBIFReader
    model.export(tmp_path / "m.bif")
    model.export(tmp_path / "m.xmlbif")
    for reader in (BIFReader(str(tmp_path / "m.bif")), XMLBIFReader(str(tmp_path / "m.xmlbif"))):
        m = reader.get_model()
        assert sorted(m.edges()) == sorted(tuple(e) for e in model.structure_edges())
    with pytest.raises(BaltazarError, match="export format"):
        model.export(tmp_path / "m.txt")


@pytest.mark.parametrize("content, message", [
    ("not json", "not JSON"),
    ('{"format": "other"}', "not a baltazar affordance model"),
    ('{"format": "baltazar-affordance-model", "version": 99}', "version 99"),
    ('{"format": "baltazar-affordance-model", "version": 1, "variables": []}', "malformed"),
])
def test_bad_model_files(tmp_path, content, message):
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(BaltazarError, match=message):
        AffordanceModel.load(p)


def test_parse_edges():
    assert parse_edges("A->B, C -> D") == (("A", "B"), ("C", "D"))
    with pytest.raises(BaltazarError, match="FROM->TO"):
        parse_edges("A-B")


# --------------------------------------------------------------------------- hand-edited files
# The `model` fixture's structure: Action -> ObjVel, ObjHandVel -> ObjVel, Action -> HandVel,
# Action -> ObjHandVel, Action -> Contact; Action, Contact and ObjVel have three states.

def _edited(tmp_path, model, edit, counts=True):
    d = json.loads(json.dumps(model.to_json()))
    if not counts:
        for cpd in d["cpds"].values():
            cpd["counts"] = None
    edit(d)
    path = tmp_path / "m.json"
    path.write_text(json.dumps(d))
    return path


def _refused(path, *words):
    with pytest.raises(BaltazarError) as e:
        AffordanceModel.load(path)
    message = str(e.value)
    assert str(path) in message and "\n" not in message
    for w in words:
        assert w in message, (w, message)
    return message


def _set(keys, value):
    """An edit setting d[k0][k1]... to `value`."""
    def edit(d):
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return edit


def _first_row(d, name):
    row = d["cpds"][name]["probabilities"]
    while isinstance(row[0], list):
        row = row[0]
    return row


@pytest.mark.parametrize("counts", [True, False], ids=["counts", "no-counts"])
@pytest.mark.parametrize("edit, words", [
    (_set(["cpds", "Action", "probabilities"], [-0.2, 1.0, 0.2]), ["CPD of Action", "probability -0.2 of", "is negative"]),
    (_set(["cpds", "Action", "probabilities"], [math.nan, 0.5, 0.5]), ["CPD of Action", "nan"]),
    (_set(["cpds", "Action", "probabilities"], [math.inf, 0.0, 0.0]), ["CPD of Action", "inf"]),
    (lambda d: _first_row(d, "Contact").__setitem__(slice(None), [0.7, 0.0, 0.0]),
     ["CPD of Contact", "(Action=grasp) sum to 0.7, not 1"]),
    (_set(["cpds", "Action", "probabilities"], [0.5, 0.5]), ["CPD of Action", "shape (2,)"]),
    (_set(["cpds", "Contact", "probabilities"], [0.2, 0.3, 0.5]),
     ["CPD of Contact", "shape (3,)"]),
    (_set(["cpds", "Contact", "probabilities"], [[0.2, 0.8], [0.5], "x"]),
     ["CPD of Contact", "probabilities"]),
])
def test_model_file_with_bad_probabilities(tmp_path, model, edit, words, counts):
    _refused(_edited(tmp_path, model, edit, counts), *words)


def test_probabilities_must_be_those_of_the_counts(tmp_path, model):
    swap = lambda d: _first_row(d, "Contact").reverse()
    _refused(_edited(tmp_path, model, swap), "CPD of Contact", "Contact=none for parents "
             "(Action=grasp)", "its counts")
    AffordanceModel.load(_edited(tmp_path, model, swap, counts=False))    # no counts: fine


def _append(keys, item):
    def edit(d):
        for k in keys:
            d = d[k]
        d.append(item)
    return edit


@pytest.mark.parametrize("edit, words", [
    (_append(["structure"], ["ObjVel", "Action"]),
     ["structure has a cycle", "Action -> ObjVel", "ObjVel -> Action"]),
    (_append(["structure"], ["Nope", "Contact"]), ["structure", "unknown variable 'Nope'"]),
    (lambda d: d["structure"].pop(), ["structure lacks the edge Action -> Contact"]),
    (_append(["structure"], ["Shape", "Contact"]),
     ["structure has the edge Shape -> Contact", "CPD of Contact"]),
    (_append(["structure_posterior", "structures", 1, "edges"], ["Contact", "Action"]),
     ["sampled structure 2 has a cycle", "Action -> Contact", "Contact -> Action"]),
    (_append(["structure_posterior", "structures", 0, "edges"], ["Contact", "Nope"]),
     ["sampled structure 1", "unknown variable 'Nope'"]),
    (_append(["structure_posterior", "map_structure"], ["ObjVel", "ObjHandVel"]),
     ["map_structure has a cycle", "ObjHandVel -> ObjVel", "ObjVel -> ObjHandVel"]),
    (_set(["structure_posterior", "edge_probabilities", 0, "from"], "Nope"),
     ["edge_probabilities", "unknown variable 'Nope'"]),
    (_append(["cpds", "Action", "parents"], "Contact"),
     ["CPD parents has a cycle", "Action -> Contact", "Contact -> Action"]),
    (_append(["cpds", "Contact", "parents"], "Nope"), ["CPD of Contact", "parent 'Nope'"]),
    (_set(["settings", "roots"], ["Action", "Nope"]), ["settings: roots", "'Nope'"]),
])
def test_model_file_with_bad_structure(tmp_path, model, edit, words):
    _refused(_edited(tmp_path, model, edit), *words)


@pytest.mark.parametrize("edit, words", [
    (_set(["ess"], -5), ["ess", "-5"]),
    (_set(["ess"], 0), ["ess", "not 0"]),
    (_set(["ess"], math.inf), ["ess", "inf"]),
    (_set(["ess"], math.nan), ["ess", "nan"]),
    (_set(["ess"], "1"), ["ess", "'1'"]),
    (_set(["settings", "ess"], -5), ["settings: ess", "-5"]),
    (_set(["settings", "ess"], math.inf), ["settings: ess", "inf"]),
    (_set(["settings", "ess"], 2.0), ["settings: ess 2.0", "ess 1 of the CPDs"]),
])
def test_model_file_with_bad_ess(tmp_path, model, edit, words):
    _refused(_edited(tmp_path, model, edit), *words)


def _add_count(name, value):
    def edit(d):
        row = d["cpds"][name]["counts"]
        while isinstance(row[0], list):
            row = row[0]
        row[0] = value
    return edit


@pytest.mark.parametrize("edit, words", [
    (_add_count("Action", -3.0), ["CPD of Action", "count -3 of Action=grasp is negative"]),
    (_add_count("Contact", math.nan), ["CPD of Contact", "count nan", "not finite"]),
    (_set(["cpds", "Action", "counts"], [1.0, 2.0]), ["CPD of Action", "counts have shape (2,)"]),
    (_set(["cpds", "Contact", "counts"], [1.0, 2.0, 3.0]),
     ["CPD of Contact", "counts have shape (3,)"]),
    (_add_count("Contact", 1000.0), ["CPD of Contact", "counts sum to"]),
    (_set(["cpds", "Contact", "counts"], None), ["CPD of Contact has no counts"]),
])
def test_model_file_with_bad_counts(tmp_path, model, edit, words):
    _refused(_edited(tmp_path, model, edit), *words)


@pytest.mark.parametrize("edit, words", [
    (_set(["structure_posterior", "structures", 0, "posterior"], -0.3),
     ["sampled structure 1: posterior", "-0.3"]),
    (_set(["structure_posterior", "structures", 0, "posterior"], math.nan),
     ["sampled structure 1: posterior", "nan"]),
    (_set(["structure_posterior", "structures", 0, "posterior"], 5.0),
     ["posteriors of the sampled structures sum to"]),
    (_set(["structure_posterior", "structures", 2, "log_marginal_likelihood"], math.inf),
     ["sampled structure 3: log_marginal_likelihood", "inf"]),
    (_set(["structure_posterior", "edge_probabilities", 0, "probability"], 1.5),
     ["edge_probabilities", "probability", "[0, 1]", "1.5"]),
    (_set(["structure_posterior", "edge_probabilities", 0, "probability"], -0.1),
     ["edge_probabilities", "probability", "-0.1"]),
    (_set(["settings", "samples"], 0), ["settings: samples", "not 0"]),
    (_set(["settings", "max_indegree"], -1), ["settings: max_indegree", "-1"]),
    (_set(["settings", "method"], "guess"), ["settings: method", "'guess'"]),
])
def test_model_file_with_bad_numbers(tmp_path, model, edit, words):
    _refused(_edited(tmp_path, model, edit), *words)


def test_the_shipped_model_file_loads_and_its_discretizer_is_checked(tmp_path):
    shipped = Path(__file__).parent / "data" / "simulated-model.json"
    assert AffordanceModel.load(shipped).discretizer is not None
    d = json.loads(shipped.read_text())
    group = next(g for g in d["discretizer"]["groups"] if g["variable"]["name"] == "Shape")
    group["variable"]["states"] = group["variable"]["states"][::-1]
    path = tmp_path / "m.json"
    path.write_text(json.dumps(d))
    _refused(path, "discretizer: Shape has states")


def test_cli_refuses_an_edited_model_in_one_line(tmp_path, model, capsys):
    from baltazar_drake.cli import main
    path = _edited(tmp_path, model, _set(["ess"], -5))
    assert main(["query", str(path), "--target", "Action"]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and str(path) in err and "ess" in err and "-5" in err
    assert "Traceback" not in err and out == ""


def test_any_field_of_the_wrong_kind_is_one_clear_error(tmp_path, model):
    """Every field two levels deep, replaced by a value of another kind: load or refuse."""
    good = json.loads(json.dumps(model.to_json()))
    fields = [(k,) for k in good] + [(k, j) for k, v in good.items() if isinstance(v, dict)
                                     for j in v]
    path = tmp_path / "m.json"
    for keys in fields:
        for value in (None, "x", -1, 10 ** 400, [], {}, [["Action", "Action"]]):
            d = json.loads(json.dumps(good))
            _set(list(keys), value)(d)
            path.write_text(json.dumps(d))
            try:
                AffordanceModel.load(path)
            except BaltazarError as e:
                assert str(e).startswith(f"{path}: ") and "\n" not in str(e)


def test_learning_defaults_are_the_designs():
    """design.md: `baltazar learn ... [--samples 5000 --burn-in 500 --chains 2 --ess 1]`."""
    defaults = LearnSettings()
    assert (defaults.method, defaults.samples, defaults.burn_in, defaults.chains,
            defaults.ess) == ("auto", 5000, 500, 2, 1.0)


def test_a_learned_model_exported_as_bif_keeps_every_declared_state(tmp_path, capsys):
    """A table whose Action is constant so far and whose Contact never was 'none': learned
    with the states a network file declares, exported, read back with them all."""
    from baltazar_drake.affordances.model import declared_states, read_network
    from baltazar_drake.affordances.synthetic import playground_network
    from baltazar_drake.affordances.variables import load_table
    from baltazar_drake.cli import main
    world = tmp_path / "world.xmlbif"
    AffordanceModel(playground_network(), None, None).export(world)
    table = tmp_path / "t.csv"
    table.write_text("Action,Size,Contact\n" + "grasp,small,long\ngrasp,big,short\n" * 3)
    data = load_table(table, states=declared_states(world))
    assert data.variable("Contact").states == ("none", "short", "long")
    assert main(["learn", str(table), "--states", str(world), "--out", str(tmp_path / "m.json"),
                 "--export", str(tmp_path / "m.bif"), "--json"]) == 0
    net = read_network(tmp_path / "m.bif")
    assert net.variables[net.index("Action")].states == ("grasp", "tap", "touch")
    assert net.variables[net.index("Contact")].states == ("none", "short", "long")
    loaded = AffordanceModel.load(tmp_path / "m.json").network
    assert loaded.variables[loaded.index("Size")].states == ("small", "medium", "big")
    capsys.readouterr()
    assert main(["learn", str(table), "--out", str(tmp_path / "n.json")]) == 2
    assert "unless its states are declared" in capsys.readouterr().err
    assert main(["learn", str(table), "--states", "catalogue",
                 "--out", str(tmp_path / "c.json")]) == 0


def test_read_network_refuses_what_it_cannot_read(tmp_path):
    from baltazar_drake.affordances.model import read_network
    with pytest.raises(BaltazarError, match="no such file"):
        read_network(tmp_path / "none.bif")
    with pytest.raises(BaltazarError, match="BIF .*XMLBIF"):
        read_network(tmp_path / "net.txt")
    (tmp_path / "bad.xmlbif").write_text("<BIF><NETWORK>")
    with pytest.raises(BaltazarError, match="bad.xmlbif: not a readable XMLBIF network"):
        read_network(tmp_path / "bad.xmlbif")
