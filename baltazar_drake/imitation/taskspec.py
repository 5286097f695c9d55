"""Task specs: a task's state space and dynamics, declared in YAML and filled in from an
affordance network (§5.3.3, Fig. 5.14).

A task has slots, each holding nothing (`empty`) or one object of a declared type; an object
type is a set of affordance-network feature values ({Shape: ball, Size: big}). A state names
the content of every slot, joined by `|` in slot order, plus one `invalid` state for actions
that do not succeed (§5.5.3). An MDP action is a network action applied to one slot.

The outcome of a network action on a slot content is an ordered list of rules
`{when: {Effect: state or [states], ...}, to: target}`: the network gives the joint
distribution of the effects named, P(E | A = action, object features), and each effect
configuration goes to the first rule it satisfies (a rule without `when` takes everything left);
what no rule takes leaves the slot as it was. A target is `empty`, an object type (the object
changes), `stay` or `invalid`. The other slots do not change: the affordances describe one
action on one object, so interactions between slots are not in the model (the spec says which).

States in which every slot is empty (the task is done) and `invalid` are absorbing: every
action leaves them unchanged.

Names: the spec uses the catalogue's variable names and its own state names; `aliases` maps a
spec state to the names other data sources use (a ball is `circle` in baltazar-affdata.tsv),
tried in turn against the network's states.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Mapping, NoReturn, Sequence

import numpy as np
import yaml

from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.variables import catalogue_entry
from baltazar_drake.errors import BaltazarError
from baltazar_drake.imitation.mdp import MDP

EMPTY = "empty"
INVALID = "invalid"
STAY = "stay"
SLOT_SEPARATOR = "|"


@dataclass(frozen=True)
class Rule:
    when: tuple[tuple[str, tuple[str, ...]], ...]   # (effect variable, accepted states) pairs
    to: str


@dataclass(frozen=True)
class TaskSpec:
    name: str
    slots: tuple[str, ...]
    objects: Mapping[str, Mapping[str, str]]               # type -> {feature: state}
    actions: Mapping[str, tuple[str, str]]                 # MDP action -> (network action, slot)
    outcomes: Mapping[str, Mapping[str, tuple[Rule, ...]]]  # content -> network action -> rules
    gamma: float
    action_variable: str = "Action"
    aliases: Mapping[str, Mapping[str, tuple[str, ...]]] = field(default_factory=dict)
    not_captured: str = ""
    source: str = "<memory>"

    @property
    def contents(self) -> tuple[str, ...]:
        return (EMPTY, *self.objects)

    @property
    def states(self) -> tuple[str, ...]:
        combos = itertools.product(self.contents, repeat=len(self.slots))
        return tuple(SLOT_SEPARATOR.join(c) for c in combos) + (INVALID,)

    @property
    def names(self) -> "Names":
        return Names(self.aliases, self.source)

    @property
    def cleared_state(self) -> str:
        return SLOT_SEPARATOR.join([EMPTY] * len(self.slots))


# --------------------------------------------------------------------------- loading

def fail(source: str, where: str, message: str) -> NoReturn:
    raise BaltazarError(f"{source}: {where}: {message}")


def mapping(value, source: str, where: str) -> Mapping:
    """`value` if it is a non-empty mapping, else an error naming where it is in the spec."""
    if not isinstance(value, Mapping) or not value:
        fail(source, where, f"must be a non-empty mapping, not {value!r}")
    return value


def _rules(value, source: str, where: str, targets: set[str]) -> tuple[Rule, ...]:
    if isinstance(value, str):
        value = [{"to": value}]
    if not isinstance(value, list) or not value:
        fail(source, where, "must be a target name or a non-empty list of rules "
                             "{when: {...}, to: target}")
    rules = []
    for k, item in enumerate(value):
        here = f"{where}, rule {k + 1}"
        if not isinstance(item, Mapping) or "to" not in item or set(item) - {"when", "to"}:
            fail(source, here, f"a rule is {{when: {{Effect: state}}, to: target}}, not {item!r}")
        if item["to"] not in targets:
            fail(source, here, f"unknown target {item['to']!r}; targets are {sorted(targets)}")
        when = []
        conditions = mapping(item["when"], source, f"{here}, when") if "when" in item else {}
        for var, states in conditions.items():
            states = [states] if isinstance(states, str) else states
            if not isinstance(states, list) or not all(isinstance(s, str) for s in states):
                fail(source, here, f"the states of {var!r} must be a name or a list of names")
            when.append((str(var), tuple(states)))
        rules.append(Rule(tuple(when), item["to"]))
    return tuple(rules)


def parse_task_spec(data: Mapping, source: str = "<spec>") -> TaskSpec:
    """A TaskSpec from the YAML's mapping, checked for completeness: every content has an
    outcome for every network action the task uses."""
    known = {"name", "slots", "objects", "actions", "outcomes", "gamma", "action_variable",
             "aliases", "not_captured", "description"}
    data = mapping(data, source, "the spec")
    extra = sorted(set(data) - known)
    if extra:
        fail(source, "top level", f"unknown key(s) {extra}; keys are {sorted(known)}")
    for key in ("name", "slots", "objects", "actions", "outcomes", "gamma"):
        if key not in data:
            fail(source, "top level", f"missing key {key!r}")
    slots = data["slots"]
    if not isinstance(slots, list) or not slots or len(set(slots)) != len(slots):
        fail(source, "slots", f"must be a list of distinct slot names, not {slots!r}")
    objects = {}
    for name, features in mapping(data["objects"], source, "objects").items():
        if name in (EMPTY, INVALID, STAY) or SLOT_SEPARATOR in str(name):
            fail(source, f"objects.{name}", f"an object type cannot be named {EMPTY!r}, "
                                             f"{INVALID!r}, {STAY!r} or contain {SLOT_SEPARATOR!r}")
        objects[str(name)] = {str(k): str(v) for k, v in
                              mapping(features, source, f"objects.{name}").items()}
    actions = {}
    for name, entry in mapping(data["actions"], source, "actions").items():
        entry = mapping(entry, source, f"actions.{name}")
        if set(entry) != {"action", "slot"} or entry["slot"] not in slots:
            fail(source, f"actions.{name}", f"needs {{action: network action, slot: one of "
                                             f"{slots}}}, not {dict(entry)!r}")
        actions[str(name)] = (str(entry["action"]), str(entry["slot"]))
    contents = (EMPTY, *objects)
    targets = {EMPTY, INVALID, STAY, *objects}
    net_actions = sorted({a for a, _ in actions.values()})
    outcomes = {}
    table = mapping(data["outcomes"], source, "outcomes")
    for content in contents:
        per_action = mapping(table.get(content), source, f"outcomes.{content}")
        missing = [a for a in net_actions if a not in per_action]
        if missing:
            fail(source, f"outcomes.{content}", f"no outcome for action(s) {missing}")
        outcomes[content] = {a: _rules(per_action[a], source, f"outcomes.{content}.{a}", targets)
                             for a in net_actions}
    unknown = sorted(set(table) - set(contents))
    if unknown:
        fail(source, "outcomes", f"unknown content(s) {unknown}; contents are {list(contents)}")
    gamma = data["gamma"]
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0 <= gamma < 1:
        fail(source, "gamma", f"{gamma!r} must be a number in [0, 1)")
    aliases = parse_aliases(data.get("aliases"), source)
    return TaskSpec(str(data["name"]), tuple(map(str, slots)), objects, actions, outcomes,
                    float(gamma), str(data.get("action_variable", "Action")), aliases,
                    str(data.get("not_captured", "")).strip(), source)


def read_spec(name_or_path: str | Path) -> tuple[Mapping, str]:
    """The YAML mapping of a packaged spec by name (`recycling`) or of a file by path, and a
    name for it in messages."""
    path = Path(name_or_path)
    if path.suffix.lower() in (".yaml", ".yml") or path.is_file():
        if not path.is_file():
            raise BaltazarError(f"{path}: no such file")
        text, source = path.read_text(), str(path)
    else:
        packaged = resources.files("baltazar_drake.imitation") / "specs" / f"{name_or_path}.yaml"
        if not packaged.is_file():
            raise BaltazarError(f"no spec named {str(name_or_path)!r}; packaged specs are "
                                f"{packaged_specs()}")
        text, source = packaged.read_text(), f"spec {name_or_path}"
    try:
        return yaml.safe_load(text), source
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise BaltazarError(f"{source}: not valid YAML{where}: {problem}") from None


def load_task_spec(name_or_path: str | Path = "recycling") -> TaskSpec:
    """A task spec, packaged or from a YAML file, parsed and checked for completeness.

    Args:
        name_or_path: A packaged spec's name (`packaged_specs()`), or the path of a YAML
            file (a `.yaml` or `.yml` suffix, or an existing file). The default is the
            recycling game (§5.5.3).

    Returns:
        The TaskSpec.

    Raises:
        BaltazarError: No such file or packaged spec; not valid YAML; a key missing,
            unknown or malformed; a content without an outcome for a network action the
            task uses.
    """
    return parse_task_spec(*read_spec(name_or_path))


def packaged_specs() -> list[str]:
    folder = resources.files("baltazar_drake.imitation") / "specs"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


# --------------------------------------------------------------------------- names in a network

@dataclass(frozen=True)
class Names:
    """A spec's variable and state names resolved against a network: catalogue aliases for
    variables (`Sh` for `Shape`), the spec's own aliases for states (`circle` for `ball`)."""

    aliases: Mapping[str, Mapping[str, tuple[str, ...]]]
    source: str

    def variable(self, net: BayesNet, name: str) -> str:
        entry = catalogue_entry(name)
        for candidate in (name, *((entry.name, *entry.aliases) if entry else ())):
            if candidate in net.names:
                return candidate
        raise BaltazarError(f"{self.source}: variable {name!r} is not in the affordance network "
                            f"(its variables are {net.names})")

    def state(self, net: BayesNet, variable: str, state: str) -> str:
        states = net.variables[net.index(self.variable(net, variable))].states
        for candidate in (state, *self.aliases.get(variable, {}).get(state, ())):
            if candidate in states:
                return candidate
        raise BaltazarError(f"{self.source}: state {state!r} of {variable!r} is not in the "
                            f"affordance network (its states are {list(states)}; add an alias "
                            "to the spec)")

    def accepted(self, net: BayesNet, variable: str, states: Sequence[str]) -> list[str]:
        """The network's names of a condition's accepted states. Of a list, those the
        network has (X-means may find fewer classes than Table 5.2 names, e.g. no
        'medium'); at least one must be there."""
        found, missing = [], None
        for state in states:
            try:
                found.append(self.state(net, variable, state))
            except BaltazarError as e:
                missing = e
        if not found:
            raise missing
        return found

    def evidence(self, net: BayesNet, features: Mapping[str, str]) -> dict[str, str]:
        return {self.variable(net, v): self.state(net, v, s) for v, s in features.items()}


def parse_aliases(value, source: str) -> dict[str, dict[str, tuple[str, ...]]]:
    """`{Shape: {ball: [circle]}}`: per variable, spec state -> the names to try instead."""
    out: dict[str, dict[str, tuple[str, ...]]] = {}
    for var, table in (mapping(value, source, "aliases") if value else {}).items():
        out[str(var)] = {}
        for state, names in mapping(table, source, f"aliases.{var}").items():
            names = [names] if isinstance(names, str) else names
            if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                fail(source, f"aliases.{var}.{state}", "must be a name or a list of names")
            out[str(var)][str(state)] = tuple(names)
    return out


# --------------------------------------------------------------------------- the transition model

def slot_outcomes(spec: TaskSpec, net: BayesNet, engine: InferenceEngine, content: str,
                  action: str, parameters: Mapping[str, str] | None = None) -> dict[str, float]:
    """P(slot content after `action` | content, the action's `parameters`): target ->
    probability, `stay` resolved."""
    names = spec.names
    rules = spec.outcomes[content][action]
    features = {} if content == EMPTY else spec.objects[content]
    evidence = names.evidence(net, {**features, **(parameters or {}),
                                    spec.action_variable: action})
    effects = list(dict.fromkeys(v for r in rules for v, _ in r.when))
    variables = [net.variables[net.index(names.variable(net, v))] for v in effects]
    observed = [v.name for v in variables if v.name in evidence]
    if observed:
        raise BaltazarError(f"{spec.source}: outcomes.{content}.{action}: the condition on "
                            f"{observed} names a feature or the action, not an effect")
    probs = (engine.query([v.name for v in variables], evidence=evidence).probabilities
             if effects else np.ones(()))
    left = np.ones(probs.shape, dtype=bool)
    result: dict[str, float] = {}
    for rule in rules:
        match = left.copy()
        for var, accepted in rule.when:
            axis = effects.index(var)
            codes = [variables[axis].code(s) for s in names.accepted(net, var, accepted)]
            shape = [1] * probs.ndim
            shape[axis] = -1
            match &= np.isin(np.arange(variables[axis].cardinality), codes).reshape(shape)
        target = content if rule.to == STAY else rule.to
        result[target] = result.get(target, 0.0) + float(probs[match].sum())
        left &= ~match
    if left.any():
        result[content] = result.get(content, 0.0) + float(probs[left].sum())
    return result


def build_task_mdp(spec: TaskSpec, net: BayesNet,
                   parameters: Mapping[tuple[str, str], Mapping[str, str]] | None = None
                   ) -> MDP:
    """The task's MDP, with the transition probabilities queried from the affordance network.

    The states are the slot contents joined by "|", plus "invalid"; the actions are the
    spec's. The state with every slot empty and "invalid" are absorbing.

    Args:
        spec: The task spec (`load_task_spec`).
        net: The affordance network; the spec's names are resolved against it (catalogue
            aliases for variables, the spec's aliases for states).
        parameters: (network action, object type) -> the free parameters that action is
            performed with on that object, e.g. {("grasp", "box"): {"Height": "h1"}} for a
            grasp at the height the controller optimisation chose (Fig. 5.8b). Pairs not
            listed (and None) are averaged over the parameters as the exploration drew them.

    Returns:
        The MDP, with the spec's discount.

    Raises:
        BaltazarError: A `parameters` key that is not an (action, object type) pair of the
            task; a variable or state of the spec that the network lacks; an outcome
            condition on a feature or the action rather than an effect.
    """
    parameters = dict(parameters or {})
    net_actions = {a for a, _ in spec.actions.values()}
    unknown = [k for k in parameters if not (isinstance(k, tuple) and len(k) == 2
                                             and k[0] in net_actions and k[1] in spec.objects)]
    if unknown:
        raise BaltazarError(f"{spec.source}: parameters for {unknown[0]!r}: the keys are "
                            f"(action, object type) pairs of the task, actions "
                            f"{sorted(net_actions)}, object types {sorted(spec.objects)}")
    engine = InferenceEngine(net)
    states = spec.states
    index = {s: k for k, s in enumerate(states)}
    outcome = {(c, a): slot_outcomes(spec, net, engine, c, a, parameters.get((a, c)))
               for c in spec.contents for a in net_actions}
    p = np.zeros((len(states), len(spec.actions), len(states)))
    for s, state in enumerate(states):
        if state in (spec.cleared_state, INVALID):      # absorbing
            p[s, :, s] = 1.0
            continue
        contents = state.split(SLOT_SEPARATOR)
        for k, (net_action, slot) in enumerate(spec.actions.values()):
            j = spec.slots.index(slot)
            for target, prob in outcome[contents[j], net_action].items():
                after = INVALID if target == INVALID else SLOT_SEPARATOR.join(
                    contents[:j] + [target] + contents[j + 1:])
                p[s, k, index[after]] += prob
    return MDP(states, tuple(spec.actions), p, spec.gamma,
               source=f"{spec.source} on the affordance network")
