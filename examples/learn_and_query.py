"""Learn the affordance network from a trial table and ask it what the chapter asks (§5.2.2).

    .venv/bin/python examples/learn_and_query.py ../shared/data/baltazar-affdata.tsv

Prediction: what happens if Baltazar taps a small ball? Recognition: which action made
the object move fast while the hand was slow? Planning: which action and object most
likely make an object, of those at hand, move fast? `learn` is what `baltazar learn` runs.
"""

import argparse
from pathlib import Path

from baltazar_drake import (LearnSettings, choose_action_object, learn, load_table,
                            predict_effects, recognise_action)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", nargs="?", default="../shared/data/baltazar-affdata.tsv")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/model.json", help="the model file written")
    args = parser.parse_args()

    data = load_table(args.table)       # the catalogue's roots: Action, Color, Shape, Size
    model = learn(data, LearnSettings(seed=args.seed))
    print(f"learned from {data.n_rows} trials ({model.posterior.method}); structure:")
    for parent, child in model.structure_edges():
        print(f"  {parent} -> {child}")

    print("\nprediction: P(effect | Action=tap, Shape=circle, Size=small)")
    for effect, distribution in predict_effects(
            model.network, "tap", {"Shape": "circle", "Size": "small"}).items():
        print(f"  {effect:<11}", _states(distribution.to_dict()))

    recognised = recognise_action(model.network, {"ObjVel": "fast", "HandVel": "slow"})
    print("\nrecognition: P(Action | ObjVel=fast, HandVel=slow) =",
          _states(recognised.to_dict()))

    objects = [{"Shape": "circle", "Size": "small"}, {"Shape": "box", "Size": "big"}]
    choice = choose_action_object(model.network, {"ObjVel": "fast"}, objects)
    best = objects[choice.best_object]
    print(f"\nplanning: to make an object move fast, {choice.best_action} the "
          f"{best['Size']} {best['Shape']} (P = {choice.best_probability:.2f})")

    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    model.save(args.out)
    print("\nmodel written to", args.out, "(baltazar query", args.out, "--target ...)")


def _states(distribution: dict) -> str:
    return ", ".join(f"{state} {p:.2f}" for state, p in distribution.items())


if __name__ == "__main__":
    main()
