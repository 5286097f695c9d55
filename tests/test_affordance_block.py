"""AffordanceNetworkSystem alone: every input fixed, outputs compared with the direct queries
(InferenceEngine, queries.predict_effects / choose_action_object) on the same evidence."""

import numpy as np
import pandas as pd
import pytest

from test_discretize import make_trials
from test_state_coder import descriptors, perceived

from baltazar_drake.affordances.discretize import Discretizer
from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.model import LearnSettings, learn
from baltazar_drake.affordances.queries import choose_action_object, predict_effects
from baltazar_drake.affordances.state_coder import StateCoder
from baltazar_drake.affordances.synthetic import (TRUE_ROOTS, playground_network,
                                                  playground_trials)
from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from systems.affordance_block import NO_CHOICE, AffordanceNetworkSystem
from systems.primitives import ACTIONS, GRASP, STOP, TAP

NAN = float("nan")
SMALL_BALL = descriptors("ball", 0.040, "yellow")
BIG_BOX = descriptors("box", 0.110, "blue")
MEDIUM_BALL = descriptors("ball", 0.070, "green1")
TAP_EFFECTS = [2.5, 1.8, 3.0, 0.0]         # obj_vel, hand_vel, obj_hand_vel, contact


@pytest.fixture(scope="module")
def discretizer():
    return Discretizer.fit(make_trials(), seed=0)


@pytest.fixture(scope="module")
def model(discretizer):
    roots = tuple(TRUE_ROOTS)
    return learn(playground_trials(3000, seed=1), LearnSettings(roots=roots),
                 discretizer=discretizer.to_json())


@pytest.fixture(scope="module")
def block(model):
    return AffordanceNetworkSystem(model)


@pytest.fixture(scope="module")
def engine(model):
    return InferenceEngine(model.network)


def states_by_transform(discretizer, values, effects=None, action="tap", height=0.05):
    """The discrete states of one raw row, through Discretizer.transform (the oracle)."""
    row = {"status": "ok", "action": action, "height": height, **values}
    effects = TAP_EFFECTS if effects is None else effects
    row.update(dict(zip(("obj_vel", "hand_vel", "obj_hand_vel", "contact"), effects)))
    return discretizer.transform(pd.DataFrame([row])).states_of(0)


def fix(block, context, **inputs):
    for name, value in inputs.items():
        block.GetInputPort(name).FixValue(context, value)
    return context


def test_ports(block, model):
    inputs = {block.get_input_port(i).get_name() for i in range(block.num_input_ports())}
    outputs = {block.get_output_port(i).get_name() for i in range(block.num_output_ports())}
    assert inputs == {"object_features", "object_descriptors", "target_id", "effects",
                      "commanded_action", "commanded_height", "goal_effects", "candidates"}
    assert outputs == {"action_posterior", "recognised_action", "effect_prediction",
                       "best_choice"}
    assert block.GetInputPort("effects").size() == 4
    assert block.GetInputPort("object_descriptors").size() == len(DESCRIPTOR_NAMES)
    assert block.GetOutputPort("action_posterior").size() == 3
    assert block.action_states == model.network.variables[
        model.network.index("Action")].states
    assert block.feature_names == ("Color", "Shape", "Size")
    assert block.effect_names == ("ObjVel", "HandVel", "ObjHandVel", "Contact")
    # Names come from the network's roles, not a fixed list.
    assert set(block.action_ids) == {"grasp", "tap", "touch"}


def test_coder_matches_transform(block, discretizer):
    expected = states_by_transform(discretizer, SMALL_BALL)
    coded = block.coder.code({**SMALL_BALL, "obj_vel": 2.5, "hand_vel": 1.8,
                              "obj_hand_vel": 3.0, "contact": 0.0})
    for name in ("Color", "Shape", "Size", "ObjVel", "HandVel", "ObjHandVel", "Contact"):
        assert coded[name] == expected[name]
    assert coded["Shape"] == "ball" and coded["Size"] == "small" and coded["Color"] == "yellow"


def test_recognition_equals_direct_query(block, engine, discretizer):
    context = fix(block, block.CreateDefaultContext(), object_features=SMALL_BALL,
                  effects=TAP_EFFECTS)
    truth = states_by_transform(discretizer, SMALL_BALL)
    evidence = {n: truth[n] for n in ("Color", "Shape", "Size", "ObjVel", "HandVel",
                                      "ObjHandVel", "Contact")}
    direct = engine.query(["Action"], evidence).probabilities
    posterior = block.GetOutputPort("action_posterior").Eval(context)
    np.testing.assert_allclose(posterior, direct, rtol=1e-12, atol=1e-15)
    assert block.action_states[int(np.argmax(posterior))] == "tap"
    assert block.GetOutputPort("recognised_action").Eval(context)[0] == TAP


def test_unobserved_effects_are_left_out(block, engine, discretizer, model):
    truth = states_by_transform(discretizer, SMALL_BALL)
    features = {n: truth[n] for n in ("Color", "Shape", "Size")}
    context = fix(block, block.CreateDefaultContext(), object_features=SMALL_BALL,
                  effects=[2.5, 1.8, 3.0, NAN])      # watching someone: no contact
    expected = engine.query(["Action"], {**features, "ObjVel": truth["ObjVel"],
                                         "HandVel": truth["HandVel"],
                                         "ObjHandVel": truth["ObjHandVel"]}).probabilities
    np.testing.assert_allclose(block.GetOutputPort("action_posterior").Eval(context), expected)
    assert "Contact" not in block.effect_states(context)

    block.GetInputPort("effects").FixValue(context, [NAN] * 4)
    np.testing.assert_allclose(block.GetOutputPort("action_posterior").Eval(context),
                               engine.query(["Action"], features).probabilities)

    only_velocity = AffordanceNetworkSystem(model, observed_effects=("ObjVel",))
    ctx = fix(only_velocity, only_velocity.CreateDefaultContext(), object_features=SMALL_BALL,
              effects=TAP_EFFECTS)
    np.testing.assert_allclose(
        only_velocity.GetOutputPort("action_posterior").Eval(ctx),
        engine.query(["Action"], {**features, "ObjVel": truth["ObjVel"]}).probabilities)

    # Nothing connected: the prior over the actions.
    empty = block.CreateDefaultContext()
    np.testing.assert_allclose(block.GetOutputPort("action_posterior").Eval(empty),
                               engine.query(["Action"]).probabilities)


def test_prediction_equals_predict_effects(block, engine):
    context = fix(block, block.CreateDefaultContext(), object_features=SMALL_BALL,
                  commanded_action=[TAP])
    features = block.object_states(context)
    prediction = block.GetOutputPort("effect_prediction").Eval(context)
    expected = predict_effects(engine, "tap", features,
                               ["ObjVel", "HandVel", "ObjHandVel", "Contact"])
    assert list(prediction) == list(expected)
    for name in expected:
        np.testing.assert_allclose(prediction[name].probabilities,
                                   expected[name].probabilities)
    assert prediction["ObjVel"].argmax() == ("fast",)     # tapped small balls fly

    # Stop (0) or NaN: no action, the prediction is marginal over the actions.
    for value in (STOP, NAN):
        block.GetInputPort("commanded_action").FixValue(context, [value])
        marginal = block.GetOutputPort("effect_prediction").Eval(context)
        np.testing.assert_allclose(marginal["Contact"].probabilities,
                                   predict_effects(engine, None, features)["Contact"]
                                   .probabilities)


def test_prediction_uses_the_commanded_height(discretizer):
    net = playground_network()           # Height -> Contact: grasps hold at h3..h6
    block = AffordanceNetworkSystem(net, discretizer)
    context = fix(block, block.CreateDefaultContext(), object_features=SMALL_BALL,
                  commanded_action=[GRASP])
    engine = InferenceEngine(net)
    features = block.object_states(context)
    edges = discretizer.group("Height").edges
    for k in (0, 4):
        lam = (edges[k] + edges[k + 1]) / 2
        block.GetInputPort("commanded_height").FixValue(context, [lam])
        got = block.GetOutputPort("effect_prediction").Eval(context)["Contact"]
        want = predict_effects(engine, "grasp", {**features, "Height": f"h{k}"})["Contact"]
        np.testing.assert_allclose(got.probabilities, want.probabilities)
    block.GetInputPort("commanded_height").FixValue(context, [NAN])
    got = block.GetOutputPort("effect_prediction").Eval(context)["Contact"]
    np.testing.assert_allclose(got.probabilities,
                               predict_effects(engine, "grasp", features)["Contact"]
                               .probabilities)


def test_best_choice_equals_choose_action_object(block, engine):
    candidates = (perceived(3, BIG_BOX), perceived(5, SMALL_BALL), MEDIUM_BALL)
    context = fix(block, block.CreateDefaultContext(), goal_effects={"ObjVel": "fast"},
                  candidates=candidates)
    choice = block.GetOutputPort("best_choice").Eval(context)
    objects = [block.coder.code(c, block.feature_names)
               for c in (BIG_BOX, SMALL_BALL, MEDIUM_BALL)]
    expected = choose_action_object(engine, {"ObjVel": "fast"}, objects)
    assert (choice.best_object, choice.best_action) == (expected.best_object,
                                                        expected.best_action)
    assert (choice.best_object, choice.best_action) == (1, "tap")
    np.testing.assert_allclose(choice.probabilities, expected.probabilities)
    assert choice.objects == (0, 1, 2) and choice.actions == block.action_states

    # A feature in the goal constrains the object (Fig. 5.12d: the demonstrated shape).
    block.GetInputPort("goal_effects").FixValue(context, {"ObjVel": "fast", "Shape": "box"})
    constrained = block.GetOutputPort("best_choice").Eval(context)
    expected = choose_action_object(engine, {"ObjVel": "fast"}, objects,
                                    feature_constraints={"Shape": "box"})
    assert constrained.objects == expected.objects == (0,)
    np.testing.assert_allclose(constrained.probabilities, expected.probabilities)

    # Raw effect values in the goal are discretized like observed ones.
    block.GetInputPort("goal_effects").FixValue(context, {"obj_vel": 2.5})
    raw = block.GetOutputPort("best_choice").Eval(context)
    np.testing.assert_allclose(raw.probabilities, choice.probabilities)


def test_no_choice_without_goal_or_candidates(block):
    context = block.CreateDefaultContext()
    assert block.GetOutputPort("best_choice").Eval(context) == NO_CHOICE
    fix(block, context, goal_effects={"ObjVel": "fast"}, candidates=())
    assert block.GetOutputPort("best_choice").Eval(context) == NO_CHOICE
    fix(block, context, goal_effects={"ObjVel": "fast", "Size": "big"},
        candidates=(SMALL_BALL,))
    assert block.GetOutputPort("best_choice").Eval(context) == NO_CHOICE   # no big candidate
    fix(block, context, goal_effects={"Speed": "fast"})
    with pytest.raises(BaltazarError, match="Speed"):
        block.GetOutputPort("best_choice").Eval(context)


def test_object_inputs(block):
    """A PerceivedObject, a perception tuple picked by target_id, a descriptor vector, or
    discrete states all describe the same object."""
    expected = block.coder.code(SMALL_BALL, block.feature_names)
    ctx = fix(block, block.CreateDefaultContext(), object_features=perceived(7, SMALL_BALL))
    assert block.object_states(ctx) == expected
    ctx = fix(block, block.CreateDefaultContext(),
              object_features=(perceived(2, BIG_BOX), perceived(7, SMALL_BALL)),
              target_id=[7])
    assert block.object_states(ctx) == expected
    block.GetInputPort("target_id").FixValue(ctx, [-1])    # ambiguous: no object
    assert block.object_states(ctx) == {}
    ctx = fix(block, block.CreateDefaultContext(),
              object_descriptors=np.array([SMALL_BALL[n] for n in DESCRIPTOR_NAMES]))
    assert block.object_states(ctx) == expected
    ctx = fix(block, block.CreateDefaultContext(),
              object_features={"Shape": "ball", "Size": "small", "Color": "yellow"})
    assert block.object_states(ctx) == expected
    # A NaN descriptor leaves that variable unobserved; a bad state is an error.
    ctx = fix(block, block.CreateDefaultContext(), object_features={**SMALL_BALL, "size": NAN})
    assert "Size" not in block.object_states(ctx)
    ctx = fix(block, block.CreateDefaultContext(), object_features={"Shape": "cube"})
    with pytest.raises(BaltazarError, match="cube"):
        block.GetOutputPort("action_posterior").Eval(ctx)


def test_without_discretizer_states_are_given(model, engine):
    from baltazar_drake.affordances.model import AffordanceModel
    bare = AffordanceModel(model.network, model.posterior, model.settings, None)
    block = AffordanceNetworkSystem(bare)
    ctx = fix(block, block.CreateDefaultContext(),
              object_features={"Shape": "ball", "Size": "small"}, commanded_action=[TAP])
    got = block.GetOutputPort("effect_prediction").Eval(ctx)
    want = predict_effects(engine, "tap", {"Shape": "ball", "Size": "small"})
    np.testing.assert_allclose(got["ObjVel"].probabilities, want["ObjVel"].probabilities)
    # Raw descriptors cannot be coded: the features are then unobserved.
    assert block.object_states(fix(block, block.CreateDefaultContext(),
                                   object_features=SMALL_BALL)) == {}


def test_mismatched_discretizer_is_refused(discretizer):
    net = playground_network()
    other = StateCoder(discretizer, ["Size"])            # fine on its own
    assert other.states["Size"] == ("small", "medium", "big")
    from baltazar_drake.affordances.network import BayesNet
    from baltazar_drake.affordances.variables import Variable
    variables = tuple(Variable(v.name, ("tiny", "huge", "mid"), v.role) if v.name == "Size"
                      else v for v in net.variables)
    renamed = BayesNet(variables, net.parents, net.cpts)
    with pytest.raises(BaltazarError, match="Size"):
        AffordanceNetworkSystem(renamed, discretizer)


def test_no_state_on_self(block):
    """Two contexts answer from their own inputs only."""
    a = fix(block, block.CreateDefaultContext(), object_features=SMALL_BALL,
            effects=TAP_EFFECTS)
    b = fix(block, block.CreateDefaultContext(), object_features=BIG_BOX,
            effects=[0.2, 0.5, 1.5, 0.5])
    pa = block.GetOutputPort("action_posterior").Eval(a).copy()
    pb = block.GetOutputPort("action_posterior").Eval(b).copy()
    assert not np.allclose(pa, pb)
    np.testing.assert_allclose(block.GetOutputPort("action_posterior").Eval(a), pa)
    assert ACTIONS[block.action_states[int(np.argmax(pb))]] == \
        block.GetOutputPort("recognised_action").Eval(b)[0]
