"""Task specs: an MDP built from a spec and a small affordance model, against transition
probabilities computed by hand; the recycling spec on both data sources; bad specs."""

import copy

import numpy as np
import pytest

from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.synthetic import playground_network
from baltazar_drake.affordances.variables import Role, Variable
from baltazar_drake.errors import BaltazarError
from baltazar_drake.affordances.reference import PUBLISHED_EDGES
from baltazar_drake.imitation.taskspec import (build_task_mdp, load_task_spec, packaged_specs,
                                               parse_task_spec)



def small_network() -> BayesNet:
    """Action -> Moved <- Shape, Action -> Held; the network calls a ball a circle."""
    variables = (Variable("Action", ("push", "lift"), Role.ACTION),
                 Variable("Shape", ("circle", "box"), Role.FEATURE),
                 Variable("Moved", ("no", "yes")), Variable("Held", ("no", "yes")))
    moved_yes = np.array([[0.7, 0.2], [0.4, 0.1]])          # [action, shape]
    held_yes = np.array([0.05, 0.6])                        # [action]
    cpts = (np.array([0.5, 0.5]), np.array([0.5, 0.5]),
            np.stack([1 - moved_yes, moved_yes], axis=-1), np.stack([1 - held_yes, held_yes], -1))
    return BayesNet(variables, ((), (), (0, 1), (0,)), cpts)


SMALL_SPEC = {
    "name": "small", "slots": ["a", "b"], "gamma": 0.8,
    "objects": {"ball": {"Shape": "ball"}, "box": {"Shape": "box"}},
    "actions": {"Pa": {"action": "push", "slot": "a"}, "Pb": {"action": "push", "slot": "b"},
                "La": {"action": "lift", "slot": "a"}, "Lb": {"action": "lift", "slot": "b"}},
    "outcomes": {
        "empty": {"push": "stay", "lift": "invalid"},
        # Overlapping rules: the first that an effect configuration satisfies takes it.
        "ball": {"push": [{"when": {"Moved": "yes"}, "to": "empty"}],
                 "lift": [{"when": {"Held": "yes"}, "to": "invalid"},
                          {"when": {"Moved": ["yes"]}, "to": "box"}]},
        "box": {"push": [{"when": {"Moved": "yes"}, "to": "invalid"}],
                "lift": [{"when": {"Held": "yes"}, "to": "empty"}, {"to": "stay"}]},
    },
    "aliases": {"Shape": {"ball": ["circle"]}},
}


def test_mdp_matches_hand_computed_transitions():
    mdp = build_task_mdp(parse_task_spec(SMALL_SPEC), small_network())
    assert mdp.states == ("empty|empty", "empty|ball", "empty|box", "ball|empty", "ball|ball",
                          "ball|box", "box|empty", "box|ball", "box|box", "invalid")
    assert mdp.actions == ("Pa", "Pb", "La", "Lb") and mdp.gamma == 0.8

    def row(state, action):
        p = mdp.transitions[mdp.state_index(state), mdp.action_index(action)]
        return {mdp.states[z]: round(float(p[z]), 12) for z in np.flatnonzero(p)}

    # Lifting a ball: held (0.6) -> invalid; else moved (0.4 * 0.4) -> a box; else it stays.
    assert row("ball|box", "La") == {"invalid": 0.6, "box|box": 0.16, "ball|box": 0.24}
    # Lifting a box: held -> empty; the other slot is untouched.
    assert row("ball|box", "Lb") == {"ball|empty": 0.6, "ball|box": 0.4}
    assert row("box|ball", "Pb") == {"box|empty": 0.7, "box|ball": 0.3}
    assert row("box|ball", "Pa") == {"invalid": 0.2, "box|ball": 0.8}
    assert row("empty|ball", "La") == {"invalid": 1.0}
    assert row("empty|ball", "Pa") == {"empty|ball": 1.0}
    # The cleared table and the invalid state are absorbing.
    for action in mdp.actions:
        assert row("empty|empty", action) == {"empty|empty": 1.0}
        assert row("invalid", action) == {"invalid": 1.0}


def _oracle(net, states, evidence) -> float:
    """P(states | evidence) by pgmpy's variable elimination."""
    from pgmpy.inference import VariableElimination
    factor = VariableElimination(net.to_pgmpy()).query(list(states), evidence=evidence,
                                                       joint=True, show_progress=False)
    return float(factor.get_value(**states))


def _recycling_checks(net, ball):
    mdp = build_task_mdp(load_task_spec("recycling"), net)
    assert len(mdp.states) == 17 and mdp.states[-1] == "invalid"
    assert "empty|big_ball" in mdp.states and "small_ball|box" in mdp.states
    assert mdp.actions == ("TcL", "TcR", "TpL", "TpR", "GrL", "GrR")
    p = mdp.transitions

    def prob(state, action, after):
        return p[mdp.state_index(state), mdp.action_index(action), mdp.state_index(after)]

    def given(action, shape, size):
        return {"Action": action, "Shape": shape, "Size": size}

    touched = _oracle(net, {"Contact": "long"}, given("touch", ball, "big"))
    tapped = _oracle(net, {"ObjVel": "fast"}, given("tap", ball, "small"))
    grasped = _oracle(net, {"Contact": "long"}, given("grasp", "box", "small"))
    assert prob("empty|big_ball", "TcR", "empty|empty") == pytest.approx(touched)
    assert prob("small_ball|box", "TpL", "empty|box") == pytest.approx(tapped)
    assert prob("small_ball|box", "GrR", "small_ball|empty") == pytest.approx(grasped)
    # A grasped ball stays only if the grasp failed (no long contact) without lifting it.
    grasp_ball = given("grasp", ball, "small")
    untouched = (_oracle(net, {"ObjVel": "slow"}, grasp_ball)
                 - _oracle(net, {"Contact": "long", "ObjVel": "slow"}, grasp_ball))
    assert prob("small_ball|box", "GrL", "small_ball|box") == pytest.approx(untouched)
    assert prob("small_ball|box", "GrL", "invalid") == pytest.approx(1 - untouched)
    assert prob("box|empty", "TcR", "box|empty") == 1.0


def test_recycling_on_the_simulated_playground():
    _recycling_checks(playground_network(), "ball")


def test_recycling_on_the_real_trials(real_trials):
    _recycling_checks(BayesNet.from_edges(real_trials, PUBLISHED_EDGES), "circle")


def test_actions_conditioned_on_the_parameters_they_are_performed_with():
    """A lift held by the height it is made at: the MDP of a lift at the good height is the
    MDP of that height's lift, and unlisted pairs average over the heights drawn."""
    variables = (Variable("Action", ("push", "lift"), Role.ACTION),
                 Variable("Height", ("low", "high"), Role.PARAMETER),
                 Variable("Shape", ("circle", "box"), Role.FEATURE),
                 Variable("Moved", ("no", "yes")), Variable("Held", ("no", "yes")))
    moved_yes = np.array([[0.7, 0.2], [0.4, 0.1]])          # [action, shape]
    held_yes = np.array([[0.05, 0.05], [0.9, 0.3]])         # [action, height]
    cpts = (np.array([0.5, 0.5]), np.array([0.5, 0.5]), np.array([0.5, 0.5]),
            np.stack([1 - moved_yes, moved_yes], axis=-1),
            np.stack([1 - held_yes, held_yes], axis=-1))
    net = BayesNet(variables, ((), (), (), (0, 2), (0, 1)), cpts)
    spec = parse_task_spec(SMALL_SPEC)
    low = build_task_mdp(spec, net, {("lift", "box"): {"Height": "low"}})
    mean = build_task_mdp(spec, net)
    lift_b = (low.state_index("ball|box"), low.action_index("Lb"), low.state_index("ball|empty"))
    assert low.transitions[lift_b] == pytest.approx(0.9)
    assert mean.transitions[lift_b] == pytest.approx(0.6)        # (0.9 + 0.3) / 2
    lift_a = (low.state_index("ball|box"), low.action_index("La"), low.state_index("invalid"))
    assert low.transitions[lift_a] == pytest.approx(mean.transitions[lift_a])   # not listed
    with pytest.raises(BaltazarError, match="object type"):
        build_task_mdp(spec, net, {("lift", "cube"): {"Height": "low"}})
    with pytest.raises(BaltazarError, match="'middle' of 'Height'"):
        build_task_mdp(spec, net, {("lift", "box"): {"Height": "middle"}})


def test_a_list_of_states_takes_those_the_network_has():
    """X-means may find fewer classes than the chapter names: a condition listing states
    keeps those the network has, and is an error only when it has none of them."""
    spec = copy.deepcopy(SMALL_SPEC)
    spec["outcomes"]["ball"]["push"] = [{"when": {"Moved": ["somewhat", "yes"]}, "to": "empty"}]
    mdp = build_task_mdp(parse_task_spec(spec), small_network())
    reference = build_task_mdp(parse_task_spec(SMALL_SPEC), small_network())
    np.testing.assert_allclose(mdp.transitions, reference.transitions)
    spec["outcomes"]["ball"]["push"] = [{"when": {"Moved": ["somewhat", "quite"]}, "to": "empty"}]
    with pytest.raises(BaltazarError, match="state 'quite' of 'Moved' is not in the affordance"):
        build_task_mdp(parse_task_spec(spec), small_network())


def test_recycling_is_packaged():
    assert "recycling" in packaged_specs()
    spec = load_task_spec("recycling")
    assert "left" in spec.not_captured and spec.slots == ("left", "right")


def _changed(path, value):
    spec = copy.deepcopy(SMALL_SPEC)
    *keys, last = path
    node = spec
    for k in keys:
        node = node[k]
    if value is None:
        del node[last]
    else:
        node[last] = value
    return spec


@pytest.mark.parametrize("path, value, message", [
    (["outcomes", "box"], None, "outcomes.box: must be a non-empty mapping"),
    (["outcomes", "box", "lift"], None, r"outcomes.box: no outcome for action\(s\) \['lift'\]"),
    (["outcomes", "ball", "push"], [{"when": {"Moved": "yes"}, "to": "bin"}],
     "unknown target 'bin'"),
    (["outcomes", "ball", "push"], [{"if": {"Moved": "yes"}}], "a rule is"),
    (["outcomes", "cube"], {"push": "stay"}, r"unknown content\(s\) \['cube'\]"),
    (["gamma"], 1.0, "gamma: 1.0 must be a number in"),
    (["slots"], ["a", "a"], "distinct slot names"),
    (["actions", "Pa"], {"action": "push", "slot": "c"}, "actions.Pa"),
    (["objects", "empty"], {"Shape": "box"}, "cannot be named"),
    (["reward"], 1, r"unknown key\(s\) \['reward'\]"),
    (["name"], None, "missing key 'name'"),
    (["actions", "Pa"], {"action": "throw", "slot": "a"},
     r"no outcome for action\(s\) \['throw'\]"),
])
def test_bad_specs(path, value, message):
    with pytest.raises(BaltazarError, match=message):
        parse_task_spec(_changed(path, value), "spec.yaml")


@pytest.mark.parametrize("path, value, message", [
    (["objects", "box"], {"Shape": "cube"}, r"state 'cube' of 'Shape' is not in the affordance"),
    (["objects", "box"], {"Colour": "red"}, "variable 'Colour' is not in the affordance network"),
    (["aliases"], {}, r"state 'ball' of 'Shape'.*add an alias"),
    (["outcomes", "box", "push"], [{"when": {"Shape": "box"}, "to": "invalid"}],
     "names a feature or the action"),
    (["action_variable"], "Act", "variable 'Act' is not in the affordance network"),
])
def test_specs_that_do_not_fit_the_network(path, value, message):
    with pytest.raises(BaltazarError, match=message) as err:
        build_task_mdp(parse_task_spec(_changed(path, value), "spec.yaml"), small_network())
    assert "spec.yaml" in str(err.value)


def test_spec_files(tmp_path):
    with pytest.raises(BaltazarError, match="no spec named 'sorting'"):
        load_task_spec("sorting")
    with pytest.raises(BaltazarError, match="no such file"):
        load_task_spec(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("slots: [a\n")
    with pytest.raises(BaltazarError, match="bad.yaml: not valid YAML"):
        load_task_spec(bad)
