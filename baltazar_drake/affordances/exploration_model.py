"""The affordance model of an exploration: its discrete table, read with the variables of
the discretizer that wrote it, learned with the catalogue's interventional variables as
roots (Action, Height, Color, Shape, Size: what the robot chooses or sees before it acts).
"""

from __future__ import annotations

from pathlib import Path

from baltazar_drake.affordances.discretize import Discretizer, as_discretizer
from baltazar_drake.affordances.model import AffordanceModel, LearnSettings, learn
from baltazar_drake.affordances.variables import Dataset, default_roots, load_table


def with_catalogue_roots(data: Dataset, seed: int = 0) -> tuple[Dataset, LearnSettings]:
    """`data` with the catalogue's interventional variables as its roots, and the
    LearnSettings (`seed`) that keep them roots."""
    data = data.with_roles(default_roots(data.names))
    roots = tuple(v.name for v in data.variables if v.role.interventional)
    return data, LearnSettings(seed=seed, roots=roots)


def exploration_dataset(discrete_csv: str | Path, discretizer: Discretizer | str | Path,
                        seed: int = 0) -> tuple[Dataset, LearnSettings]:
    """An exploration's discrete table as the affordance model learns it, and its
    LearnSettings (`with_catalogue_roots`). `discretizer`: a Discretizer or its JSON file."""
    discretizer = as_discretizer(discretizer)
    return with_catalogue_roots(load_table(discrete_csv, variables=discretizer.variables), seed)


def learn_exploration_model(discrete_csv: str | Path, discretizer: Discretizer | str | Path,
                            seed: int = 0) -> AffordanceModel:
    """The AffordanceModel of an exploration's discrete table (`exploration_dataset`),
    carrying the discretizer that wrote the table."""
    discretizer = as_discretizer(discretizer)
    data, settings = exploration_dataset(discrete_csv, discretizer, seed)
    return learn(data, settings, discretizer.to_json())
