"""Interaction games (§5.5.2, Fig. 5.12, Table 5.3): one-step emulation on the affordance
network. The games are declared in `specs/games.yaml`; `emulate` is the game itself, for any
effects and objects."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.affordances.inference import InferenceEngine
from baltazar_drake.affordances.network import BayesNet
from baltazar_drake.affordances.queries import choose_action_object
from baltazar_drake.imitation.taskspec import Names, fail, mapping, parse_aliases, read_spec


@dataclass(frozen=True)
class Emulation:
    """P(seen effects | action, object) for the objects meeting the match, and the choice."""

    objects: tuple[str, ...]       # rows
    actions: tuple[str, ...]       # columns
    probabilities: np.ndarray
    chosen_object: str
    chosen_action: str

    @property
    def probability(self) -> float:
        return float(self.probabilities.max())

    def table(self) -> dict[str, dict[str, float]]:
        return {o: dict(zip(self.actions, map(float, row)))
                for o, row in zip(self.objects, self.probabilities)}


def emulate(engine: InferenceEngine, effects: Mapping[str, str],
            objects: Mapping[str, Mapping[str, str]], match: Mapping[str, str] | None = None,
            action_variable: str = "Action") -> Emulation:
    """The action and object most likely to reproduce `effects`, among the named `objects`
    (network feature values) that also have the features in `match`."""
    names = list(objects)
    choice = choose_action_object(engine, effects, [objects[n] for n in names],
                                  feature_constraints=match, action_variable=action_variable)
    return Emulation(tuple(names[k] for k in choice.objects), choice.actions,
                     choice.probabilities, names[choice.best_object], choice.best_action)


# --------------------------------------------------------------------------- the chapter's games

@dataclass(frozen=True)
class GameDemonstration:
    action: str
    object: Mapping[str, str]
    effects: Mapping[str, str] | None     # as seen; None: the most likely under the network


@dataclass(frozen=True)
class Game:
    name: str
    description: str
    demonstration: str
    objects: tuple[str, ...]
    match: tuple[str, ...]                # features the imitation shares with the demonstration


@dataclass(frozen=True)
class GamesSpec:
    observe: tuple[str, ...]
    demonstrations: Mapping[str, GameDemonstration]
    objects: Mapping[str, Mapping[str, str]]
    games: tuple[Game, ...]
    action_variable: str
    names: Names


def _features(value, source: str, where: str) -> dict[str, str]:
    return {str(k): str(v) for k, v in mapping(value, source, where).items()}


def parse_games_spec(data: Mapping, source: str = "<games>") -> GamesSpec:
    data = mapping(data, source, "the spec")
    known = {"observe", "demonstrations", "objects", "games", "action_variable", "aliases"}
    extra = sorted(set(data) - known)
    if extra:
        fail(source, "top level", f"unknown key(s) {extra}; keys are {sorted(known)}")
    observe = data.get("observe")
    if not isinstance(observe, list) or not observe:
        fail(source, "observe", "must list the effect variables seen in a demonstration")
    demos = {}
    for name, d in mapping(data.get("demonstrations"), source, "demonstrations").items():
        here = f"demonstrations.{name}"
        d = mapping(d, source, here)
        if "action" not in d or "object" not in d or set(d) - {"action", "object", "effects"}:
            fail(source, here, "needs {action: ..., object: {...}} and optionally effects")
        effects = _features(d["effects"], source, f"{here}.effects") if "effects" in d else None
        demos[str(name)] = GameDemonstration(str(d["action"]), _features(d["object"], source, here),
                                         effects)
    objects = {str(k): _features(v, source, f"objects.{k}")
               for k, v in mapping(data.get("objects"), source, "objects").items()}
    games = []
    entries = data.get("games")
    if not isinstance(entries, list) or not entries:
        fail(source, "games", "must be a non-empty list of games")
    for k, g in enumerate(entries):
        here = f"games[{k}]"
        g = mapping(g, source, here)
        if g.get("demonstration") not in demos:
            fail(source, here, f"demonstration {g.get('demonstration')!r} is not one of "
                               f"{sorted(demos)}")
        unknown = [o for o in g.get("objects") or [] if o not in objects]
        if unknown or not g.get("objects"):
            fail(source, here, f"objects must name some of {sorted(objects)} (unknown: {unknown})")
        match = tuple(g.get("match") or ())
        missing = [f for f in match if f not in demos[g["demonstration"]].object]
        if missing:
            fail(source, here, f"match {missing}: the demonstrated object has no such feature")
        games.append(Game(str(g.get("name", f"game {k + 1}")), str(g.get("description", "")),
                          g["demonstration"], tuple(g["objects"]), match))
    return GamesSpec(tuple(observe), demos, objects, tuple(games),
                     str(data.get("action_variable", "Action")),
                     Names(parse_aliases(data.get("aliases"), source), source))


def load_games_spec(name_or_path: str | Path = "games") -> GamesSpec:
    return parse_games_spec(*read_spec(name_or_path))


def seen_effects(engine: InferenceEngine, spec: GamesSpec, demo: GameDemonstration
                 ) -> dict[str, str]:
    """What the robot sees of a demonstration, in the network's names."""
    net = engine.net
    if demo.effects is not None:
        return spec.names.evidence(net, demo.effects)
    observe = [spec.names.variable(net, v) for v in spec.observe]
    evidence = spec.names.evidence(net, {**demo.object, spec.action_variable: demo.action})
    return dict(zip(observe, engine.query(observe, evidence).argmax()))


def interaction_games(net: BayesNet, spec: GamesSpec | None = None) -> list[dict]:
    """Every game of the spec (default: the chapter's four): the demonstration, the effects
    seen, P(effects | action, object) per candidate, and the robot's choice."""
    spec = load_games_spec() if spec is None else spec
    engine = InferenceEngine(net)
    action_variable = spec.names.variable(net, spec.action_variable)
    out = []
    for game in spec.games:
        demo = spec.demonstrations[game.demonstration]
        effects = seen_effects(engine, spec, demo)
        objects = {o: spec.names.evidence(net, spec.objects[o]) for o in game.objects}
        match = spec.names.evidence(net, {f: demo.object[f] for f in game.match})
        result = emulate(engine, effects, objects, match, action_variable)
        out.append({
            "name": game.name, "description": game.description,
            "demonstration": {"action": demo.action, "object": dict(demo.object)},
            "effects": effects, "match": match, "table": result.table(),
            "choice": {"object": result.chosen_object, "action": result.chosen_action,
                       "probability": result.probability},
        })
    return out


def format_games(results: Sequence[dict]) -> str:
    """The games as text: per game, the table of probabilities per object and action."""
    blocks = []
    for r in results:
        demo = r["demonstration"]
        seen = ", ".join(f"{k}={v}" for k, v in r["effects"].items())
        lines = [f"{r['name']}: {r['description']}",
                 f"  demonstration: {demo['action']} on {demo['object']}; seen: {seen}"
                 + (f"; matching {r['match']}" if r["match"] else "")]
        actions = list(next(iter(r["table"].values())))
        lines.append("  " + f"{'object':<20}" + "".join(f"{a:>8}" for a in actions))
        for obj, row in r["table"].items():
            lines.append("  " + f"{obj:<20}" + "".join(f"{row[a]:8.2f}" for a in actions))
        c = r["choice"]
        lines.append(f"  -> {c['action']} the {c['object']} (p = {c['probability']:.2f})")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)

