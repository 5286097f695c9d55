# The Baltazar playground (§5.4.1): the robot at a white table, a bin beside the table
# (right, the arm's side) and a floor. Objects are added by the station from the
# scenario's object list, not here.
directives:
- add_model:
    name: baltazar
    file: package://baltazar/baltazar/baltazar.urdf
- add_weld:
    parent: world
    child: baltazar::torso
- add_model:
    name: table
    file: package://baltazar/playground/table.sdf
- add_weld:
    parent: world
    child: table::top
    X_PC:
      translation: [0.53, 0.10, 0.70]
- add_model:
    name: bin
    file: package://baltazar/playground/bin.sdf
- add_weld:
    parent: world
    child: bin::bin
    X_PC:
      translation: [0.32, -0.57, 0.0]
- add_model:
    name: floor
    file: package://baltazar/playground/floor.sdf
- add_weld:
    parent: world
    child: floor::floor
