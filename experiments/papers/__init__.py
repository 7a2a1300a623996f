"""Each paper's own plant (its 1-DOF or 2-D model, integrated as the paper integrates it) and its
reproduction, one folder per paper. The laws are not here: each plant calls the one copy of its paper's
law in `controllers/` (the modulation, `controllers/baselines/`), the same code the arm's trials run."""
