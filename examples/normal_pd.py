"""An example controller plug-in (controllers/plugin.py): a slow normal approach, then a force PI.

Tangentially it keeps the nominal DS (which slides along the wiping pattern after contact). Along the
surface normal:
- before contact it tracks a normal speed that falls with the distance, v* = -clip(2 Gamma, 3 mm/s,
  0.3 m/s), at rate 20 1/s: it meets the surface at about 3 mm/s;
- after contact it holds a reference at depth d below the surface with a critically damped law of
  rate 15 1/s, d integrating the wrist force's error (2 mm per N s), as the built-in press does.

Run it:
    wipe run --controller examples/normal_pd.py:NormalPD
and in a campaign or config file, `controller = "normal_pd.py:NormalPD"`: a path in a file is relative
to that file's folder (examples/plugin_campaign.toml), one on the command line to the working directory;
an installed module is named `package.module:NormalPD`.
"""

from __future__ import annotations

import numpy as np

from iiwa_wipe.controllers.plugin import ControllerState


class NormalPD:
    def __init__(self, rate_per_s: float = 20.0, press_per_s: float = 15.0, gain_m_per_ns: float = 2e-3):
        self.rate, self.w, self.k_f = rate_per_s, press_per_s, gain_m_per_ns
        self.depth_m = 0.003
        self.mode = 0  # logged per tick: 1 once pressing

    def __call__(self, s: ControllerState) -> np.ndarray:
        n = s.normal
        tangential = s.ds_accel - (n @ s.ds_accel) * n
        if not s.contact:
            v_star = -float(np.clip(2.0 * s.gamma_m, 0.003, 0.3))
            return tangential + self.rate * (v_star - s.vn_mps) * n
        self.mode = 1
        if s.force_target_n is not None:
            self.depth_m = float(
                np.clip(self.depth_m + s.dt_s * self.k_f * (s.force_target_n - s.force_n), -0.02, 0.02)
            )
        a_n = -2.0 * self.w * s.vn_mps - self.w**2 * (s.gamma_m + self.depth_m)
        return tangential + a_n * n
