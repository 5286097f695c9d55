"""One exploration trial watched in Meshcat, and saved as a recording that plays offline.

    .venv/bin/python examples/grasp_in_meshcat.py --action tap --out out/tap.html

The playground diagram and `run_trial` are what `baltazar explore` runs; the Meshcat only
watches, so the trial's row is the same with or without it.
"""

import argparse
from pathlib import Path

from baltazar_drake import EFFECT_NAMES, TrialSpec, run_trial
from systems import DEFAULT_SCENARIO, MakePlaygroundDiagram, StartMeshcat, load_scenario


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="box_blue_small")
    parser.add_argument("--action", default="grasp", choices=["grasp", "tap", "touch"])
    parser.add_argument("--height", type=float, default=0.03, help="λ, m")
    parser.add_argument("--out", default="out/trial.html", help="the recording (HTML)")
    parser.add_argument("--keep-open", action="store_true",
                        help="keep the Meshcat server up until Enter is pressed")
    args = parser.parse_args()

    meshcat = StartMeshcat()
    print("Meshcat is at", meshcat.web_url())
    playground = MakePlaygroundDiagram(load_scenario(DEFAULT_SCENARIO), meshcat)
    spec = TrialSpec(trial=0, seed=0, object=args.object, xy=(-0.13, -0.16), yaw_deg=0.0,
                     action=args.action, height=args.height)

    meshcat.StartRecording(set_visualizations_while_recording=False)
    result = run_trial(playground, spec, timeout=25.0)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(meshcat.StaticHtml())

    row = result.row
    print(f"{spec.action} on {spec.object}: {row['status']} after {result.sim_time:.1f} s "
          f"simulated ({result.wall_time:.1f} s wall)")
    if row["status"] == "ok":
        print("  " + ", ".join(f"{name} {row[name]:.2f}" for name in EFFECT_NAMES))
    print("recording written to", out)
    if args.keep_open:
        input("Meshcat stays up; press Enter to stop it. ")


if __name__ == "__main__":
    main()
