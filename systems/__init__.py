"""Baltazar's Drake systems: the station, the closed loop's LeafSystems and the diagrams
built on them.

The names below are the public API (`__all__`), loaded on first use:

    builder = DiagramBuilder()
    station = builder.AddNamedSystem(
        "station", MakeBaltazarStation(load_scenario(DEFAULT_SCENARIO)))
    loop = AddBaltazarLoop(builder, station, load_playground_params())

Each LeafSystem has one concern, named ports and all its state in the Context; each is
unit-tested with `FixValue` on its input ports (tests/).
"""

from baltazar_drake import lazy_exports

# name -> the module that defines it
_EXPORTS = {
    # scenario and station
    "Scenario": "systems.scenario",
    "load_scenario": "systems.scenario",
    "DEFAULT_SCENARIO": "systems.scenario",
    "MakeBaltazarStation": "systems.station",
    "BaltazarStation": "systems.station",
    "StartMeshcat": "systems.station",
    # the closed loop
    "AddBaltazarLoop": "systems.loop",
    "BaltazarLoop": "systems.loop",
    "LoopDiagram": "systems.loop",
    "PlaygroundParams": "systems.playground",
    "load_playground_params": "systems.playground",
    "MakePlaygroundDiagram": "systems.playground",
    "Playground": "systems.playground",
    "ACTIONS": "systems.primitives",
    "PHASES": "systems.primitives",
    # its LeafSystems
    "ActionPrimitives": "systems.primitives",
    "VisualServoController": "systems.servo",
    "TactileSensor": "systems.sensors",
    "HandTracker": "systems.sensors",
    "ObjectPerception": "systems.perception",
    "Gaze": "systems.gaze",
    "EffectMonitor": "systems.effects",
    "FeatureRecorder": "systems.features",
    # what plugs into the loop
    "AffordanceNetworkSystem": "systems.affordance_block",
    "PolicySystem": "systems.policy_block",
    "Demonstrator": "systems.demonstrator",
    "BigBallRemover": "systems.external_agent",
    # the other scenes
    "MakeDemonstrationDiagram": "systems.demonstrator",
    "DemonstrationDiagram": "systems.demonstrator",
    "MakeRecyclingDiagram": "systems.recycling",
    "RecyclingGame": "systems.recycling",
    "Referee": "systems.referee",
}

__all__ = list(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
