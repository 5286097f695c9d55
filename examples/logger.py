"""Extend Baltazar's loop with a system of your own: a logger on a named port.

    .venv/bin/python examples/logger.py --action touch

`PhaseLogger` is a LeafSystem written here, as a user would: it reads the primitives'
"phase" port and keeps each change of phase, with its time, in its Context (abstract
state), so a simulation stays a function of its context. Beside it, Drake's own
`LogVectorOutput` logs the hand tracker's image position at the camera rate. The loop and
the action are grasp.py's.
"""

import argparse

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from grasp import act, add_baltazar
from systems import PHASES


class PhaseLogger(LeafSystem):
    """Keeps (time, phase) at each change of its "phase" input, sampled every `period`.

    Input   "phase" 1
    Output  "log"   the list of (time s, phase) so far
    """

    def __init__(self, period: float):
        super().__init__()
        self.DeclareVectorInputPort("phase", 1)
        self._log = self.DeclareAbstractState(AbstractValue.Make([]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._sample)
        self.DeclareStateOutputPort("log", self._log)

    def _sample(self, context, state):
        phase = int(self.get_input_port().Eval(context)[0])
        log = context.get_abstract_state(self._log).get_value()
        if not log or log[-1][1] != phase:
            state.get_mutable_abstract_state(self._log).set_value(
                log + [(context.get_time(), phase)])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="box_green1_medium")
    parser.add_argument("--action", default="touch", choices=["grasp", "tap", "touch"])
    parser.add_argument("--height", type=float, default=0.02, help="λ, m")
    args = parser.parse_args()

    builder = DiagramBuilder()
    loop = add_baltazar(builder)
    phases = builder.AddNamedSystem("phase_logger", PhaseLogger(period=0.01))
    builder.Connect(loop.primitives.GetOutputPort("phase"), phases.GetInputPort("phase"))
    hand = LogVectorOutput(loop.perception.GetOutputPort("hand_image_position"), builder,
                           publish_period=loop.period)
    diagram = builder.Build()
    context = act(diagram, loop, args.object, args.action, args.height)

    names = {code: name for name, code in PHASES.items()}
    print(f"{args.action} on {args.object}, the primitives' phases:")
    for time, phase in phases.GetOutputPort("log").Eval(phases.GetMyContextFromRoot(context)):
        print(f"  {time:6.2f} s  {names[phase]}")
    log = hand.FindLog(context)
    print(f"hand tracked in {log.data().shape[1]} camera frames; last image position "
          f"(px): {log.data()[:, -1].round(1)}")


if __name__ == "__main__":
    main()
