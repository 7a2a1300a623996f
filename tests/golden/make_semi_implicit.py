"""Write tests/golden/semi_implicit.json: hashes of trial records made by the loop before the exact flow
(issue 20), which `modulation.integrator = "semi_implicit"` must reproduce bit for bit. Run it with the
code of the commit to freeze (here 3851584): `python tests/golden/make_semi_implicit.py OUT.json`."""

import hashlib
import json
import sys

import numpy as np
from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.loop import run_trial

CASES = {
    "plate-modulated-1000": {"scene": "plane", "tool": "metal", "seed": 1000},
    "fender-modulated-3": {"scene": "fender", "tool": "plastic", "controller_surface": "tangent_plane", "seed": 3},
    "plate-nominal-2": {"scene": "plane", "controller": "nominal", "seed": 2},
    "plate-hysteresis-designed-5": {"controller": "hysteresis", "baselines": {"hysteresis": {"approach": "modulated"}},
                                    "seed": 5},
    "fender-switched-appendix-7": {"scene": "fender", "tool": "plastic", "controller": "switched",
                                   "baselines": {"switched": {"profile": "appendix_a"}}, "seed": 7},
    "plate-reach-4": {"controller": "reach", "seed": 4},
    "plate-faults-eta-6": {"surface_error_m": 0.003, "faults": {"eta_bar_known": True, "link": {"delay_ticks": 1},
                                                               "sensor": {"noise_n": 0.5}}, "seed": 6},
}  # fmt: skip
COMMON = {"start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
          "wipe": {"duration_s": 0.5}, "contact": {"settle_s": 0.2}}  # fmt: skip


def record_hash(result) -> str:
    h = hashlib.sha256()
    for group in (result.control, result.physics):
        for name, value in sorted(vars(group).items()):
            if isinstance(value, np.ndarray):
                h.update(name.encode())
                h.update(np.ascontiguousarray(value).tobytes())
    return h.hexdigest()


def config(name: str) -> dict:
    return {**COMMON, **CASES[name]}


if __name__ == "__main__":
    out = {}
    for name in CASES:
        r = run_trial(TrialConfig.model_validate(config(name)))
        out[name] = {"sha256": record_hash(r), "metrics": json.loads(json.dumps(r.metrics))}
    with open(sys.argv[1], "w") as fh:
        json.dump(out, fh, indent=1, sort_keys=True)
        fh.write("\n")
