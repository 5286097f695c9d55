"""Baltazar's loop in your own DiagramBuilder: one action on one object, and what it did.

    .venv/bin/python examples/grasp.py --object ball_green1_small --action grasp --height 0.04

The station (robot, table, objects, eye cameras) and the loop around it (primitives,
visual servo, touch, stereo perception, gaze, effects, features) come from the project's
builders; the command is an input port you fix, as in any Drake diagram.
"""

import argparse

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from baltazar_drake import DESCRIPTOR_NAMES, EFFECT_NAMES
from systems import (ACTIONS, DEFAULT_SCENARIO, AddBaltazarLoop, MakeBaltazarStation,
                     load_playground_params, load_scenario)


def add_baltazar(builder: DiagramBuilder):
    """The station and Baltazar's loop in `builder`, the primitives' "command" exported.

    Returns:
        The loop's systems (`systems.BaltazarLoop`).
    """
    station = builder.AddNamedSystem(
        "station", MakeBaltazarStation(load_scenario(DEFAULT_SCENARIO)))
    loop = AddBaltazarLoop(builder, station, load_playground_params())
    builder.ExportInput(loop.primitives.GetInputPort("command"), "command")
    return loop


def act(diagram, loop, name: str, action: str, height: float, timeout: float = 25.0):
    """`name` alone on the table, then `action` at λ = `height` until the primitives are
    done (or `timeout` simulated seconds).

    Returns:
        The root context at the end.
    """
    context = diagram.CreateDefaultContext()
    loop.station.place_alone_on_table(context, name, loop.station.scenario.table_region.center)
    # The command: [action, λ (m), sequence number of this command].
    diagram.GetInputPort("command").FixValue(context, [ACTIONS[action], height, 0])
    simulator = Simulator(diagram, context)
    done = loop.primitives.GetOutputPort("done")
    while (done.Eval(loop.primitives.GetMyContextFromRoot(context))[0] < 0.5
           and context.get_time() < timeout):
        simulator.AdvanceTo(context.get_time() + 0.5)
    return context


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="ball_green1_small",
                        help="an object of the pool (default: %(default)s)")
    parser.add_argument("--action", default="grasp", choices=["grasp", "tap", "touch"])
    parser.add_argument("--height", type=float, default=0.04,
                        help="λ: the hand's height above the object's centre, m")
    parser.add_argument("--timeout", type=float, default=25.0, help="simulated seconds")
    args = parser.parse_args()

    builder = DiagramBuilder()
    loop = add_baltazar(builder)
    diagram = builder.Build()
    context = act(diagram, loop, args.object, args.action, args.height, args.timeout)

    effects = loop.effects.GetOutputPort("effects").Eval(
        loop.effects.GetMyContextFromRoot(context))
    features = loop.features.GetOutputPort("features").Eval(
        loop.features.GetMyContextFromRoot(context))
    print(f"{args.action} on {args.object} at λ = {args.height} m: done after "
          f"{context.get_time():.1f} s of simulated time")
    print("effects (the eyes' px/s, contact s):")
    for name, value in zip(EFFECT_NAMES, effects):
        print(f"  {name:<14} {value:8.2f}")
    print("object as the eyes saw it: " + ", ".join(
        f"{name} {value:.2f}" for name, value in zip(DESCRIPTOR_NAMES, features)
        if name in ("size", "roundness", "eccentricity")))


if __name__ == "__main__":
    main()
