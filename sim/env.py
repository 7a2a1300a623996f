"""A Gymnasium environment (and its dm_env form, WipeDmEnv): one trial, one 200 Hz control tick per
step (`sim.trial.loop.trial_ticks`).

    import gymnasium, iiwa_wipe                         # importing iiwa_wipe registers the environments
    env = gymnasium.make("iiwa_wipe/Wipe-v0", render_mode="rgb_array")   # or WipeEnv(config={...})
    obs, info = env.reset(seed=1000, options={"surface_error_m": 0.002})
    frame = env.render()                                # (480, 640, 3) uint8

- `setup`: "plate" (Table I's metal tool on the plate, `TABLE1_PLATE`, the default) or "fender" (its
  plastic tool on the fender, `TABLE1_FENDER`); `config` (a dict of TrialConfig fields, or a TrialConfig)
  for another.
- `reset(seed, options)` draws a Table I start state (the seed is the trial's seed: the same seed gives
  the same start, and `run_trial` of that config the same trial); `options` is a dict of TrialConfig
  overrides for this episode (faults, surface errors, the scene or the tool; not the robot, whose
  joint count sets the spaces), merged over the env's config.
- `step(action)` advances one control tick. Actions:
  - "tip_velocity" (default): the tip's commanded velocity (3,) m/s in the world frame; the loop's DLS
    IK turns it into joint positions for the servo, as for every built-in controller, and keeps the
    tool along the surface normal;
  - "joint_velocity": the commanded joint velocities (n,) rad/s, clipped to the joint limits.
  A finite action outside the action space's Box is clipped to it, as the Box's bounds say (1 m/s a
  component for the tip, the joints' speed limits), and `info["action_clipped"]` is True; non-finite or
  misshapen actions are a ValueError.
- The observation (a Dict): the measured joint positions and velocities, the measured tip position and
  velocity, the commanded tip (`x_cmd`, `v_cmd`: the state the DS controllers run on), the wrist F/T
  (force and torque in the sensor frame, as MuJoCo measures them), the tared normal force the
  controllers read, the controller's surface model's distance Γ and normal velocity at the commanded
  tip, and whether contact has been seen.
- `info`: small values only: every step `contact_onsets` (new tool-surface contacts in the tick's physics
  steps) and `in_contact`; at the end, `metrics` (the trial's metrics as a plain dict of numbers, as
  `run_trial` computes them). The full TrialResult (every signal, several MB) only with
  `keep_result=True`, as `info["result"]`.
- The reward of a tick, documented so that it can be compared:
    + 1000 x the tip's distance (m) moved in the tangent plane while in contact (wiping progress: a
      point per mm, 50 a second at the wipe's 5 cm/s),
    - 1 for every contact onset after the first (a bounce at physics rate, the strict count),
    - 0.01 x |F - F_target| (N) while in contact (force tracking; F the tared normal force).
- Terminal conditions: the trial's own. It is `terminated` once its time after the first contact
  (the press, then the wipe) has run, and `truncated` if the approach timeout passes without contact.
  A state that is not finite (the physics diverged, MuJoCo reset its data, a NaN in the commanded tip)
  ends the episode at once: `terminated` True, `info["terminated_reason"]` says what, and the
  observation returned is the last finite one.
- Rendering, as Gymnasium's MuJoCo environments take it: `render_mode="rgb_array"` ((height, width, 3)
  uint8) or "depth_array" ((height, width) float32, metres) renders off-screen with `mujoco.Renderer`
  (set MUJOCO_GL=egl or osmesa where there is no display), from the scene's `wipe` camera (it follows
  the tool, the surface in view), or `camera_name` / `camera_id`, at `width` x `height` (at most
  1920 x 1080, the scene's off-screen buffer). "human" opens MuJoCo's passive viewer; it is in
  `metadata["render_modes"]` only where a viewer can open (a display GLFW initialises on, probed in a
  child process: sim/viewer.py), and asking for it elsewhere raises ViewerUnavailable (a RuntimeError)
  at `make`, the process going on. `metadata["render_fps"]` is the control rate; `dt` the control
  tick; `model` and `data` the trial's MjModel and live MjData.
- Vectorised: `gymnasium.make_vec("iiwa_wipe/Wipe-v0", num_envs=N, vectorization_mode="sync")` (or
  "async", a process an env), each env its own trial; `reset(seed=s)` seeds env i with s + i.
- A driving agent's ticks always take the DS state from the commanded tip (the semi-implicit loop's):
  an agent that wants the exact flow keeps its own state (tests/test_env.py shows one).
"""

from __future__ import annotations

import dm_env
import gymnasium as gym
import mujoco
import numpy as np
from dm_env import specs
from gymnasium import spaces

import iiwa_wipe
from iiwa_wipe.sim.config import TrialConfig, merge_tables
from iiwa_wipe.sim.io import _clean
from iiwa_wipe.sim.result import TrialDiverged
from iiwa_wipe.sim.trial.build import build_trial, scene_for
from iiwa_wipe.sim.trial.loop import trial_ticks
from iiwa_wipe.sim.viewer import check_display, viewer_problem

_RESETS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)


def _non_finite(view) -> list[str]:
    """What of a tick's state is not finite: the parts an observation is made of, and MuJoCo's own
    finding (it resets its data when a position, velocity or acceleration is not finite or huge,
    leaving a finite state that is not the physics: a warning the only trace)."""
    parts = {"q": view.q, "qd": view.qd, "x_cmd": view.x_cmd, "v_cmd": view.v_cmd,
             "sensordata": view.sensordata, "force_n": view.force_n}  # fmt: skip
    broken = [name for name, value in parts.items() if not np.all(np.isfinite(value))]
    resets = {w.name: view.data.warning[w].number for w in _RESETS if view.data.warning[w].number}
    return broken + ([f"MuJoCo reset its data: {resets}"] if resets else [])


ENV_ID = "iiwa_wipe/Wipe-v0"
TABLE1_PLATE = {  # experiments/campaigns/table1.toml, the metal tool on the plate
    "scene": "plate",
    "tool": "metal",
    "controller": "modulated",
    "start": {"lateral_m": [0.01, 0.01], "height_min_m": 0.08, "height_max_m": 0.09},
}
TABLE1_FENDER = {  # experiments/campaigns/table1.toml, the plastic tool on the fender (the tangent-plane model)
    **TABLE1_PLATE,
    "scene": "fender",
    "tool": "plastic",
    "controller_surface": "tangent_plane",
}
SETUPS = {"plate": TABLE1_PLATE, "fender": TABLE1_FENDER}
REWARD_PROGRESS_PER_M, REWARD_BOUNCE, REWARD_FORCE_PER_N = 1000.0, 1.0, 0.01
RENDER_SIZE = (480, 640)  # the default height, width of a frame
TRACKING_CAMERA = "wipe"  # the scene's camera that follows the tool (scenes/builder.py)


class WipeEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array", "depth_array", "human"], "render_fps": 200}

    def __init__(
        self,
        config: dict | TrialConfig | None = None,
        action: str = "tip_velocity",
        render_mode: str | None = None,
        setup: str = "plate",
        keep_result: bool = False,
        width: int = RENDER_SIZE[1],
        height: int = RENDER_SIZE[0],
        camera_name: str | None = None,
        camera_id: int | None = None,
    ):
        if setup not in SETUPS:
            raise ValueError(f"setup must be one of {', '.join(SETUPS)}, got {setup!r}")
        base = SETUPS[setup] if config is None else config
        self.base = base if isinstance(base, TrialConfig) else TrialConfig.model_validate(base)
        if action not in ("tip_velocity", "joint_velocity"):
            raise ValueError(f"action must be 'tip_velocity' or 'joint_velocity', got {action!r}")
        if render_mode is not None and render_mode not in WipeEnv.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {WipeEnv.metadata['render_modes']} or None, got {render_mode!r}"
            )
        modes = ["rgb_array", "depth_array"]
        if render_mode == "human":
            check_display()  # raises ViewerUnavailable where no viewer can open, before anything else
        if render_mode == "human" or viewer_problem() is None:
            modes.append("human")  # listed only where a viewer can open (check_env makes an env a mode)
        self.action_kind, self.render_mode, self.keep_result = action, render_mode, keep_result
        self._scene = scene_for(self.base)
        self._camera = _camera(self._scene.model, camera_name, camera_id)
        self._size = _render_size(self._scene.model, width, height)
        self.metadata = {**self.metadata, "render_modes": modes, "render_fps": round(1.0 / self.base.control_dt_s)}
        n = self._scene.robot.nq
        qd_max = self._scene.qd_max_radps.astype(np.float64)
        self.action_space = (
            spaces.Box(-1.0, 1.0, (3,), np.float64)
            if action == "tip_velocity"
            else spaces.Box(-qd_max, qd_max, (n,), np.float64)
        )
        vec = {"q": n, "qd": n, "tip_pos": 3, "tip_vel": 3, "x_cmd": 3, "v_cmd": 3, "wrist_force": 3}
        vec.update(wrist_torque=3, force_n=1, gamma=1, vn=1, contact=1)
        self.observation_space = spaces.Dict({k: spaces.Box(-np.inf, np.inf, (w,), np.float64) for k, w in vec.items()})
        self._ticks = None
        self._view = None
        self._cfg = self.base
        self._renderer = self._viewer = None

    @property
    def dt(self) -> float:
        """The control tick: one step's simulated time (s)."""
        return self._cfg.control_dt_s

    @property
    def model(self):
        """The current episode's MjModel."""
        return self._scene.model

    @property
    def data(self):
        """The current episode's MjData, live (read it; the loop writes it)."""
        return None if self._view is None else self._view.data

    def _obs(self, view, frame=None) -> dict:
        """The observation of a view; `frame`: the controller surface's normal_frame at view.x_cmd, where
        the caller has it."""
        sl = self._scene.sensor_slices
        gamma, q1, _ = self._model_surface.normal_frame(view.x_cmd) if frame is None else frame
        return {
            "q": view.q,
            "qd": view.qd,
            "tip_pos": view.sensordata[sl["tip_pos"]].astype(np.float64),
            "tip_vel": view.sensordata[sl["tip_linvel"]].astype(np.float64),
            "x_cmd": view.x_cmd,
            "v_cmd": view.v_cmd,
            "wrist_force": view.sensordata[sl["wrist_force"]].astype(np.float64),
            "wrist_torque": view.sensordata[sl["wrist_torque"]].astype(np.float64),
            "force_n": np.array([view.force_n]),
            "gamma": np.array([gamma]),
            "vn": np.array([float(q1 @ view.v_cmd)]),
            "contact": np.array([1.0 if view.contact_seen else 0.0]),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        over = dict(options or {})
        if "robot" in over and over["robot"] != self.base.robot:
            raise ValueError("options cannot change the robot (its joint count sets the spaces): make another env")
        if "seed" in over:
            raise ValueError("the episode's seed is reset(seed=...)'s, not an option")
        data = merge_tables(self.base.model_dump(), over) if over else self.base.model_dump()
        self._cfg = TrialConfig.model_validate({**data, "seed": int(seed)})
        self._scene = scene_for(self._cfg)  # the same scene unless the options changed it (cached)
        trial = build_trial(self._cfg, self._scene)  # once: the loop and the observations read it
        self._model_surface = trial.controller_surface
        self._ticks = trial_ticks(self._cfg, driven=True, trial=trial)
        view = next(self._ticks)
        self._view, self._onsets, self._touching = view, 0, False
        if self._renderer is not None and self._renderer.model is not self._scene.model:
            self._close_renderer()
        return self._obs(view), {"contact_onsets": 0, "in_contact": False}

    def step(self, action):
        if self._ticks is None:
            raise RuntimeError("call reset() before step()")
        try:
            action = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be {self.action_space.shape} numbers, got {action!r}") from None
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        if not np.all(np.isfinite(action)):  # MuJoCo would reset silently and the trial diverge ticks later
            raise ValueError(f"action must be finite, got {action.tolist()}")
        clipped = bool(np.any(action < self.action_space.low) or np.any(action > self.action_space.high))
        action = np.clip(action, self.action_space.low, self.action_space.high)
        before = self._view
        try:
            view = self._ticks.send((self.action_kind, action))
        except TrialDiverged as exc:
            return self._diverged(before, str(exc), clipped)
        broken = _non_finite(view)
        if broken:
            return self._diverged(before, f"non-finite state ({', '.join(broken)}) at t={view.t_s:.4f} s", clipped)
        self._view = view
        steps = np.concatenate([[self._touching], view.contacts > 0])
        onsets = int(np.count_nonzero(steps[1:] & ~steps[:-1]))  # new contacts at physics rate
        touching = bool(steps[-1])
        self._touching = touching
        reward = 0.0
        frame = self._model_surface.normal_frame(view.x_cmd)
        if touching:
            n = frame[1]
            moved = (
                view.sensordata[self._scene.sensor_slices["tip_pos"]]
                - before.sensordata[self._scene.sensor_slices["tip_pos"]]
            )
            reward += REWARD_PROGRESS_PER_M * float(np.linalg.norm(moved - (moved @ n) * n))
            target = self._cfg.contact.force_target_n
            if target is not None:
                reward -= REWARD_FORCE_PER_N * abs(view.force_n - target)
        self._onsets += onsets
        if onsets and self._onsets > 1:
            reward -= REWARD_BOUNCE * onsets
        info = {"contact_onsets": onsets, "in_contact": touching, "action_clipped": clipped}
        terminated = truncated = False
        if view.done:
            try:
                next(self._ticks)
            except StopIteration as stop:
                result = stop.value
            self._ticks = None
            info["metrics"] = json_metrics(result.metrics)
            if self.keep_result:
                info["result"] = result
            terminated, truncated = view.contact_seen, not view.contact_seen
        if self.render_mode == "human":
            self.render()
        return self._obs(view, frame), reward, terminated, truncated, info

    def _diverged(self, before, reason: str, clipped: bool):
        """The step that found a non-finite state: the episode ends, terminated, with the reason; the
        observation is the last finite one (the tick before)."""
        self._ticks.close()
        self._ticks = None
        info = {"contact_onsets": 0, "in_contact": self._touching, "action_clipped": clipped}
        info["terminated_reason"] = reason
        return self._obs(before), 0.0, True, False, info

    def render(self):
        """ "rgb_array": the camera's frame (height, width, 3) uint8; "depth_array": its depth (height,
        width) float32, m; "human": the viewer, synced."""
        if self.render_mode is None or self._view is None:
            return None

        if self.render_mode == "human":
            if self._viewer is None:
                # the passive viewer needs a display: only for render_mode 'human'
                from mujoco import viewer  # binds no local `mujoco`: the renderer below uses the module's

                try:
                    self._viewer = viewer.launch_passive(self.model, self.data)
                except Exception as exc:  # noqa: BLE001 - no display, no viewer: say so
                    raise RuntimeError(f"render_mode='human' needs a display for MuJoCo's viewer ({exc})") from None
            self._viewer.sync()
            return None
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.model, *self._size)
            except Exception as exc:  # noqa: BLE001 - no OpenGL context: name the fix
                raise RuntimeError(
                    f"cannot render off-screen ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl (or osmesa) "
                    "before importing mujoco"
                ) from None
            if self.render_mode == "depth_array":
                self._renderer.enable_depth_rendering()
        self._renderer.update_scene(self.data, camera=self._camera)
        frame = self._renderer.render()
        return frame.astype(np.float32) if self.render_mode == "depth_array" else frame

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def close(self) -> None:
        self._close_renderer()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        super().close()


def _camera(model, name: str | None, index: int | None) -> str | int:
    """The camera to render from: `name` or `index` (one at most), else the tracking camera."""
    if name is not None and index is not None:
        raise ValueError("give camera_name or camera_id, not both")
    if index is not None:
        if not 0 <= index < model.ncam:
            raise ValueError(f"camera_id {index}: the scene has {model.ncam} camera(s)")
        return int(index)
    name = TRACKING_CAMERA if name is None else name
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name) < 0:
        cameras = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        raise ValueError(f"camera_name {name!r}: the scene's cameras are {cameras}")
    return name


def _render_size(model, width: int, height: int) -> tuple[int, int]:
    """(height, width), checked against the scene's off-screen buffer."""
    most = (int(model.vis.global_.offheight), int(model.vis.global_.offwidth))
    if not (0 < height <= most[0] and 0 < width <= most[1]):
        raise ValueError(f"render size {width} x {height}: each at least 1 and at most {most[1]} x {most[0]}")
    return int(height), int(width)


def json_metrics(metrics: dict) -> dict:
    """A trial's metrics as plain Python values (numbers, booleans, strings, None): what an episode's
    last info carries, small enough to pass between vector-env workers."""
    return _clean(metrics)


def register_envs() -> None:
    """Register the environments (importing iiwa_wipe does; kept for old imports)."""
    iiwa_wipe.register_envs()


class WipeDmEnv(dm_env.Environment):
    """The same environment as a dm_env.Environment (dm_env ships with dm-control): `reset()` gives a
    FIRST TimeStep, `step(action)` MID ones, then LAST: discount 0.0 at the trial's own end (a
    termination), 1.0 at the approach timeout (a truncation: the state itself did not end). `seed`
    seeds the episodes: episode i starts from trial seed `seed + i`."""

    def __init__(self, config: dict | TrialConfig | None = None, action: str = "tip_velocity", seed: int = 0):
        self._env = WipeEnv(config, action)
        self._seed, self._episodes, self._done = seed, 0, True

    def reset(self):
        obs, _ = self._env.reset(seed=self._seed + self._episodes)
        self._episodes += 1
        self._done = False
        return dm_env.restart(obs)

    def step(self, action):
        if self._done:
            return self.reset()
        obs, reward, terminated, truncated, self.info = self._env.step(action)
        if terminated or truncated:
            self._done = True
            return dm_env.termination(reward, obs) if terminated else dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def observation_spec(self):
        return {k: specs.Array(s.shape, s.dtype, name=k) for k, s in self._env.observation_space.spaces.items()}

    def action_spec(self):
        """float32, as dm_control's suites are driven (a float64 action is taken too)."""
        box = self._env.action_space
        return specs.BoundedArray(box.shape, np.float32, box.low.astype(np.float32), box.high.astype(np.float32),
                                  name="action")  # fmt: skip

    def reward_spec(self):
        return specs.Array((), np.float64, name="reward")

    def discount_spec(self):
        return specs.BoundedArray((), np.float64, 0.0, 1.0, name="discount")

    def close(self) -> None:
        self._env.close()
