"""The uses of affordances (Fig. 5.1) as queries on the network (§5.2.2, §5.5.2).

Predict the effects of an action on an object, recognise an action from its effects, choose
the action and object most likely to give desired effects (the one-step emulation of
Table 5.3 / Fig. 5.12), and tune a controller parameter for a wanted effect (Fig. 5.8b).
Variable names are arguments, defaulting to the chapter's, so any network can be asked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.affordances.inference import Distribution, InferenceEngine
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.variables import Role
from baltazar_drake.errors import BaltazarError

Model = InferenceEngine | BayesNet


def _engine(model: Model) -> InferenceEngine:
    return model if isinstance(model, InferenceEngine) else InferenceEngine(model)


def _merge(*parts: Mapping[str, str] | None) -> dict[str, str]:
    """One evidence dict from several; one variable given two different states is an error."""
    merged: dict[str, str] = {}
    for part in parts:
        for name, state in (part or {}).items():
            if merged.setdefault(name, state) != state:
                raise BaltazarError(f"{name!r} is given two states, {merged[name]!r} and "
                                    f"{state!r}")
    return merged


def predict_effects(engine: Model, action: str | None, features: Mapping[str, str],
                    effects: Sequence[str] | None = None, action_variable: str = "Action",
                    joint: bool = False) -> dict[str, Distribution]:
    """P(E | A = action, F = features): what an action on an object will do.

    Args:
        engine: An InferenceEngine, or a BayesNet (an engine is made for it: pass an
            engine to reuse its compiled queries).
        action: The action's state; None leaves the action unobserved.
        features: The object's features as evidence, variable name -> state name.
        effects: The effect variables to predict. None: the network's effect variables
            that are not in the evidence.
        action_variable: The name of the action variable.
        joint: One joint distribution over all `effects` instead of one per effect.

    Returns:
        A dict effect name -> Distribution; with `joint`, one entry keyed by the effects'
        names joined by ",".

    Raises:
        BaltazarError: No effect variable to predict; a variable given two states; an
            unknown variable or state; evidence of probability zero.
    """
    engine = _engine(engine)
    evidence = _merge(None if action is None else {action_variable: action}, features)
    if effects is None:
        effects = [v.name for v in engine.net.variables
                   if v.role is Role.EFFECT and v.name not in evidence]
        if not effects:
            raise BaltazarError(f"nothing to predict: the network has no effect variable "
                                f"outside the evidence {evidence}")
    if joint:
        return {",".join(effects): engine.query(effects, evidence)}
    return {name: engine.query([name], evidence) for name in effects}


def recognise_action(engine: Model, effects: Mapping[str, str],
                     features: Mapping[str, str] | None = None,
                     action_variable: str = "Action") -> Distribution:
    """P(A | E = effects, F = features): which action produced what was seen (§5.5.2).

    Args:
        engine: An InferenceEngine, or a BayesNet (an engine is made for it: pass an
            engine to reuse its compiled queries).
        effects: The effects seen, variable name -> state name.
        features: The object's features, variable name -> state name; None for none.
        action_variable: The name of the action variable.

    Returns:
        The Distribution over the action variable.

    Raises:
        BaltazarError: A variable given two states; an unknown variable or state;
            evidence of probability zero.
    """
    return _engine(engine).query([action_variable], _merge(features, effects))


@dataclass(frozen=True, eq=False)
class ChoiceResult:
    """P(desired effects | action, object) for each candidate meeting the constraints."""

    objects: tuple[int, ...]       # rows: indices into the candidates given
    actions: tuple[str, ...]       # columns
    probabilities: np.ndarray      # (len(objects), len(actions))
    best_object: int               # index into the candidates given
    best_action: str

    @property
    def best_probability(self) -> float:
        return float(self.probabilities.max())

    def to_dict(self) -> dict[int, dict[str, float]]:
        return {k: dict(zip(self.actions, map(float, row)))
                for k, row in zip(self.objects, self.probabilities)}


def choose_action_object(engine: Model, desired_effects: Mapping[str, str],
                         candidates: Sequence[Mapping[str, str]],
                         actions: Sequence[str] | None = None,
                         feature_constraints: Mapping[str, str] | None = None,
                         action_variable: str = "Action") -> ChoiceResult:
    """One-step emulation (Table 5.3, Fig. 5.12): the action and object most likely to
    reproduce `desired_effects`, among the candidates whose features meet
    `feature_constraints` (e.g. the demonstrated shape, Fig. 5.12d).

    Args:
        engine: An InferenceEngine, or a BayesNet (an engine is made for it: pass an
            engine to reuse its compiled queries).
        desired_effects: The effects to reproduce, variable name -> state name.
        candidates: The objects to choose from, each as its features (variable name ->
            state name).
        actions: The actions to choose from (states of the action variable); None: all.
        feature_constraints: Features a chosen object must have, variable name -> state
            name; None for none.
        action_variable: The name of the action variable.

    Returns:
        A ChoiceResult: P(desired effects | action, object) for each candidate meeting the
        constraints and each action, and the best pair.

    Raises:
        BaltazarError: No desired effects; no candidate meets the constraints; an unknown
            variable or state; evidence of probability zero.
    """
    engine = _engine(engine)
    if not desired_effects:
        raise BaltazarError("no desired effects: say which effect states the choice must reach")
    action_var = engine.variable(action_variable)
    actions = tuple(action_var.states if actions is None else actions)
    action_codes = np.array([action_var.code(a) for a in actions], dtype=np.int64)
    desired = tuple(engine.variable(n).code(s) for n, s in desired_effects.items())
    constraints = dict(feature_constraints or {})
    for name, state in constraints.items():
        engine.variable(name).code(state)
    objects = [k for k, c in enumerate(candidates)
               if all(c.get(n) == s for n, s in constraints.items())]
    if not objects:
        raise BaltazarError(f"no candidate object has the features {constraints}; the "
                            f"candidates are {[dict(c) for c in candidates]}")
    table = np.empty((len(objects), len(actions)))
    for row, k in enumerate(objects):
        features = candidates[k]
        codes = np.column_stack([action_codes] + [
            np.full(len(actions), engine.variable(n).code(s)) for n, s in features.items()])
        effects = engine.query_batch(list(desired_effects), [action_variable, *features], codes)
        table[row] = effects[(slice(None), *desired)]
    best_row, best_col = np.unravel_index(int(np.argmax(table)), table.shape)
    return ChoiceResult(tuple(objects), actions, table, objects[best_row], actions[best_col])


def controller_optimisation(engine: Model, parameter: str = "Height",
                            given: Mapping[str, str] | None = None, over: str = "Size"
                            ) -> dict[str, Distribution]:
    """Fig. 5.8b: for each state s of `over`, P(parameter | given, over = s), the controller
    values most likely to give the effects in `given` (e.g. a long contact: a successful
    grasp). States of `over` of zero probability with `given` are left out; a network
    with Dirichlet-smoothed CPDs gives every state some probability, so a caller that
    knows which states its data had leaves out the others (the controller stage does)."""
    engine = _engine(engine)
    if parameter not in engine.net.names:
        raise BaltazarError(f"the network has no parameter variable {parameter!r} (its "
                            f"variables are {engine.net.names}); learn it from trials that "
                            f"vary {parameter}")
    joint = engine.query([over, parameter], given)   # P(over, parameter | given)
    over_var, parameter_var = joint.variables
    totals = joint.probabilities.sum(axis=1)
    return {state: Distribution((parameter_var,), joint.probabilities[k] / totals[k])
            for k, state in enumerate(over_var.states) if totals[k] > 0}


UNOBSERVED = ("", "?")          # the cells of a table that say "not observed"


def query_table(engine: Model, targets: Sequence[str], frame, source: str = "<table>"
                ) -> list[Distribution]:
    """P(targets | the observed cells of each row of a table), one answer per row.

    Every non-empty cell (neither empty nor "?") of a row is evidence; the targets'
    own columns, when the table has them, are left out, so a table of trials can be
    asked what it already records. Rows with the same observed columns are answered in
    one batch.

    Args:
        engine: The network, or an InferenceEngine on it.
        targets: The target variables (several: their joint distribution).
        frame: A pandas DataFrame of state names, one column per variable (as
            `variables.read_frame` reads a file).
        source: The table's name in error messages (its file).

    Returns:
        One Distribution per row, in row order.

    Raises:
        BaltazarError: A target or column that is not a variable of the network, naming
            it; a cell whose state the variable does not have, naming column and row; a
            row whose evidence has probability zero.
    """
    engine = _engine(engine)
    targets = list(targets)
    target_vars = tuple(engine.variable(t) for t in targets)
    known = set(engine.net.names)
    for column in frame.columns:
        if column not in known:
            raise BaltazarError(f"{source}: column {column!r} is not a variable of the model "
                                f"(its variables are {engine.net.names})")
    columns = [c for c in frame.columns if c not in targets]
    codes = np.full((len(frame), len(columns)), -1, dtype=np.int64)
    for k, column in enumerate(columns):
        variable = engine.variable(column)
        lookup = {s: i for i, s in enumerate(variable.states)}
        for row, cell in enumerate(frame[column].tolist()):
            cell = "" if cell is None or cell != cell else str(cell).strip()
            if cell in UNOBSERVED:
                continue
            if cell not in lookup:
                raise BaltazarError(f"{source}: column {column!r}, row {row + 1}: unknown "
                                    f"state {cell!r}; the states are {list(variable.states)}")
            codes[row, k] = lookup[cell]
    answers: list[Distribution | None] = [None] * len(frame)
    observed = codes >= 0
    patterns, which = np.unique(observed, axis=0, return_inverse=True)
    for p, pattern in enumerate(patterns):
        rows = np.flatnonzero(which.ravel() == p)
        names = [c for c, seen in zip(columns, pattern) if seen]
        try:
            probabilities = engine.query_batch(targets, names, codes[np.ix_(rows, pattern)])
        except BaltazarError as e:
            raise BaltazarError(f"{source}: {e}; rows {[int(r) + 1 for r in rows[:5]]}"
                                " have this evidence pattern") from None
        for r, table in zip(rows, probabilities):
            answers[r] = Distribution(target_vars, table)
    return answers
