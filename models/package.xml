<?xml version="1.0"?>
<package format="2">
  <name>baltazar</name>
  <version>0.1.0</version>
  <description>Models of the simulated Baltazar playground: the humanoid torso, the
    white table with its two slots, the bin, the floor, and the scenarios.</description>
  <maintainer email="baltazar-drake@example.org">baltazar-drake</maintainer>
  <license>BSD-3-Clause</license>
</package>
