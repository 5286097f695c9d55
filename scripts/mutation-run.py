#!/usr/bin/env python3
"""A small mutation run over the algorithm packages: does the test suite notice a bug?

    python scripts/mutation-run.py [--per-module 4] [--seed 0] [--out mutants.json]
                                   [--tests-from REV] [--only imitation/mdp]
                                   [--recheck SURVIVORS.json]

Each mutant changes one token of one module of baltazar_drake/affordances, imitation or
perception (a comparison flipped or made strict, + and - swapped, * and / swapped, and/or
swapped, an integer constant off by one, a `not` dropped). A sample of each module's sites,
seeded by the module's path (an unchanged module gets the same mutants in any checkout), is
mutated one at a time in a copy of the checkout, and the module's tests run against it
(tests/test_<module>.py and the test files that import it); the mutant is killed when they
fail. Only the algorithm layer's tests judge: files that import, at the
top, `systems`, `pydrake`, `baltazar_drake.cli` or `baltazar_drake.experiments` are left
out, as are slow-marked tests, so that a mutant costs seconds, not minutes. A simulation
test might still catch a mutant these miss: the survival rate is an upper bound.
`--recheck FILE` runs again the mutants that survived in FILE, judged by every test file of
the algorithm layer (a module's tests may be in a file that only imports its importer).
`--tests-from REV` runs the tests as they were at a git revision. The copy sits beside a
link to ../shared, with CI set, so tests of the real trials run and never skip. Results
are appended to --out as each mutant finishes, with the mutated line, and a rerun skips
those done.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("affordances", "imitation", "perception")
SWAPS = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
         ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.Add: ast.Sub, ast.Sub: ast.Add,
         ast.Mult: ast.Div, ast.Div: ast.Mult, ast.And: ast.Or, ast.Or: ast.And}


def sites(tree: ast.AST) -> list[tuple[int, str]]:
    """(node index in ast.walk order, description) of every mutable token."""
    out = []
    for k, node in enumerate(ast.walk(tree)):
        if isinstance(node, ast.Compare) and type(node.ops[0]) in SWAPS:
            out.append((k, f"line {node.lineno}: {type(node.ops[0]).__name__} -> "
                           f"{SWAPS[type(node.ops[0])].__name__}"))
        elif isinstance(node, (ast.BinOp, ast.BoolOp)) and type(node.op) in SWAPS:
            out.append((k, f"line {node.lineno}: {type(node.op).__name__} -> "
                           f"{SWAPS[type(node.op)].__name__}"))
        elif isinstance(node, ast.Constant) and type(node.value) is int:
            out.append((k, f"line {node.lineno}: {node.value} -> {node.value + 1}"))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            out.append((k, f"line {node.lineno}: `not` dropped"))
    return out


def mutate(source: str, index: int) -> str:
    tree = ast.parse(source)
    for k, node in enumerate(ast.walk(tree)):
        if k != index:
            continue
        if isinstance(node, ast.Compare):
            node.ops[0] = SWAPS[type(node.ops[0])]()
        elif isinstance(node, (ast.BinOp, ast.BoolOp)):
            node.op = SWAPS[type(node.op)]()
        elif isinstance(node, ast.Constant):
            node.value += 1
        elif isinstance(node, ast.UnaryOp):
            return _replace_unary(tree, node)
        break
    return ast.unparse(tree)


def _replace_unary(tree, target):
    class Drop(ast.NodeTransformer):
        def visit_UnaryOp(self, node):
            self.generic_visit(node)
            return node.operand if node is target else node
    return ast.unparse(Drop().visit(tree))


APPLICATION = re.compile(r"^(from|import) (systems|pydrake|baltazar_drake\.cli|"
                         r"baltazar_drake\.experiments)\b", re.M)


def tests_for(module: Path, tests_dir: Path) -> list[str]:
    """tests/test_<name>.py and every test file that imports the module, but those of
    the application layer."""
    dotted = ".".join(module.relative_to(ROOT).with_suffix("").parts)
    own = tests_dir / f"test_{module.stem}.py"
    return sorted(p.name for p in tests_dir.glob("test_*.py")
                  if (p == own or re.search(rf"\b{re.escape(dotted)}\b", p.read_text()))
                  and not APPLICATION.search(p.read_text()))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-module", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="mutants.json")
    parser.add_argument("--tests-from", help="run the tests as they were at this git revision")
    parser.add_argument("--timeout", type=float, default=300.0)
    parser.add_argument("--only", help="only modules whose path contains this text")
    parser.add_argument("--recheck", help="the survivors of this earlier --out, judged by "
                        "every algorithm-layer test file")
    args = parser.parse_args()

    out = Path(args.out)
    done = {(r["module"], r["site"]): r for r in
            (json.loads(line) for line in out.read_text().splitlines() if line)} \
        if out.is_file() else {}
    work = Path(tempfile.mkdtemp(prefix="mutants-"))
    copy = work / "tree"
    if (ROOT.parent / "shared").is_dir():
        (work / "shared").symlink_to(ROOT.parent / "shared")
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns(".git", ".venv*", "out",
                                                              "__pycache__", "*.egg-info"))
    if args.tests_from:
        shutil.rmtree(copy / "tests")
        archive = subprocess.run(["git", "archive", args.tests_from, "tests"], cwd=ROOT,
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(copy)], input=archive, check=True)
    env = {**os.environ, "PYTHONPATH": str(copy), "PYTHONDONTWRITEBYTECODE": "1", "CI": "1"}
    recheck = None
    if args.recheck:
        recheck = {(r["module"], r["site"]) for r in
                   (json.loads(line) for line in Path(args.recheck).read_text().splitlines()
                    if line) if r["status"] == "survived"}
        every_test = tuple(sorted(p.name for p in (copy / "tests").glob("test_*.py")
                                  if not APPLICATION.search(p.read_text())))
    modules = sorted(p for pkg in PACKAGES for p in (ROOT / "baltazar_drake" / pkg).glob("*.py")
                     if p.name != "__init__.py" and (not args.only or args.only in str(p)))
    def passes(tests) -> bool | None:
        """True if the tests pass, False if they fail, None if they time out."""
        try:
            run = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p",
                                  "no:cacheprovider", "-m", "not slow", *tests], cwd=copy / "tests", env=env,
                                 capture_output=True, timeout=args.timeout)
        except subprocess.TimeoutExpired:
            return None
        return run.returncode == 0

    baseline: dict[tuple, bool] = {}
    try:
        for module in modules:
            source = module.read_text()
            candidates = sites(ast.parse(source))
            # Seeded per module: an unchanged module gets the same mutants in any checkout.
            rng = random.Random(f"{args.seed}:{module.relative_to(ROOT).as_posix()}")
            chosen = rng.sample(candidates, min(args.per_module, len(candidates)))
            tests = (every_test if recheck is not None
                     else tuple(tests_for(module, copy / "tests")))
            target = copy / module.relative_to(ROOT)
            for index, what in chosen:
                key = (str(module.relative_to(ROOT)), what)
                if key in done or not tests or (recheck is not None and key not in recheck):
                    continue
                if tests not in baseline:      # unmutated, the tests must pass
                    baseline[tests] = bool(passes(tests))
                start = time.monotonic()
                if not baseline[tests]:
                    status = "not run (tests fail unmutated)"
                else:
                    target.write_text(mutate(source, index))
                    result = passes(tests)
                    target.write_text(source)
                    status = {True: "survived", False: "killed",
                              None: "killed (timeout)"}[result]
                line = int(what.split(":")[0].split()[1])
                record = {"module": key[0], "site": what, "status": status,
                          "code": source.splitlines()[line - 1].strip(), "tests": list(tests),
                          "seconds": round(time.monotonic() - start, 1)}
                with out.open("a") as f:
                    f.write(json.dumps(record) + "\n")
                done[key] = record
                print(f"{status:>16}  {key[0]} {what}", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    results = [r for r in done.values() if r["status"].startswith(("killed", "survived"))]
    survived = [r for r in results if r["status"] == "survived"]
    print(f"{len(survived)} of {len(results)} mutants survived "
          f"({100 * len(survived) / max(1, len(results)):.0f}%)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
