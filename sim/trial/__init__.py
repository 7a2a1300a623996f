"""One trial in MuJoCo: `build` builds it once (`build_trial`: the scene, the surfaces, the start, the
controller and IK, the stages), `loop` runs it
(the 200 Hz control loop over the physics), `signals` holds its records, `geometry` its surfaces and
metrics, `diagnostics` what info.json says of the approach. Every name is re-exported here, imported on
first use; `iiwa_wipe.sim.loop`, the old path, is this package."""

from __future__ import annotations

from iiwa_wipe._moved import lazy_exports

_WHERE = {
    "ControlRecord": "signals",
    "JOINTS": "signals",
    "SCALAR_SIGNALS": "signals",
    "SCENE_CACHE": "build",
    "TickView": "loop",
    "TrialDiverged": "signals",
    "TrialResult": "signals",
    "Trial": "build",
    "TrialSetup": "build",
    "VEC_SIGNALS": "signals",
    "_SCENES": "build",
    "_Start": "build",
    "_registered": "geometry",
    "_rho_m": "geometry",
    "_start_state": "build",
    "_surface_frame": "geometry",
    "_trial_params": "build",
    "_view": "loop",
    "approach_diagnostics": "diagnostics",
    "build_trial": "build",
    "history_index": "signals",
    "registration": "geometry",
    "run_trial": "loop",
    "scene_for": "build",
    "setup_trial": "build",
    "signal_widths": "signals",
    "start_axis_limits": "build",
    "result_impact_onsets": "geometry",
    "trial_impact_onsets": "geometry",
    "trial_metrics": "geometry",
    "trial_metrics_of": "geometry",
    "trial_rho_m": "build",
    "trial_signals": "geometry",
    "trial_surfaces": "geometry",
    "trial_ticks": "loop",
}

__getattr__ = lazy_exports(__name__, _WHERE)
