"""The Fig. 5.1 queries on a hand-built affordance network whose answers follow from its CPTs."""

import numpy as np
import pytest

from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.queries import (choose_action_object, controller_optimisation,
                                                predict_effects, recognise_action)
from baltazar_drake.affordances.variables import Role, Variable
from baltazar_drake.errors import BaltazarError

P_ACTION = np.array([0.4, 0.4, 0.2])                       # grasp, tap, touch
P_HEIGHT = np.array([0.2, 0.5, 0.3])                       # h0, h1, h2
OBJ_VEL = np.array([[[0.9, 0.1], [0.8, 0.2]],              # [action, shape (box, ball), vel]
                    [[0.6, 0.4], [0.1, 0.9]],
                    [[0.95, 0.05], [0.9, 0.1]]])
HAND_VEL = np.array([[0.7, 0.3], [0.2, 0.8], [0.9, 0.1]])  # [action, vel]
GRASP_SMALL = np.array([[0.1, 0.3, 0.6], [0.05, 0.15, 0.8], [0.3, 0.4, 0.3]])   # [height, ct]
CONTACT = np.empty((3, 2, 3, 3))                           # [action, size, height, contact]
CONTACT[0, 0] = GRASP_SMALL
CONTACT[0, 1] = [0.5, 0.5, 0.0]                            # big objects cannot be grasped
CONTACT[1] = [0.1, 0.9, 0.0]
CONTACT[2] = [0.2, 0.6, 0.2]


def affordance_network(with_height: bool = True) -> BayesNet:
    """Action, Color (no effect, as in the chapter), Shape, Size, Height -> ObjVel, HandVel,
    Contact."""
    v = (Variable("Action", ("grasp", "tap", "touch"), Role.ACTION),
         Variable("Color", ("blue", "yellow"), Role.FEATURE),
         Variable("Shape", ("box", "ball"), Role.FEATURE),
         Variable("Size", ("small", "big"), Role.FEATURE),
         Variable("Height", ("h0", "h1", "h2"), Role.PARAMETER),
         Variable("ObjVel", ("slow", "fast")),
         Variable("HandVel", ("slow", "fast")),
         Variable("Contact", ("none", "short", "long")))
    parents = ((), (), (), (), (), (0, 2), (0,), (0, 3, 4))
    cpts = (P_ACTION, np.array([0.5, 0.5]), np.array([0.5, 0.5]), np.array([0.6, 0.4]), P_HEIGHT,
            OBJ_VEL, HAND_VEL, CONTACT)
    if with_height:
        return BayesNet(v, parents, cpts)
    no_height = (*v[:4], *v[5:])
    contact = np.einsum("ashc,h->asc", CONTACT, P_HEIGHT)
    return BayesNet(no_height, ((), (), (), (), (0, 2), (0,), (0, 3)),
                    cpts[:4] + (OBJ_VEL, HAND_VEL, contact))


@pytest.fixture(scope="module")
def engine():
    return InferenceEngine(affordance_network())


def test_predict_effects_per_effect_and_joint(engine):
    ball_small = {"Shape": "ball", "Size": "small", "Color": "blue"}
    effects = predict_effects(engine, "grasp", ball_small)
    assert list(effects) == ["ObjVel", "HandVel", "Contact"]
    np.testing.assert_allclose(effects["ObjVel"].probabilities, OBJ_VEL[0, 1])
    np.testing.assert_allclose(effects["HandVel"].probabilities, HAND_VEL[0])
    np.testing.assert_allclose(effects["Contact"].probabilities, P_HEIGHT @ GRASP_SMALL)
    joint = predict_effects(engine, "tap", ball_small, effects=["ObjVel", "HandVel"], joint=True)
    np.testing.assert_allclose(joint["ObjVel,HandVel"].probabilities,
                               np.outer(OBJ_VEL[1, 1], HAND_VEL[1]))
    unknown_action = predict_effects(engine, None, {"Shape": "box"}, effects=["HandVel"])
    np.testing.assert_allclose(unknown_action["HandVel"].probabilities, P_ACTION @ HAND_VEL)


def test_recognise_action_from_effects_and_features(engine):
    seen = recognise_action(engine, {"ObjVel": "fast", "HandVel": "fast"}, {"Shape": "ball"})
    expected = P_ACTION * OBJ_VEL[:, 1, 1] * HAND_VEL[:, 1]
    np.testing.assert_allclose(seen.probabilities, expected / expected.sum())
    assert seen.argmax() == ("tap",)
    long_contact = recognise_action(engine, {"Contact": "long"}, {"Size": "big"})
    assert long_contact.prob("grasp") == 0.0   # a big object is never grasped


def test_choose_action_object_reproduces_the_one_step_emulation(engine):
    # Fig. 5.12b / Table 5.3: a tap demonstration (fast object, fast hand), two objects.
    candidates = [{"Color": "blue", "Shape": "ball", "Size": "big"},
                  {"Color": "yellow", "Shape": "box", "Size": "small"}]
    tap_effects = {"ObjVel": "fast", "HandVel": "fast"}
    choice = choose_action_object(engine, tap_effects, candidates)
    expected = np.array([OBJ_VEL[:, 1, 1] * HAND_VEL[:, 1], OBJ_VEL[:, 0, 1] * HAND_VEL[:, 1]])
    np.testing.assert_allclose(choice.probabilities, expected)
    assert (choice.objects, choice.actions) == ((0, 1), ("grasp", "tap", "touch"))
    assert (choice.best_object, choice.best_action) == (0, "tap")
    assert choice.best_probability == pytest.approx(0.72)
    assert choice.to_dict()[1]["tap"] == pytest.approx(0.32)
    # Fig. 5.12d: the goal also asks for the demonstrated shape.
    boxes = choose_action_object(engine, tap_effects, candidates,
                                 feature_constraints={"Shape": "box"})
    assert (boxes.objects, boxes.best_object, boxes.best_action) == ((1,), 1, "tap")
    # A grasp demonstration: slow object and a long contact, height marginalised out.
    grasp = choose_action_object(engine, {"ObjVel": "slow", "Contact": "long"}, candidates,
                                 actions=["grasp", "touch"])
    np.testing.assert_allclose(grasp.probabilities[:, 0],
                               [0.0, OBJ_VEL[0, 0, 0] * (P_HEIGHT @ GRASP_SMALL[:, 2])])
    assert (grasp.best_object, grasp.best_action) == (1, "grasp")


def test_choose_action_object_errors(engine):
    candidates = [{"Shape": "ball", "Size": "big"}]
    with pytest.raises(BaltazarError, match="no candidate object has the features"):
        choose_action_object(engine, {"ObjVel": "fast"}, candidates,
                             feature_constraints={"Shape": "box"})
    with pytest.raises(BaltazarError, match="no desired effects"):
        choose_action_object(engine, {}, candidates)
    with pytest.raises(BaltazarError, match=r"unknown state 'fly'.*\['grasp', 'tap', 'touch'\]"):
        choose_action_object(engine, {"ObjVel": "fast"}, candidates, actions=["fly"])
    with pytest.raises(BaltazarError, match="unknown state 'cube'"):
        choose_action_object(engine, {"ObjVel": "fast"}, candidates,
                             feature_constraints={"Shape": "cube"})


def test_controller_optimisation_gives_the_height_for_a_successful_grasp(engine):
    given = {"Contact": "long", "Action": "grasp", "Shape": "ball"}
    heights = controller_optimisation(engine, "Height", given, "Size")
    assert list(heights) == ["small"]   # big balls cannot be grasped: no height does it
    expected = P_HEIGHT * GRASP_SMALL[:, 2]
    np.testing.assert_allclose(heights["small"].probabilities, expected / expected.sum())
    assert heights["small"].argmax() == ("h1",)
    np.testing.assert_allclose(
        heights["small"].probabilities,
        engine.query(["Height"], {**given, "Size": "small"}).probabilities)
    touched = controller_optimisation(engine, given={"Contact": "long", "Action": "touch"})
    for dist in touched.values():
        np.testing.assert_allclose(dist.probabilities, P_HEIGHT)   # touch ignores height


def test_controller_optimisation_without_the_parameter_is_a_clear_error():
    net = affordance_network(with_height=False)
    with pytest.raises(BaltazarError, match="no parameter variable 'Height'"):
        controller_optimisation(net, "Height", {"Contact": "long", "Action": "grasp"})


def test_queries_accept_a_network_and_reject_conflicting_evidence():
    net = affordance_network()
    effects = predict_effects(net, "tap", {"Shape": "ball"}, effects=["ObjVel"])
    np.testing.assert_allclose(effects["ObjVel"].probabilities, OBJ_VEL[1, 1])
    with pytest.raises(BaltazarError, match="'Action' is given two states"):
        predict_effects(net, "tap", {"Action": "grasp"})
    with pytest.raises(BaltazarError, match="cannot be both target and evidence"):
        recognise_action(net, {"ObjVel": "fast"}, {"Action": "tap"})


def test_a_table_is_one_query_per_row_in_row_order():
    """Each row's non-empty cells are its evidence (empty and '?' unobserved), rows of
    different patterns keep their order, and the target's own column is left out."""
    import pandas as pd
    from baltazar_drake.affordances.queries import query_table
    net = affordance_network()
    engine = InferenceEngine(net)
    frame = pd.DataFrame({"Action": ["tap", "", "grasp", "touch"],
                          "Shape": ["ball", "box", "", "?"],
                          "ObjVel": ["fast", "", "slow", "fast"],
                          "Contact": ["", "long", "?", ""]})
    answers = query_table(engine, ["Action"], frame, "rows.csv")
    expected = [{"Shape": "ball", "ObjVel": "fast"}, {"Shape": "box", "Contact": "long"},
                {"ObjVel": "slow"}, {"ObjVel": "fast"}]
    assert len(answers) == 4
    for answer, evidence in zip(answers, expected):
        np.testing.assert_allclose(answer.probabilities,
                                   engine.query(["Action"], evidence).probabilities)
    joint = query_table(net, ["ObjVel", "HandVel"], frame.drop(columns=["ObjVel"]), "rows.csv")
    assert list(joint[0].to_dict()) == ["slow,slow", "slow,fast", "fast,slow", "fast,fast"]
    np.testing.assert_allclose(joint[1].probabilities, engine.query(
        ["ObjVel", "HandVel"], {"Shape": "box", "Contact": "long"}).probabilities)


def test_a_table_with_a_column_or_state_the_model_lacks_is_refused():
    import pandas as pd
    from baltazar_drake.affordances.queries import query_table
    net = affordance_network()
    with pytest.raises(BaltazarError, match=r"rows.csv: column 'Exp' is not a variable"):
        query_table(net, ["Action"], pd.DataFrame({"Shape": ["box"], "Exp": ["1"]}), "rows.csv")
    with pytest.raises(BaltazarError,
                       match=r"rows.csv: column 'Shape', row 2: unknown state 'cube'"):
        query_table(net, ["Action"], pd.DataFrame({"Shape": ["box", "cube"],
                                                   "Size": ["big", "small"]}), "rows.csv")
    with pytest.raises(BaltazarError, match="unknown variable 'Nope'"):
        query_table(net, ["Nope"], pd.DataFrame({"Shape": ["box"]}), "rows.csv")
