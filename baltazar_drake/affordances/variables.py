"""Discrete variables, their roles, and tables of trials coded as integers.

A `Dataset` is the one representation every learning step reads: an (N, n) integer array of
state codes plus the `Variable`s that name the columns and their states. Loading checks the
table once, here, so that nothing deeper has to (and no deep traceback reaches the user).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from baltazar_drake.errors import BaltazarError, repeated, shown
from baltazar_drake.files import atomic_open


class Role(str, enum.Enum):
    """What a variable is to the robot (§5.2): chosen (action, parameter), seen, or caused.

    `Role(value)` looks a role up by its value, as `Variable.to_json` stores it.

    Args:
        value: The role's value: "action", "parameter", "feature" or "effect".

    Attributes:
        ACTION: An action the robot chooses (Action).
        PARAMETER: A free parameter of an action, set by the robot (Height, λ).
        FEATURE: A feature of the object, seen before the robot acts (Color, Shape, Size).
        EFFECT: An effect the action causes (velocities, Contact).
    """

    ACTION = "action"
    PARAMETER = "parameter"
    FEATURE = "feature"
    EFFECT = "effect"

    @property
    def interventional(self) -> bool:
        """Set by the robot at each trial, so it has no parents in the network (§5.2.1)."""
        return self is not Role.EFFECT


@dataclass(frozen=True)
class Variable:
    """A discrete variable: its name, its states in order, and its role.

    A state's index in `states` is its code in a `Dataset`.

    Attributes:
        name: The variable's name, as its column in a table.
        states: The names of its states, at least two and all distinct.
        role: What the variable is to the robot; the default is an effect.

    Raises:
        BaltazarError: Fewer than two states, or a state named twice.
    """

    name: str
    states: tuple[str, ...]
    role: Role = Role.EFFECT

    def __post_init__(self):
        if len(self.states) < 2:
            raise BaltazarError(
                f"variable {self.name!r} has {len(self.states)} state(s) {list(self.states)}: "
                "a variable needs at least two states to carry information")
        if len(set(self.states)) != len(self.states):
            raise BaltazarError(f"variable {self.name!r} repeats a state: {list(self.states)}")

    @property
    def cardinality(self) -> int:
        """The number of states."""
        return len(self.states)

    def code(self, state: str) -> int:
        """The code of a state: its index in `states`.

        Args:
            state: The name of one of the variable's states.

        Returns:
            The state's index in `states`, an int.

        Raises:
            BaltazarError: `state` is not one of the variable's states (the message lists
                them).
        """
        try:
            return self.states.index(state)
        except ValueError:
            raise BaltazarError(
                f"unknown state {state!r} for variable {self.name!r}; its states are "
                f"{list(self.states)}") from None

    def to_json(self) -> dict:
        """The variable as a JSON object: `{"name", "states", "role"}` (what `from_json`
        reads)."""
        return {"name": self.name, "states": list(self.states), "role": self.role.value}

    @staticmethod
    def from_json(d: Mapping) -> "Variable":
        """The variable `to_json` wrote.

        Args:
            d: A mapping with the keys "name", "states" and "role".

        Returns:
            The Variable.

        Raises:
            BaltazarError: A missing key or a field edited into nonsense, named in the
                message.
        """
        if not isinstance(d, Mapping) or not {"name", "states", "role"} <= d.keys():
            raise BaltazarError(f"a variable must be an object with a name, states and a role, "
                                f"not {shown(d)}")
        name, states, role = d["name"], d["states"], d["role"]
        if not isinstance(name, str) or not name.strip():
            raise BaltazarError(f"a variable's name must be a non-empty string, not {shown(name)}")
        if not (isinstance(states, list)
                and all(isinstance(s, str) and s.strip() for s in states)):
            raise BaltazarError(f"variable {name!r}: states must be a list of distinct non-empty "
                                f"strings, not {shown(states)}")
        roles = [r.value for r in Role]
        if not isinstance(role, str) or role not in roles:
            raise BaltazarError(f"variable {name!r}: unknown role {shown(role)}; the roles are "
                                f"{', '.join(roles)}")
        return Variable(name, tuple(states), Role(role))


# Orders states named by magnitude ("small" < "medium" < "big"), so that tables and plots
# read naturally; any other names are ordered alphabetically (independent of row order).
_MAGNITUDE_ORDER = {name: rank for rank, names in enumerate([
    ("none", "zero"), ("very_small", "very_slow", "very_short"),
    ("small", "slow", "short", "low", "weak"), ("medium", "mid"),
    ("big", "large", "fast", "long", "high", "strong"),
    ("very_big", "very_fast", "very_long"),
]) for name in names}


def order_states(states: Iterable[str]) -> tuple[str, ...]:
    states = sorted(set(states))
    if all(s.lower() in _MAGNITUDE_ORDER for s in states):
        return tuple(sorted(states, key=lambda s: _MAGNITUDE_ORDER[s.lower()]))
    return tuple(states)


@dataclass(frozen=True)
class Dataset:
    """Trials as state codes: `codes[r, i]` is the state index of variable i in row r.

    Attributes:
        variables: The variables, one per column of `codes`, with distinct names.
        codes: An (N, n) integer array of state codes, N trials by n variables (stored as a
            contiguous int64 array).
        source: Where the rows came from (a file name), for messages; not compared.
        weights: A weight per row (counts are weighted sums), or None for 1 each; EM's
            completed tables carry them. An (N, n) array weighs each family on its own:
            column i weighs the rows in the counts of variable i's family
            (`family_weights`). Code -1 marks an unobserved cell
            (`load_table(allow_missing=True)`).

    Raises:
        BaltazarError: `codes` of a shape that does not match `variables`, or a variable
            name that repeats.
    """

    variables: tuple[Variable, ...]
    codes: np.ndarray
    source: str = field(default="<memory>", compare=False)
    weights: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self):
        codes = np.asarray(self.codes)
        if codes.ndim != 2 or codes.shape[1] != len(self.variables):
            raise BaltazarError(
                f"{self.source}: codes of shape {codes.shape} do not match "
                f"{len(self.variables)} variables")
        if len({v.name for v in self.variables}) != len(self.variables):
            raise BaltazarError(f"{self.source}: variable names repeat: {self.names}")
        object.__setattr__(self, "codes", np.ascontiguousarray(codes, dtype=np.int64))

    @property
    def names(self) -> list[str]:
        """The variables' names, in column order."""
        return [v.name for v in self.variables]

    def family_weights(self, child: int) -> np.ndarray | None:
        """The rows' weights in the counts of a family.

        Args:
            child: The column of the family's child.

        Returns:
            An (N,) array, or None for 1 each.
        """
        w = self.weights
        return w[:, child] if w is not None and w.ndim == 2 else w

    @property
    def has_unobserved(self) -> bool:
        """Whether some cell is unobserved (code -1)."""
        return bool((self.codes < 0).any())

    @property
    def n_rows(self) -> int:
        """The number of trials (rows)."""
        return self.codes.shape[0]

    @property
    def cardinalities(self) -> np.ndarray:
        """The number of states of each variable, in column order (an int64 array)."""
        return np.array([v.cardinality for v in self.variables], dtype=np.int64)

    def index(self, name: str) -> int:
        """The column of a variable.

        Args:
            name: The variable's name.

        Returns:
            Its column index in `codes`, an int.

        Raises:
            BaltazarError: No variable has that name.
        """
        for i, v in enumerate(self.variables):
            if v.name == name:
                return i
        raise BaltazarError(f"{self.source}: no variable {name!r}; variables are {self.names}")

    def variable(self, name: str) -> Variable:
        """The variable of that name.

        Args:
            name: The variable's name.

        Returns:
            The Variable.

        Raises:
            BaltazarError: No variable has that name.
        """
        return self.variables[self.index(name)]

    def rows(self, rows) -> "Dataset":
        """A subset of rows with the same variables and states (so that folds stay comparable).

        Args:
            rows: The rows to keep: anything that indexes the first axis of a numpy array
                (indices, a slice, a boolean mask).

        Returns:
            A new Dataset with the same variables and source.
        """
        return Dataset(self.variables, self.codes[rows], self.source)

    def select(self, names: Sequence[str]) -> "Dataset":
        """A subset of the variables (columns), in the order given.

        Args:
            names: The names of the variables to keep.

        Returns:
            A new Dataset with those columns and the same rows.

        Raises:
            BaltazarError: A name that is not a variable of the data set.
        """
        idx = [self.index(n) for n in names]
        return Dataset(tuple(self.variables[i] for i in idx), self.codes[:, idx], self.source)

    def with_roles(self, roots: Iterable[str] = (), roles: Mapping[str, Role] | None = None
                   ) -> "Dataset":
        """The same table with `roots` as its interventional variables and new roles.

        Args:
            roots: The interventional variables; each gets its catalogue role (an unknown
                name is a feature). Every other variable becomes an effect.
            roles: Variable name -> Role, for variables whose role is not the one above;
                None for none.

        Returns:
            A new Dataset with the same rows and states.

        Raises:
            BaltazarError: A name in `roots` or `roles` that is not a variable.
        """
        roles = dict(roles or {})
        roots = list(roots)
        for name in roots + list(roles):
            self.index(name)
        new = []
        for v in self.variables:
            role = roles.get(v.name)
            if role is None:
                role = catalogue_role(v.name) if v.name in roots else Role.EFFECT
            new.append(Variable(v.name, v.states, role))
        return Dataset(tuple(new), self.codes, self.source)

    def states_of(self, row: int) -> dict[str, str]:
        """One trial by state names: its observed cells.

        Args:
            row: The row's index.

        Returns:
            A dict variable name -> state name, without the unobserved cells (code -1).
        """
        return {v.name: v.states[c] for v, c in zip(self.variables, self.codes[row])
                if c >= 0}

    def hide(self, names: Sequence[str], rows=None) -> "Dataset":
        """The same table with some cells unobserved (code -1).

        Args:
            names: The variables whose cells to hide.
            rows: The rows in which to hide them: anything that indexes the first axis of
                a numpy array (indices, a slice, a boolean mask); None for every row.

        Returns:
            A new Dataset with the same variables and source.

        Raises:
            BaltazarError: A name that is not a variable of the data set.
        """
        codes = self.codes.copy()
        for column in [self.index(n) for n in names]:
            codes[slice(None) if rows is None else rows, column] = -1
        return Dataset(self.variables, codes, self.source)

    def to_frame(self):
        """The table as a pandas DataFrame of state names, one column per variable; an
        unobserved cell (code -1) is empty, as `load_table(allow_missing=True)` reads it."""
        import pandas as pd
        # Code -1 indexes the last entry: the empty name appended after the states.
        return pd.DataFrame({v.name: np.asarray((*v.states, ""), dtype=object)[self.codes[:, i]]
                             for i, v in enumerate(self.variables)})

    def save(self, path: str | Path) -> None:
        """Writes the table of state names, as `load_table` reads it.

        Args:
            path: The file to write: tab-separated for a `.tsv` or `.txt` suffix, else
                comma-separated. It is replaced atomically.
        """
        path = Path(path)
        sep = "\t" if path.suffix.lower() in (".tsv", ".txt") else ","
        with atomic_open(path, newline="") as f:
            self.to_frame().to_csv(f, sep=sep, index=False)


# --------------------------------------------------------------------------- the catalogue
# The chapter's variables (Table 5.2): one home for their names, roles and state names.

@dataclass(frozen=True)
class CatalogueEntry:
    name: str
    role: Role
    raw_columns: tuple[str, ...]
    state_names: tuple[str, ...] = ()   # names by magnitude, or fixed states for categorical
    aliases: tuple[str, ...] = ()
    log_scale: bool = False             # cluster |x| on a log scale (see discretize)


ACTION_NAMES = ("grasp", "tap", "touch")     # Baltazar's actions (§5.5.1), the Action states
HUE_BINS = 16
SHAPE_COLUMNS = ("convexity", "eccentricity", "compactness", "roundness", "squareness")
HEIGHT_GRID = 10

CATALOGUE: tuple[CatalogueEntry, ...] = (
    CatalogueEntry("Action", Role.ACTION, ("action",), ACTION_NAMES, ("A",)),
    CatalogueEntry("Height", Role.PARAMETER, ("height",),
                   tuple(f"h{i}" for i in range(HEIGHT_GRID)), ("H",)),
    CatalogueEntry("Color", Role.FEATURE, tuple(f"hue_{i}" for i in range(HUE_BINS)), (), ("C",)),
    CatalogueEntry("Shape", Role.FEATURE, SHAPE_COLUMNS, ("box", "ball"), ("Sh",)),
    CatalogueEntry("Size", Role.FEATURE, ("size",), ("small", "medium", "big"), ("S",)),
    CatalogueEntry("ObjVel", Role.EFFECT, ("obj_vel",), ("slow", "medium", "fast"), ("V",),
                   log_scale=True),
    CatalogueEntry("HandVel", Role.EFFECT, ("hand_vel",), ("slow", "medium", "fast"), ("HV",),
                   log_scale=True),
    CatalogueEntry("ObjHandVel", Role.EFFECT, ("obj_hand_vel",), ("slow", "medium", "fast"),
                   ("Di",), log_scale=True),
    CatalogueEntry("Contact", Role.EFFECT, ("contact",), ("none", "short", "long"), ("Ct",)),
)
# Roots of the chapter's network: what the robot chooses or sees before it acts.
CHAPTER_ROOTS = tuple(e.name for e in CATALOGUE if e.role.interventional)


def catalogue_entry(name: str) -> CatalogueEntry | None:
    for e in CATALOGUE:
        if name == e.name or name in e.aliases:
            return e
    return None


def catalogue_role(name: str) -> Role:
    """The catalogue's role for an interventional variable; unknown names are features."""
    e = catalogue_entry(name)
    return e.role if e is not None and e.role.interventional else Role.FEATURE


# --------------------------------------------------------------------------- loading tables

_DELIMITERS = ",\t;|"


def read_frame(path: str | Path):
    """A table from CSV, TSV or Parquet as strings, with a clear error for a bad file.

    Only an empty cell is missing: `None`, `NA` or `null` are state names like any other
    (pandas would read them as missing). A `.tsv` (`.tab`, `.txt`) is tab-separated; a `.csv`
    may use any of `, ; | tab`, found from its header. Duplicated column names are refused.
    """
    import pandas as pd
    path = Path(path)
    if not path.is_file():
        raise BaltazarError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        try:
            frame = pd.read_parquet(path)
        except ImportError as e:
            raise BaltazarError(f"{path}: cannot read Parquet ({e})") from None
        except Exception as e:  # pyarrow's errors are its own types: a file that is not Parquet
            raise BaltazarError(f"{path}: not a readable Parquet file "
                                f"({type(e).__name__}: {e})") from None
        header = [str(c).strip() for c in frame.columns]
        frame = frame.astype(str).where(frame.notna())
    else:
        try:
            text = path.read_text()
        except UnicodeDecodeError as e:
            raise BaltazarError(f"{path}: not a text table ({e})") from None
        first = text.lstrip("\ufeff").split("\n", 1)[0]
        if not text.strip():
            raise BaltazarError(f"{path}: the file is empty")
        if suffix in (".tsv", ".txt", ".tab"):
            sep = "\t"
            if "\t" not in first:
                other = [d for d in _DELIMITERS if d in first]
                raise BaltazarError(f"{path}: a {suffix} table is tab-separated, but its header "
                                    f"has no tab" + (f" (it has {other[0]!r}: name the file "
                                                     ".csv)" if other else ""))
        else:
            counts = {d: first.count(d) for d in _DELIMITERS}
            sep = max(counts, key=counts.get)
            if counts[sep] == 0:
                raise BaltazarError(f"{path}: the header {first[:60]!r} has a single column: "
                                    "separate columns by commas (or tabs, ; or |)")
        try:
            frame = pd.read_csv(path, sep=sep, engine="python", dtype=str, header=None,
                                keep_default_na=False, na_values=[""],
                                skipinitialspace=True, encoding_errors="strict")
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
                ValueError) as e:
            raise BaltazarError(f"{path}: cannot read the table ({e})") from None
        header = ["" if pd.isna(c) else str(c).strip().lstrip("\ufeff") for c in frame.iloc[0]]
        frame = frame.iloc[1:].reset_index(drop=True)
    twice = repeated(header)
    if twice:
        raise BaltazarError(f"{path}: column(s) {twice} appear more than once in the header")
    if "" in header:
        raise BaltazarError(f"{path}: column {header.index('') + 1} of the header has no name")
    frame.columns = header
    return frame


def _is_row_identifier(values) -> bool:
    """An integer column with a distinct value in every row numbers the trials: not a variable."""
    try:
        ints = np.array([int(str(v)) for v in values])
    except ValueError:
        return False
    return len(ints) > 2 and len(np.unique(ints)) == len(ints)


def _check_action_states(column: str, values, source: str) -> None:
    """An Action column that uses the catalogue's action names uses only those: a row with
    another name (a typo, `kick`) is an error, not a new action. A column that uses none of
    them is another robot's action set, taken as it is."""
    entry = catalogue_entry(column)
    if entry is None or entry.role is not Role.ACTION:
        return
    known = set(entry.state_names)
    if not known.intersection(values):
        return
    for row, value in enumerate(values, start=1):
        if value not in known:
            raise BaltazarError(f"{source}: column {column!r}, row {row}: unknown action "
                                f"{value!r}; the other rows use {sorted(known & set(values))} "
                                f"(the actions are {list(entry.state_names)})")


def _check_declared(var: Variable, values, observed, source: str) -> None:
    """Every observed value of a column is one of its variable's declared states."""
    known = set(var.states)
    for r, v in enumerate(values):
        if observed[r] and v not in known:
            raise BaltazarError(f"{source}: column {var.name!r}, row {r + 1}: unknown state "
                                f"{v!r}; the states are {list(var.states)}")


def dataset_from_frame(frame, source: str = "<frame>", roots: Sequence[str] | None = None,
                       roles: Mapping[str, Role] | None = None,
                       variables: Sequence[Variable] | None = None,
                       index_columns: Sequence[str] | None = None,
                       allow_missing: bool = False,
                       states: Mapping[str, Sequence[str]] | None = None) -> Dataset:
    """Code a table of state names. With `variables`, the states are fixed (a model's) and any
    other value is an error naming its row; otherwise a column's states are its declared
    `states` when given (a value outside them is an error naming its row), else the values
    seen."""
    if frame.shape[0] == 0:
        raise BaltazarError(f"{source}: the table has no rows")
    if frame.shape[1] == 0:
        raise BaltazarError(f"{source}: the table has no columns")
    if variables is not None:
        columns = [v.name for v in variables]
        missing = [c for c in columns if c not in frame.columns]
        if missing:
            raise BaltazarError(f"{source}: missing column(s) {missing}; the table has "
                                f"{list(frame.columns)}")
    else:
        if index_columns is None:
            index_columns = [c for c in frame.columns if _is_row_identifier(frame[c])]
        columns = [c for c in frame.columns if c not in set(index_columns)]
        for name in list(roots or ()) + list(roles or {}):
            if name not in columns:
                raise BaltazarError(f"{source}: missing column {name!r}; the table has "
                                    f"{list(frame.columns)}")
    codes = np.empty((frame.shape[0], len(columns)), dtype=np.int64)
    out_vars = []
    for j, col in enumerate(columns):
        values = frame[col]
        stripped = values.astype(str).str.strip()
        bad = values.isna().to_numpy() | (stripped == "").to_numpy()
        if allow_missing:
            bad |= (stripped == "?").to_numpy()
            if bad.all():
                raise BaltazarError(f"{source}: column {col!r} has no observed cell: nothing "
                                    "can be learned about it (drop it)")
        elif bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise BaltazarError(f"{source}: column {col!r}, row {row + 1} (data row): empty or "
                                f"NaN value; every trial needs a state for every variable "
                                f"here (`baltazar learn` learns from unobserved cells)")
        observed = ~bad
        values = stripped.to_numpy()
        if variables is not None:
            var = variables[j]
            _check_declared(var, values, observed, source)
            lookup = {s: k for k, s in enumerate(var.states)}
            codes[:, j] = [lookup[v] if seen else -1 for v, seen in zip(values, observed)]
        else:
            values_seen = values[observed]
            declared = (states or {}).get(col)
            if declared is not None:
                var = Variable(col, tuple(declared), Role.EFFECT)
                _check_declared(var, values, observed, source)
            else:
                _check_action_states(col, values_seen, source)
                found = order_states(values_seen)
                if len(found) < 2:
                    raise BaltazarError(
                        f"{source}: column {col!r} has a single state {found[0]!r} in every "
                        "row; it carries no information unless its states are declared "
                        "(`baltazar learn --states`, or the discretizer) (or drop it)")
                var = Variable(col, found, Role.EFFECT)
            lookup = {s: k for k, s in enumerate(var.states)}
            codes[:, j] = [lookup[v] if seen else -1 for v, seen in zip(values, observed)]
        out_vars.append(var)
    empty_rows = np.flatnonzero((codes < 0).all(axis=1)) if len(columns) else []
    if len(empty_rows):
        raise BaltazarError(f"{source}: row {int(empty_rows[0]) + 1} (data row) has no "
                            "observed cell")
    data = Dataset(tuple(out_vars), codes, source)
    if variables is not None:
        return data
    return data.with_roles(default_roots(data.names) if roots is None else roots, roles)


def load_table(path: str | Path, roots: Sequence[str] | None = None,
               roles: Mapping[str, Role] | None = None,
               variables: Sequence[Variable] | None = None,
               index_columns: Sequence[str] | None = None,
               allow_missing: bool = False,
               states: Mapping[str, Sequence[str]] | None = None) -> Dataset:
    """Load a discrete table: one column per variable, state names as values.

    Only an empty cell is missing (`None`, `NA` or `null` are state names like any other).
    Without `variables`, a column's states are its declared `states` (seen or not, so a
    column constant so far is a variable too), else the values seen, ordered by magnitude
    where they are named so ("small" < "medium" < "big"), else alphabetically.

    Args:
        path: The table: CSV (separated by `,`, `;`, `|` or tab, found from the header),
            TSV (`.tsv`, `.tab`, `.txt`: tab-separated) or Parquet.
        roots: The interventional variables (no parents), which get their catalogue role.
            None: the catalogue's among the columns (`default_roots`, as `baltazar learn`);
            `()`: none. The other variables are effects.
        roles: Variable name -> Role, for variables whose role is not the one above; None
            for none.
        variables: Fixed variables (a model's): the columns read are theirs, coded with
            their states, and any other value is an error naming its row; `roots`, `roles`
            and `index_columns` are then not used. None: the states are the values seen.
        index_columns: Columns that number the rows, dropped. None: every integer column
            with a distinct value in every row (such as a trial index).
        allow_missing: Empty and "?" cells are unobserved (code -1) instead of an error;
            a column or a row with no observed cell is still one.
        states: Column name -> its declared states, in order (`declared_states`: a
            world's network, the catalogue); None: none declared.

    Returns:
        The coded table, a Dataset whose source is `path`.

    Raises:
        BaltazarError: The file is missing, unreadable or empty; a column name repeats or
            is empty; a cell is empty (unless `allow_missing`); a column without declared
            states has a single state; a named column is missing; a value is not a state
            of the fixed `variables` or of its declared states; an Action column that uses
            the catalogue's action names has another name.
    """
    return dataset_from_frame(read_frame(path), str(path), roots, roles, variables, index_columns,
                              allow_missing, states)


def catalogue_states() -> dict[str, tuple[str, ...]]:
    """The states the catalogue declares: those of what the robot chooses (Action: its
    actions; Height: the λ grid's bins), which a table may not have tried yet. The
    features' and effects' states are the discretizer's (its clusters)."""
    return {e.name: e.state_names for e in CATALOGUE
            if e.role in (Role.ACTION, Role.PARAMETER)}


def parse_names(text: str | None) -> list[str]:
    """`"A,B, C"` -> `["A", "B", "C"]` (the CLI's comma lists)."""
    return [t.strip() for t in (text or "").split(",") if t.strip()]


def parse_pairs(text: str | None, separator: str, what: str, form: str
                ) -> list[tuple[str, str]]:
    """`"A=a, B=b"` (separator "=") -> `[("A", "a"), ("B", "b")]`, an error naming the item
    that is not of the `form`."""
    out = []
    for item in parse_names(text):
        if separator not in item:
            raise BaltazarError(f"{what} {item!r} is not of the form {form}")
        a, b = (part.strip() for part in item.split(separator, 1))
        out.append((a, b))
    return out


def default_roots(names: Iterable[str]) -> list[str]:
    """The catalogue's interventional variables among `names` (Action, Height, Color, Shape,
    Size): the roots used when the user names none."""
    return [n for n in names if (e := catalogue_entry(n)) is not None and e.role.interventional]
