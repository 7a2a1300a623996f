"""Carloni et al.'s hysteresis switching: the 1-DOF plant of Section V (`plant`) and `wipe reproduce carloni`."""
