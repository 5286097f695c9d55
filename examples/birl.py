"""Bayesian inverse reinforcement learning (§5.3.2): the task behind a demonstration.

    .venv/bin/python examples/birl.py

First the chapter's recycling game: its MDP is built from the affordances learned from the
real trials (what an action does to each kind of object), the demonstration shows a few
states, and BIRL generalises to the states it did not show. Then your own MDP: a corridor
of five cells where the demonstrator walks right, shown in three of them.
"""

import argparse

import numpy as np

from baltazar_drake import (MDP, Demonstration, birl, build_task_mdp, learn, load_table,
                            load_task_spec)


def recycling(table: str, seed: int) -> None:
    model = learn(load_table(table))
    mdp = build_task_mdp(load_task_spec("recycling"), model.network)
    # Slots "left|right"; grasp boxes (Gr), tap small balls (Tp), touch big balls (Tc),
    # left (L) or right (R).
    demo = Demonstration.from_pairs(mdp, [
        ("empty|box", "GrR"), ("box|empty", "GrL"), ("empty|small_ball", "TpR"),
        ("small_ball|empty", "TpL"), ("big_ball|empty", "TcL"), ("box|small_ball", "GrL")])
    result = birl(mdp, demo, seed=seed)
    print(f"recycling game: {len(demo)} pairs shown, the policy learned for all "
          f"{mdp.n_states} states")
    print(result.format(mdp))


def corridor(seed: int) -> None:
    cells = ("c0", "c1", "c2", "c3", "c4")
    transitions = np.zeros((5, 2, 5))
    for x in range(5):
        transitions[x, 0, max(x - 1, 0)] = 1.0          # left
        transitions[x, 1, min(x + 1, 4)] = 1.0          # right
    mdp = MDP(cells, ("left", "right"), transitions, gamma=0.9)
    shown = [("c0", "right"), ("c1", "right"), ("c4", "right")]       # c2, c3 not shown
    result = birl(mdp, Demonstration.from_pairs(mdp, shown), seed=seed)
    print("\ncorridor, learned policy:", mdp.named_policy(result.mean_policy))
    print("reward learned:", ", ".join(f"{c} {r:.2f}" for c, r in zip(cells, result.mean_reward)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", nargs="?", default="../shared/data/baltazar-affdata.tsv")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    recycling(args.table, args.seed)
    corridor(args.seed)


if __name__ == "__main__":
    main()
