"""AffordanceNetworkSystem: a learned affordance network in the loop (§5.2.2, §5.5.2).

The block holds a learned network and the discretizer that made its states, and answers
the three uses of affordances of Fig. 5.1 on what the robot perceives: recognise an action
from its effects, predict the effects of an action on an object, and choose the object and
action most likely to give wanted effects (one-step emulation, Table 5.3).
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.model import AffordanceModel
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.queries import (choose_action_object, predict_effects,
                                                recognise_action)
from baltazar_drake.affordances.state_coder import StateCoder, object_values
from baltazar_drake.affordances.variables import Role, catalogue_entry
from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES
from baltazar_drake.perception.effects import EFFECT_NAMES
from systems.primitives import ACTIONS, STOP

NO_CHOICE = ()     # "best_choice" when there is nothing to choose (falsy, unlike a choice)


class AffordanceNetworkSystem(LeafSystem):
    """Recognise, predict and choose on a learned affordance network. No state: outputs
    are computed on demand from the inputs (the InferenceEngine's cache is memoisation).

    Objects and goals are "values": raw columns with numbers or variables with states
    (coded by `StateCoder`); a `PerceivedObject` stands for its descriptors.
    Inputs (all optional: unconnected is "not given")
      "object_features"    (abstract) a PerceivedObject, values, or perception's tuple
                           (then the one "target_id" names, or the only one)
      "object_descriptors" 22  DESCRIPTOR_NAMES order (FeatureRecorder's "features"),
                           read when "object_features" gives no object; NaN unobserved
      "target_id" 1        the track id that picks the object out of a tuple
      "effects" 4          raw EFFECT_NAMES (the EffectMonitor's); NaN unobserved
      "commanded_action" 1 a primitives action id; stop, NaN or unknown: no action
      "commanded_height" 1 λ (m), evidence on Height when the network has it
      "goal_effects"       (abstract) values of wanted effects, and optionally features
                           the chosen object must have (Fig. 5.12d); empty: no choice
      "candidates"         (abstract) a sequence of candidate objects; empty: no choice
    Outputs
      "action_posterior"   P(Action | observed effects, features), `action_states` order
      "recognised_action" 1  the primitives id of the most probable action
      "effect_prediction"  (abstract) effect -> Distribution, `queries.predict_effects`
      "best_choice"        (abstract) `queries.ChoiceResult`, or `NO_CHOICE` (an empty
                           tuple: newer Drakes' Value[object] refuses None)
    Evidence of probability zero in the network is a BaltazarError.

    Args:
        model: the learned AffordanceModel, or a bare BayesNet (no discretizer of its own).
        discretizer: a Discretizer or its JSON, to code raw values into states; None:
            the model's own (with a bare BayesNet, values must then be states).
        action_variable: the network's action variable.
        features: the feature variables objects are coded into; None: the network's
            FEATURE variables.
        effects: the effect variables; None: the network's EFFECT variables.
        parameter: the controller parameter "commanded_height" is evidence on; skipped
            when the network (or the discretizer's grid) does not have it.
        effect_columns: the raw column of each entry of the "effects" vector.
        observed_effects: the effect variables recognition may use; None: all `effects`.
        action_ids: network action state -> primitives id; None: ACTIONS.
    """

    def __init__(self, model: AffordanceModel | BayesNet, discretizer=None, *,
                 action_variable: str = "Action", features: Sequence[str] | None = None,
                 effects: Sequence[str] | None = None, parameter: str | None = "Height",
                 effect_columns: Sequence[str] = EFFECT_NAMES,
                 observed_effects: Sequence[str] | None = None,
                 action_ids: Mapping[str, int] | None = None):
        LeafSystem.__init__(self)
        if isinstance(model, AffordanceModel):
            net, own = model.network, model.discretizer
        elif isinstance(model, BayesNet):
            net, own = model, None
        else:
            raise BaltazarError(f"AffordanceNetworkSystem needs an AffordanceModel or a "
                                f"BayesNet, not {type(model).__name__}")
        self._net = net
        self._engine = InferenceEngine(net)
        name = "AffordanceNetworkSystem"
        for n in (action_variable, *(features or ()), *(effects or ())):
            if n not in net.names:
                raise BaltazarError(f"{name}: the network has no variable {n!r}; its "
                                    f"variables are {net.names}")
        self._action_variable = action_variable
        self._action = net.variables[net.index(action_variable)]
        self._features = tuple(features if features is not None else
                               [v.name for v in net.variables if v.role is Role.FEATURE])
        self._effects = tuple(effects if effects is not None else
                              [v.name for v in net.variables if v.role is Role.EFFECT])
        if not self._effects:
            raise BaltazarError(f"{name}: the network has no effect variable (roles: "
                                f"{[(v.name, v.role.value) for v in net.variables]})")
        self._parameter = parameter if parameter in net.names else None
        observed = tuple(self._effects if observed_effects is None else observed_effects)
        bad = [e for e in observed if e not in self._effects]
        if bad:
            raise BaltazarError(f"{name}: observed_effects {bad} are not among the effect "
                                f"variables {list(self._effects)}")
        coded = (*self._features, *self._effects,
                 *((self._parameter,) if self._parameter else ()))
        self._coder = StateCoder(
            discretizer if discretizer is not None else own, coded,
            {n: net.variables[net.index(n)].states for n in coded}, name)
        if self._parameter and not self._coder.columns(self._parameter):
            self._parameter = None            # no grid to code λ with
        # The "effects" vector: entry k is raw column effect_columns[k].
        self._effect_columns = tuple(effect_columns)
        self._effect_entries = []             # (effect variable, entry of the vector)
        for e in observed:
            columns = self._coder.columns(e)
            if not columns:
                entry = catalogue_entry(e)
                columns = entry.raw_columns if entry else ()
            if len(columns) == 1 and columns[0] in self._effect_columns:
                self._effect_entries.append((e, self._effect_columns.index(columns[0])))
        ids = dict(ACTIONS if action_ids is None else action_ids)
        missing = [s for s in self._action.states if s not in ids]
        if missing:
            raise BaltazarError(f"{name}: no primitives id for action state(s) {missing}; "
                                f"pass action_ids (the ids are {ACTIONS})")
        self._action_ids = {s: int(ids[s]) for s in self._action.states}
        self._id_actions = {i: s for s, i in self._action_ids.items()}

        # ---------------------------------------------------------------- ports
        self._object_port = self.DeclareAbstractInputPort("object_features", Value[object](()))
        self._descriptor_port = self.DeclareVectorInputPort("object_descriptors",
                                                            len(DESCRIPTOR_NAMES))
        self._target_port = self.DeclareVectorInputPort("target_id", 1)
        self._effects_port = self.DeclareVectorInputPort("effects", len(self._effect_columns))
        self._action_port = self.DeclareVectorInputPort("commanded_action", 1)
        self._height_port = self.DeclareVectorInputPort("commanded_height", 1)
        self._goal_port = self.DeclareAbstractInputPort("goal_effects", Value[object]({}))
        self._candidates_port = self.DeclareAbstractInputPort("candidates", Value[object](()))

        def tickets(*ports):
            return {self.input_port_ticket(p.get_index()) for p in ports}

        object_ports = (self._object_port, self._descriptor_port, self._target_port)
        recognition = tickets(*object_ports, self._effects_port)
        self._posterior_port = self.DeclareVectorOutputPort(
            "action_posterior", self._action.cardinality, self._calc_posterior,
            prerequisites_of_calc=recognition)
        self.DeclareVectorOutputPort("recognised_action", 1, self._calc_recognised,
                                     prerequisites_of_calc=recognition)
        self.DeclareAbstractOutputPort(
            "effect_prediction", lambda: Value[object]({}), self._calc_prediction,
            prerequisites_of_calc=tickets(*object_ports, self._action_port, self._height_port))
        self.DeclareAbstractOutputPort(
            "best_choice", lambda: Value[object](NO_CHOICE), self._calc_choice,
            prerequisites_of_calc=tickets(self._goal_port, self._candidates_port))

    # ------------------------------------------------------------------ properties
    @property
    def engine(self) -> InferenceEngine:
        return self._engine

    @property
    def action_states(self) -> tuple[str, ...]:
        """The entries of "action_posterior"."""
        return self._action.states

    @property
    def action_ids(self) -> dict[str, int]:
        return dict(self._action_ids)

    @property
    def feature_names(self) -> tuple[str, ...]:
        return self._features

    @property
    def effect_names(self) -> tuple[str, ...]:
        return self._effects

    @property
    def coder(self) -> StateCoder:
        return self._coder

    # ------------------------------------------------------------------ reading inputs
    def object_states(self, context) -> dict[str, str]:
        """The feature states of the perceived object at the inputs.

        Args:
            context: a context of this system.

        Returns:
            Feature variable -> state, only the observed ones.
        """
        return self._coder.code(self._object_values(context), self._features)

    def effect_states(self, context) -> dict[str, str]:
        """The observed effect states of the "effects" input.

        Args:
            context: a context of this system.

        Returns:
            Effect variable -> state; NaN entries are left out, and all of them when
            the input is not connected.
        """
        if not self._effects_port.HasValue(context):
            return {}
        raw = np.asarray(self._effects_port.Eval(context), float)
        values = {}
        for name, k in self._effect_entries:
            if math.isfinite(raw[k]):
                values[self._effect_columns[k]] = float(raw[k])
        return self._coder.code(values, [e for e, _ in self._effect_entries])

    def commanded_action(self, context) -> str | None:
        """The network action state of the "commanded_action" input.

        Args:
            context: a context of this system.

        Returns:
            The action state, or None for stop, NaN, an unknown id or no input.
        """
        if not self._action_port.HasValue(context):
            return None
        value = float(self._action_port.Eval(context)[0])
        if not math.isfinite(value) or int(round(value)) == STOP:
            return None
        return self._id_actions.get(int(round(value)))

    def _object_values(self, context) -> Mapping:
        obj = self._object_port.Eval(context) if self._object_port.HasValue(context) else ()
        if isinstance(obj, (tuple, list)):
            obj = self._pick(obj, context)
        if obj is not None:
            return object_values(obj, "object_features input")
        if self._descriptor_port.HasValue(context):
            return object_values(np.asarray(self._descriptor_port.Eval(context), float))
        return {}

    def _pick(self, objects, context):
        """The object of a perception tuple that "target_id" names (or the only one)."""
        target = -1
        if self._target_port.HasValue(context):
            value = float(self._target_port.Eval(context)[0])
            target = int(round(value)) if math.isfinite(value) else -1
        if target >= 0:
            return next((o for o in objects if getattr(o, "track_id", None) == target), None)
        return objects[0] if len(objects) == 1 else None

    def _query(self, what: str, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except BaltazarError as e:
            raise BaltazarError(f"AffordanceNetworkSystem ({what}): {e}") from None

    # ------------------------------------------------------------------ outputs
    def _calc_posterior(self, context, output):
        features = self.object_states(context)
        effects = self.effect_states(context)
        dist = self._query("recognition", recognise_action, self._engine, effects, features,
                           self._action_variable)
        output.SetFromVector(dist.probabilities)

    def _calc_recognised(self, context, output):
        posterior = self._posterior_port.Eval(context)
        output.SetAtIndex(0, float(self._action_ids[self._action.states[int(np.argmax(
            posterior))]]))

    def _calc_prediction(self, context, output):
        evidence = self.object_states(context)
        if self._parameter and self._height_port.HasValue(context):
            lam = float(self._height_port.Eval(context)[0])
            if math.isfinite(lam):
                column = self._coder.columns(self._parameter)[0]
                evidence.update(self._coder.code({column: lam}, [self._parameter]))
        output.set_value(self._query("prediction", predict_effects, self._engine,
                                     self.commanded_action(context), evidence,
                                     list(self._effects), self._action_variable))

    def _calc_choice(self, context, output):
        goal = self._goal_port.Eval(context) if self._goal_port.HasValue(context) else {}
        candidates = (self._candidates_port.Eval(context)
                      if self._candidates_port.HasValue(context) else ())
        output.set_value(self.choose(goal, candidates))

    def choose(self, goal, candidates):
        """The "best_choice" for a goal and candidates.

        Args:
            goal: raw values or states of the wanted effects, and optionally of features
                the chosen object must have.
            candidates: the candidate objects (PerceivedObjects or values).

        Returns:
            The `queries.ChoiceResult`, or `NO_CHOICE` when there is no choice to make (no
            goal effects, no candidates, or none meets the feature constraints).
        """
        if not goal or candidates is None or len(candidates) == 0:
            return NO_CHOICE
        if not isinstance(goal, Mapping):
            raise BaltazarError(f"AffordanceNetworkSystem: goal_effects must be a mapping of "
                                f"effect (and feature) values, not {type(goal).__name__}")
        unknown = sorted(set(goal) - self._coder.known_keys())
        if unknown:
            raise BaltazarError(f"AffordanceNetworkSystem: goal_effects names {unknown}, which "
                                f"are neither variables {list(self._coder.names)} nor their "
                                "raw columns")
        desired = self._coder.code(goal, self._effects)
        if not desired:
            return NO_CHOICE
        constraints = self._coder.code(goal, self._features)
        objects = [self._coder.code(object_values(c, "candidate"), self._features)
                   for c in candidates]
        if not any(all(o.get(n) == s for n, s in constraints.items()) for o in objects):
            return NO_CHOICE
        return self._query("choice", choose_action_object, self._engine, desired, objects,
                           feature_constraints=constraints,
                           action_variable=self._action_variable)
