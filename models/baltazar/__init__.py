"""Baltazar's description (`make_baltazar`) and the URDF generated from it."""
