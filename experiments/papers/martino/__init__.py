"""Martino and Broucke's reach control: the 1-DOF plant of Section V (`plant`) and `wipe reproduce martino`."""
