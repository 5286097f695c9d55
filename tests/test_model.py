import numpy as np
import pytest

from baltazar_drake.affordances.model import AffordanceModel, LearnSettings, learn, parse_edges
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
    data = playground_trials(200, seed=2)
    m = learn(data, LearnSettings(roots=("Action",), samples=300, burn_in=50))
    assert m.posterior.method == "mcmc"
    assert "max_edge_disagreement_between_chains" in m.posterior.diagnostics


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
