"""Finite MDPs (§5.3.1): the MDP file, demonstrations, and dynamic programming for V_r, Q_r, π_r.

The reward is a function of the state, r: X -> R, as in the chapter, so that
Q_r(x, a) = r(x) + γ Σ_z P_a(x, z) V_r(z)  (eq. 5.5). Transitions are held as one (S, A, S)
array, `P[x, a, z] = P_a(x, z)`, so that every backup is one matrix product over all states and
actions. A terminal state ends the process: its value is its reward, V(x) = r(x), whatever its
row of P says (the file still needs a row-stochastic row; a self-loop is the usual choice).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.affordances.variables import read_frame
from baltazar_drake.errors import BaltazarError, repeated
from baltazar_drake.files import atomic_open, write_text_atomically
from baltazar_drake.jsonfile import read_json

ROW_SUM_TOLERANCE = 1e-6
# Q-values closer than this count as equal: greedy choices keep the current action on a tie, so
# that policy iteration stops and symmetric states do not flip on rounding noise.
TIE_TOLERANCE = 1e-9


def _position(names: tuple[str, ...], name: str, kind: str) -> int:
    """The index of `name` among `names`; an unknown one is an error listing them."""
    try:
        return names.index(name)
    except ValueError:
        raise BaltazarError(f"unknown {kind} {name!r}; the MDP's {kind}s are "
                            f"{list(names)}") from None


@dataclass(frozen=True, eq=False)
class MDP:
    """A finite MDP without its reward: states, actions, transitions and discount.

    Attributes:
        states: The state names, distinct.
        actions: The action names, distinct.
        transitions: An (S, A, S) array, `transitions[x, a, z] = P_a(x, z)`, each row
            summing to 1 over the last axis (stored read-only as floats).
        gamma: The discount, in [0, 1).
        terminal: Terminal states: their value is their reward, whatever their rows say.
        source: Where the MDP came from (a file name), for messages.

    Raises:
        BaltazarError: No states or actions, a name that repeats, a discount outside
            [0, 1), transitions of the wrong shape, a negative or non-finite entry, a row
            not summing to 1, or an unknown terminal state.
    """

    states: tuple[str, ...]
    actions: tuple[str, ...]
    transitions: np.ndarray          # (S, A, S), rows sum to 1 over the last axis
    gamma: float
    terminal: tuple[str, ...] = ()
    source: str = "<memory>"

    def __post_init__(self):
        src = self.source
        for kind, names in (("state", self.states), ("action", self.actions)):
            if not names:
                raise BaltazarError(f"{src}: the MDP has no {kind}s")
            if len(set(names)) != len(names):
                dup = repeated(names)
                raise BaltazarError(f"{src}: {kind} name(s) {dup} appear more than once")
        if not (isinstance(self.gamma, (int, float)) and 0.0 <= self.gamma < 1.0):
            raise BaltazarError(f"{src}: gamma = {self.gamma!r}; the discount must be a number "
                                "in [0, 1)")
        n_s, n_a = len(self.states), len(self.actions)
        p = np.asarray(self.transitions, dtype=float)
        if p.shape != (n_s, n_a, n_s):
            raise BaltazarError(f"{src}: transitions of shape {p.shape}; {n_s} states and "
                                f"{n_a} actions need ({n_s}, {n_a}, {n_s})")
        for a, action in enumerate(self.actions):
            block = p[:, a, :]
            bad_entries = ~np.isfinite(block) | (block < 0)
            if bad_entries.any():
                x = int(np.flatnonzero(bad_entries.any(axis=1))[0])
                raise BaltazarError(f"{src}: action {action!r}, row {x} (state "
                                    f"{self.states[x]!r}) has a negative or non-finite entry")
            sums = block.sum(axis=1)
            bad = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE)
            if bad.size:
                x = int(bad[0])
                raise BaltazarError(f"{src}: action {action!r}, row {x} (state "
                                    f"{self.states[x]!r}) sums to {sums[x]:.6g}, not 1")
        unknown = [t for t in self.terminal if t not in self.states]
        if unknown:
            raise BaltazarError(f"{src}: terminal state(s) {unknown} are not among the states")
        p.setflags(write=False)
        object.__setattr__(self, "transitions", p)
        object.__setattr__(self, "gamma", float(self.gamma))
        object.__setattr__(self, "terminal", tuple(self.terminal))

    # ----------------------------------------------------------------- names
    @property
    def n_states(self) -> int:
        """The number of states, S."""
        return len(self.states)

    @property
    def n_actions(self) -> int:
        """The number of actions, A."""
        return len(self.actions)

    def state_index(self, name: str) -> int:
        """The index of a state.

        Args:
            name: The state's name.

        Returns:
            Its index in `states`, an int.

        Raises:
            BaltazarError: An unknown state (the message lists the states).
        """
        return _position(self.states, name, "state")

    def action_index(self, name: str) -> int:
        """The index of an action.

        Args:
            name: The action's name.

        Returns:
            Its index in `actions`, an int.

        Raises:
            BaltazarError: An unknown action (the message lists the actions).
        """
        return _position(self.actions, name, "action")

    def named_policy(self, policy: np.ndarray) -> dict[str, str]:
        """State name -> action name.

        Args:
            policy: One action index per state, in state order.

        Returns:
            A dict state name -> action name.
        """
        return {s: self.actions[a] for s, a in zip(self.states, policy)}

    @cached_property
    def continuation(self) -> np.ndarray:
        """P with the rows of terminal states zeroed: the future that a backup sees."""
        p = np.array(self.transitions)
        for t in self.terminal:
            p[self.states.index(t)] = 0.0
        p.setflags(write=False)
        return p

    # ----------------------------------------------------------------- file
    def to_json(self) -> dict:
        """The MDP file's content: states, actions, one S x S matrix per action, gamma, and
        terminal states when there are any."""
        out = {"states": list(self.states), "actions": list(self.actions),
               "transitions": {a: self.transitions[:, k, :].tolist()
                               for k, a in enumerate(self.actions)},
               "gamma": self.gamma}
        if self.terminal:
            out["terminal"] = list(self.terminal)
        return out

    @staticmethod
    def from_json(d: Mapping, source: str = "<json>") -> "MDP":
        """The MDP that `to_json` wrote.

        Args:
            d: The JSON object: "states", "actions", "transitions" (action -> S x S
                matrix), "gamma", and optionally "terminal".
            source: Its name in messages (a file name).

        Returns:
            The MDP.

        Raises:
            BaltazarError: A missing or unknown key, or a field that is not a valid MDP's.
        """
        if not isinstance(d, Mapping):
            raise BaltazarError(f"{source}: an MDP file holds a JSON object, not "
                                f"{type(d).__name__}")
        missing = [k for k in ("states", "actions", "transitions", "gamma") if k not in d]
        if missing:
            raise BaltazarError(f"{source}: missing key(s) {missing}")
        extra = sorted(set(d) - {"states", "actions", "transitions", "gamma", "terminal"})
        if extra:
            raise BaltazarError(f"{source}: unknown key(s) {extra}; an MDP file has states, "
                                "actions, transitions, gamma and optionally terminal")
        for key in ("states", "actions", "terminal"):
            names = d.get(key, [])
            if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                raise BaltazarError(f"{source}: {key!r} must be a list of names")
        states, actions, trans = list(d["states"]), list(d["actions"]), d["transitions"]
        if not isinstance(trans, Mapping):
            raise BaltazarError(f"{source}: 'transitions' must map each action to an S x S matrix")
        if set(trans) != set(actions):
            raise BaltazarError(f"{source}: transitions are given for {sorted(trans)} but the "
                                f"actions are {actions}")
        n = len(states)
        blocks = []
        for a in actions:
            try:
                m = np.array(trans[a], dtype=float)
            except (TypeError, ValueError):
                raise BaltazarError(f"{source}: the matrix of action {a!r} is not a numeric "
                                    "matrix") from None
            if m.shape != (n, n):
                raise BaltazarError(f"{source}: the matrix of action {a!r} has shape {m.shape}; "
                                    f"{n} states need ({n}, {n})")
            blocks.append(m)
        gamma = d["gamma"]
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)):
            raise BaltazarError(f"{source}: gamma = {gamma!r}; the discount must be a number "
                                "in [0, 1)")
        return MDP(tuple(states), tuple(actions), np.stack(blocks, axis=1), gamma,
                   tuple(d.get("terminal", [])), source)

    @staticmethod
    def load(path: str | Path) -> "MDP":
        """The MDP in a file (as `save` or `baltazar task` writes it).

        Args:
            path: The MDP file (JSON).

        Returns:
            The MDP.

        Raises:
            BaltazarError: The file is missing, not JSON, or not a valid MDP (`from_json`).
        """
        return MDP.from_json(read_json(path, "MDP"), str(path))

    def save(self, path: str | Path) -> None:
        """Writes the MDP file (JSON, `to_json`), whole or not at all.

        Args:
            path: The file to write.
        """
        write_text_atomically(path, json.dumps(self.to_json(), indent=1) + "\n")


# --------------------------------------------------------------------------- demonstrations

@dataclass(frozen=True)
class Demonstration:
    """State-action pairs H = {(x_i, a_i)} as indices into an MDP; a state may repeat (several
    actions shown for it) and states may be missing (§5.5.3, Table 5.4).

    Attributes:
        states: The state index of each pair (an integer array).
        actions: The action index of each pair, as long as `states`.
    """

    states: np.ndarray
    actions: np.ndarray

    @staticmethod
    def from_pairs(mdp: MDP, pairs: Sequence[tuple[str, str]]) -> "Demonstration":
        """A demonstration from named pairs.

        Args:
            mdp: The MDP whose states and actions the pairs name.
            pairs: (state name, action name) pairs, in the order shown.

        Returns:
            The Demonstration.

        Raises:
            BaltazarError: An unknown state or action.
        """
        return Demonstration(np.array([mdp.state_index(x) for x, _ in pairs], dtype=np.int64),
                             np.array([mdp.action_index(a) for _, a in pairs], dtype=np.int64))

    def counts(self, mdp: MDP) -> np.ndarray:
        """n[x, a]: how often action a was shown in state x (the likelihood's sufficient
        statistic).

        Args:
            mdp: The MDP the demonstration indexes.

        Returns:
            An (S, A) float array of counts.
        """
        n = np.zeros((mdp.n_states, mdp.n_actions))
        np.add.at(n, (self.states, self.actions), 1.0)
        return n

    def __len__(self) -> int:
        return len(self.states)


def load_demonstration(path: str | Path, mdp: MDP) -> Demonstration:
    """A demonstration CSV with columns `state,action` named as in the MDP."""
    frame = read_frame(path)
    missing = [c for c in ("state", "action") if c not in frame.columns]
    if missing:
        raise BaltazarError(f"{path}: missing column(s) {missing}; a demonstration has columns "
                            f"state,action (found {list(frame.columns)})")
    if frame.shape[0] == 0:
        raise BaltazarError(f"{path}: the demonstration has no rows")
    states, actions = [], []
    for row, (x, a) in enumerate(zip(frame["state"], frame["action"]), start=1):
        x, a = str(x).strip(), str(a).strip()
        if x not in mdp.states:
            raise BaltazarError(f"{path}: row {row}: unknown state {x!r}; the MDP's states are "
                                f"{list(mdp.states)}")
        if a not in mdp.actions:
            raise BaltazarError(f"{path}: row {row}: unknown action {a!r}; the MDP's actions "
                                f"are {list(mdp.actions)}")
        states.append(mdp.states.index(x))
        actions.append(mdp.actions.index(a))
    return Demonstration(np.array(states, dtype=np.int64), np.array(actions, dtype=np.int64))


def save_demonstration(path: str | Path, mdp: MDP, demo: Demonstration) -> None:
    """Writes a demonstration as the CSV `load_demonstration` reads (state,action names of
    `mdp`), one row per pair in the demonstration's order."""
    import csv
    with atomic_open(path, newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["state", "action"])
        for x, a in zip(demo.states, demo.actions):
            writer.writerow([mdp.states[int(x)], mdp.actions[int(a)]])


# --------------------------------------------------------------------------- dynamic programming

@dataclass(frozen=True)
class Solution:
    values: np.ndarray     # V_r, (S,)
    q: np.ndarray          # Q_r, (S, A)
    policy: np.ndarray     # π_r, (S,) action indices


def q_values(mdp: MDP, reward: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Q(x, a) = r(x) + γ Σ_z P_a(x, z) V(z), for all x and a at once."""
    return reward[:, None] + mdp.gamma * (mdp.continuation @ values)


def greedy(q: np.ndarray, current: np.ndarray | None = None) -> np.ndarray:
    """argmax_a Q(x, a) over the last axis, keeping `current[x]` where it is within
    TIE_TOLERANCE of the best (so that policy iteration stops on ties)."""
    best = q.argmax(axis=-1)
    if current is None:
        return best
    chosen = np.take_along_axis(q, current[..., None], axis=-1)[..., 0]
    return np.where(chosen >= q.max(axis=-1) - TIE_TOLERANCE, current, best)


def bellman_system(mdp: MDP, policy: np.ndarray) -> np.ndarray:
    """I - γ P_π, whose solution V of (I - γ P_π) V = r is V^π; a (B, S) batch of policies
    gives (B, S, S)."""
    n = mdp.n_states
    return np.eye(n) - mdp.gamma * mdp.continuation[np.arange(n), policy]


def policy_iteration_batch(mdp: MDP, rewards: np.ndarray, policies: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Howard's policy iteration for a (B, S) batch of rewards, each warm-started from its own
    policy (a nearby policy stops in a step or two): the (B, S) optimal policies and their
    (B, S, A) Q-values. Each reward's result does not depend on the rest of the batch."""
    n, n_a = mdp.n_states, mdp.n_actions
    p = mdp.continuation.reshape(n * n_a, n)
    q = np.empty(rewards.shape + (n_a,))
    policies = np.array(policies, dtype=np.int64)
    todo = np.arange(len(rewards))
    while todo.size:
        values = np.linalg.solve(bellman_system(mdp, policies[todo]), rewards[todo][:, :, None])
        q[todo] = rewards[todo][:, :, None] + mdp.gamma * (p @ values).reshape(-1, n, n_a)
        current = policies[todo]
        improved = greedy(q[todo], current)
        policies[todo] = improved
        todo = todo[np.any(improved != current, axis=1)]
    return policies, q


def policy_iteration(mdp: MDP, reward: np.ndarray, policy: np.ndarray | None = None
                     ) -> Solution:
    """V_r, Q_r and π_r by policy iteration, from `policy` (default: the first action).

    On a tie within TIE_TOLERANCE, the greedy step keeps the current action, so the
    iteration stops.

    Args:
        mdp: The MDP.
        reward: The reward r(x) of each state, shape (S,).
        policy: The starting policy, one action index per state; None: the first action
            in every state.

    Returns:
        A Solution: `values` V_r (S,), `q` Q_r (S, A) and `policy` π_r (S,) action indices.
    """
    reward = np.asarray(reward, dtype=float)
    start = np.zeros(mdp.n_states, dtype=np.int64) if policy is None else np.asarray(policy)
    policies, q = policy_iteration_batch(mdp, reward[None], start[None])
    return Solution(q[0].max(axis=1), q[0], policies[0])


def value_iteration(mdp: MDP, reward: np.ndarray, tolerance: float = 1e-10,
                    max_iterations: int = 100_000) -> Solution:
    """Bellman backups V <- max_a Q until the change is below `tolerance` (then V is within
    tolerance γ/(1-γ) of V_r)."""
    reward = np.asarray(reward, dtype=float)
    values = np.zeros(mdp.n_states)
    for _ in range(max_iterations):
        new = q_values(mdp, reward, values).max(axis=1)
        if np.max(np.abs(new - values)) < tolerance:
            q = q_values(mdp, reward, new)
            return Solution(new, q, greedy(q))
        values = new
    raise BaltazarError(f"value iteration did not converge in {max_iterations} iterations "
                        f"(gamma = {mdp.gamma})")


def optimal_actions(q: np.ndarray, tolerance: float = 1e-6) -> list[list[int]]:
    """Every action within `tolerance` of the best, per state (ties are part of a learned
    policy: the chapter lists two actions where both are optimal)."""
    return [[int(a) for a in np.flatnonzero(row >= row.max() - tolerance)] for row in q]


# --------------------------------------------------------------------------- a grid world

GRID_MOVES = {"N": (-1, 0), "S": (1, 0), "E": (0, 1), "W": (0, -1)}


def grid_world(size: int = 3, slip: float = 0.1, gamma: float = 0.9) -> MDP:
    """A size x size grid: N/S/E/W move one cell (or stay at a wall), slipping in place with
    probability `slip`; the far corner is absorbing. State "ij" is row i, column j.

    Args:
        size: Cells per side, >= 2.
        slip: The probability that a move leaves the agent where it is, in [0, 1].
        gamma: The discount.

    Returns:
        The MDP, its states in row-major order ("00", "01", ...), its actions N, S, E, W.
    """
    if int(size) < 2 or not 0 <= slip <= 1:
        raise BaltazarError(f"a grid world needs size >= 2 and slip in [0, 1], got size = "
                            f"{size}, slip = {slip}")
    size = int(size)
    n = size * size
    p = np.zeros((n, len(GRID_MOVES), n))
    for x in range(n - 1):                      # the last cell, the far corner, is absorbing
        i, j = divmod(x, size)
        for a, (di, dj) in enumerate(GRID_MOVES.values()):
            ni, nj = min(max(i + di, 0), size - 1), min(max(j + dj, 0), size - 1)
            p[x, a, ni * size + nj] += 1 - slip
            p[x, a, x] += slip
    p[n - 1, :, n - 1] = 1.0
    return MDP(tuple(f"{i}{j}" for i in range(size) for j in range(size)), tuple(GRID_MOVES),
               p, gamma)
