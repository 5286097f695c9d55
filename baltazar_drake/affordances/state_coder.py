"""Values describing an object or an outcome -> the states of a network's variables.

Values are a mapping keyed by raw trial-table columns (hue_0..hue_15, convexity, ..., size,
obj_vel, ..., height) with numbers, coded through a discretizer's fitted groups (NaN or a
missing column: unobserved), or by variable names with state names, taken as they are.
One object is coded at a time, as `Discretizer.transform` codes a table's row, without
building a table.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from baltazar_drake.affordances.discretize import as_discretizer
from baltazar_drake.errors import BaltazarError
from baltazar_drake.perception.descriptors import DESCRIPTOR_NAMES


def object_values(obj, what: str = "object") -> Mapping:
    """The values describing an object: a PerceivedObject's descriptors, a mapping as it is,
    a vector in DESCRIPTOR_NAMES order as those columns, None as nothing."""
    if obj is None:
        return {}
    descriptors = getattr(obj, "descriptors", None)
    if isinstance(descriptors, Mapping):
        return descriptors
    if isinstance(obj, Mapping):
        return obj
    if isinstance(obj, np.ndarray) and obj.shape == (len(DESCRIPTOR_NAMES),):
        return dict(zip(DESCRIPTOR_NAMES, obj.tolist()))
    raise BaltazarError(f"the {what} must be a PerceivedObject, a mapping of descriptor "
                        f"columns (or variable states) or a {len(DESCRIPTOR_NAMES)}-vector of "
                        f"DESCRIPTOR_NAMES; got {type(obj).__name__}")


class StateCoder:
    """Values (raw columns and/or variable states) -> the states of some variables, through a
    discretizer's fitted groups. Immutable.

    `names`: the variables to code; `states`: their states as the consumer (a network) names
    them; a discretizer state outside them is an error at construction."""

    def __init__(self, discretizer, names: Sequence[str],
                 states: Mapping[str, Sequence[str]] | None = None, owner: str = "StateCoder"):
        self.discretizer = as_discretizer(discretizer)
        self.owner = owner
        self.names = tuple(names)
        self.groups = {}
        for name in self.names:
            group = self.discretizer.group(name) if self.discretizer is not None else None
            if group is not None:
                self.groups[name] = group
        self.states = {n: tuple(states[n]) if states and n in states
                       else tuple(self.groups[n].variable.states) if n in self.groups else ()
                       for n in self.names}
        for name, group in self.groups.items():
            unknown = [s for s in group.variable.states if s not in self.states[name]]
            if unknown:
                raise BaltazarError(f"{owner}: the discretizer's {name} has state(s) {unknown} "
                                    f"that the network's {name} {list(self.states[name])} lacks;"
                                    " use the discretizer the network was learned with")

    def columns(self, name: str) -> tuple[str, ...]:
        """The raw columns a variable is coded from ((): none, it must be given as a state)."""
        group = self.groups.get(name)
        return tuple(group.columns) if group is not None else ()

    def known_keys(self) -> set[str]:
        return set(self.names) | {c for n in self.names for c in self.columns(n)}

    def state(self, name: str, values: Mapping) -> str | None:
        """The state of `name` in `values`: given by name, or coded from its raw columns;
        None when unobserved (absent, NaN, or a histogram with nothing in it)."""
        if name in values and values[name] is not None:
            given = values[name]
            if isinstance(given, str):
                if self.states[name] and given not in self.states[name]:
                    raise BaltazarError(f"{self.owner}: unknown state {given!r} for {name}; its "
                                        f"states are {list(self.states[name])}")
                return given
            if not (isinstance(given, float) and math.isnan(given)):
                raise BaltazarError(f"{self.owner}: {name} is given as {given!r}; give a state "
                                    f"name, or the raw columns {list(self.columns(name))}")
        group = self.groups.get(name)
        if group is None:
            return None
        raw = []
        for column in group.columns:
            value = values.get(column)
            if value is None:
                return None
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise BaltazarError(f"{self.owner}: column {column!r} must be a number, not "
                                    f"{value!r}") from None
            if not math.isfinite(value):
                return None
            raw.append(value)
        if getattr(group, "normalize_rows", False) and not sum(raw) > 0:
            return None
        return group.variable.states[group.code(raw)]

    def code(self, values: Mapping, names: Sequence[str] | None = None) -> dict[str, str]:
        """The observed states among `names` (default: all), in that order."""
        out = {}
        for name in self.names if names is None else names:
            state = self.state(name, values)
            if state is not None:
                out[name] = state
        return out
