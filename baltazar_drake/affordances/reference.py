"""The real Baltazar trials (`../shared/data/baltazar-affdata.tsv`, 254 trials recorded on the
robot by the chapter's authors): where they are, their roots, and the structure the authors
report learning from them, for comparisons, tests and benchmarks."""

from pathlib import Path

REAL_TRIALS = Path(__file__).resolve().parents[3] / "shared" / "data" / "baltazar-affdata.tsv"
REAL_ROOTS = ("Action", "Color", "Shape", "Size")
PUBLISHED_EDGES = (("Action", "ObjVel"), ("Action", "ObjHandVel"), ("Action", "HandVel"),
                   ("Action", "Contact"), ("Shape", "ObjVel"), ("Shape", "Contact"),
                   ("Size", "ObjVel"), ("ObjVel", "ObjHandVel"), ("ObjHandVel", "Contact"))
