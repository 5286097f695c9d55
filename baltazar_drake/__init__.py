"""baltazar-drake: object affordances and affordance-based imitation on a simulated Baltazar humanoid.

Layers: `affordances`, `imitation`, `perception` are algorithms (no pydrake); `systems` wraps
them as Drake LeafSystems; `cli` and `experiments` assemble the application.

The names below are the public API (`__all__`): data and learning, queries, imitation, and
the experiments the `baltazar` command runs. They load on first use, so that
`import baltazar_drake` stays quick and imports no pydrake.

    from baltazar_drake import learn, load_table, recognise_action
    model = learn(load_table("../shared/data/baltazar-affdata.tsv"))
    recognise_action(model.network, {"ObjVel": "fast"}).to_dict()
"""

import importlib

__version__ = "0.1.0"

# name -> the module that defines it
_EXPORTS = {
    # data
    "BaltazarError": "baltazar_drake.errors",
    "Dataset": "baltazar_drake.affordances.variables",
    "Role": "baltazar_drake.affordances.variables",
    "Variable": "baltazar_drake.affordances.variables",
    "load_table": "baltazar_drake.affordances.variables",
    "DESCRIPTOR_NAMES": "baltazar_drake.perception.descriptors",
    "EFFECT_NAMES": "baltazar_drake.perception.effects",
    "Discretizer": "baltazar_drake.affordances.discretize",
    "discretize_file": "baltazar_drake.affordances.discretize",
    # learning and inference
    "LearnSettings": "baltazar_drake.affordances.model",
    "AffordanceModel": "baltazar_drake.affordances.model",
    "learn": "baltazar_drake.affordances.model",
    "BayesNet": "baltazar_drake.affordances.network",
    "InferenceEngine": "baltazar_drake.affordances.inference",
    "Distribution": "baltazar_drake.affordances.inference",
    "predict_effects": "baltazar_drake.affordances.queries",
    "recognise_action": "baltazar_drake.affordances.queries",
    "choose_action_object": "baltazar_drake.affordances.queries",
    "leave_one_out": "baltazar_drake.affordances.evaluation",
    "read_network": "baltazar_drake.affordances.model",
    # curious exploration
    "Curiosity": "baltazar_drake.affordances.curiosity",
    "CuriositySettings": "baltazar_drake.affordances.curiosity",
    "World": "baltazar_drake.affordances.world",
    "explore_world": "baltazar_drake.affordances.world",
    "kl_to_world": "baltazar_drake.affordances.world",
    "curiosity_curves": "baltazar_drake.experiments.curiosity",
    # imitation
    "MDP": "baltazar_drake.imitation.mdp",
    "Demonstration": "baltazar_drake.imitation.mdp",
    "policy_iteration": "baltazar_drake.imitation.mdp",
    "load_task_spec": "baltazar_drake.imitation.taskspec",
    "build_task_mdp": "baltazar_drake.imitation.taskspec",
    "birl": "baltazar_drake.imitation.birl",
    "BirlResult": "baltazar_drake.imitation.birl",
    "Belief": "baltazar_drake.imitation.active",
    "Teacher": "baltazar_drake.imitation.active",
    "ask_states": "baltazar_drake.imitation.active",
    "active_learning_curves": "baltazar_drake.imitation.active",
    "active_learning_experiments": "baltazar_drake.imitation.active",
    # the experiments (these import pydrake when called)
    "TrialSpec": "baltazar_drake.experiments.exploration",
    "run_trial": "baltazar_drake.experiments.exploration",
    "explore": "baltazar_drake.experiments.exploration",
    "teach": "baltazar_drake.experiments.teaching",
    "ReproduceSettings": "baltazar_drake.experiments.reproduce",
    "reproduce": "baltazar_drake.experiments.reproduce",
}

__all__ = list(_EXPORTS)


def lazy_exports(package: str, exports: dict):
    """A package's module-level `__getattr__` and `__dir__` (PEP 562) for `exports`, a map
    from each public name to the module that defines it: a name's module is imported when
    the name is first read, and the value kept in the package."""
    import sys

    def __getattr__(name: str):
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(exports[name]), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
