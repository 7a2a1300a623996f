"""Salehian and Billard's 2-D study (Sec. V.A, Fig. 4): the planar plant (`planar`) and `wipe reproduce fig4`."""
