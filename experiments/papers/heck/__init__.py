"""Heck et al.'s switched motion-force control: the 1-DOF plants of Figs. 3, 4, 6 (`plant`) and
`wipe reproduce heck`."""
