"""The Gymnasium environment: the checker, the registration, and the same trial as run_trial when the
modulated DS drives it through the action interface."""

import json
import os
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from iiwa_wipe.sim.config import TrialConfig
from iiwa_wipe.sim.env import ENV_ID, TABLE1_PLATE, WipeEnv
from iiwa_wipe.sim.trial.build import setup_trial
from iiwa_wipe.sim.trial.loop import run_trial

SHORT = {**TABLE1_PLATE, "wipe": {"duration_s": 0.3}}


@pytest.mark.parametrize("action", ["tip_velocity", "joint_velocity"])
def test_the_env_passes_gymnasiums_checker(action):
    env = WipeEnv(SHORT, action=action)
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == ((3,) if action == "tip_velocity" else (7,))


def test_the_env_is_registered():
    env = gymnasium.make(ENV_ID, config=SHORT)
    obs, info = env.reset(seed=1000)
    assert set(obs) >= {"q", "tip_pos", "wrist_force", "gamma", "vn", "contact"} and info["contact_onsets"] == 0
    env.close()


@pytest.mark.timeout(120)
def test_importing_the_package_registers_the_envs_with_the_trials_own_length():
    """`import iiwa_wipe` alone registers them (a fresh process: nothing else imported)."""
    import subprocess
    import sys

    code = (
        "import gymnasium as gym, iiwa_wipe\n"
        "spec = gym.spec('iiwa_wipe/Wipe-v0')\n"
        "print(spec.max_episode_steps, gym.spec('iiwa_wipe/WipeFender-v0').kwargs)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=100)
    assert done.returncode == 0, done.stderr
    steps, kwargs = done.stdout.split(" ", 1)
    from iiwa_wipe import MAX_EPISODE_STEPS

    cfg = TrialConfig.model_validate(TABLE1_PLATE)
    ticks = int(np.ceil((cfg.approach_timeout_s + cfg.after_contact_s) / cfg.control_dt_s)) + 1  # the loop's own bound
    assert int(steps) == MAX_EPISODE_STEPS == ticks and "fender" in kwargs


def test_reset_options_dt_model_data_and_a_light_info():
    env = gymnasium.make("iiwa_wipe/WipeFender-v0").unwrapped
    assert env.dt == 0.005 and env.metadata["render_fps"] == 200 and env.model.nq >= 7
    obs, _ = env.reset(seed=3, options={"surface_error_m": 0.002, "wipe": {"duration_s": 0.1}})
    assert env._cfg.surface_error_m == 0.002 and env._cfg.scene == "fender" and env.data is not None
    with pytest.raises(ValueError, match="robot"):
        env.reset(seed=3, options={"robot": "panda"})
    env.reset(seed=3, options={"approach_timeout_s": 0.05})
    while True:
        obs, _, terminated, truncated, info = env.step(np.zeros(3))
        if terminated or truncated:
            break
    import pickle

    assert "result" not in info and len(pickle.dumps(info)) < 5000  # small enough for vector-env workers
    assert all(isinstance(v, int | float | str | bool | type(None)) for v in info["metrics"].values())
    keep = WipeEnv(SHORT, keep_result=True)
    keep.reset(seed=3, options={"approach_timeout_s": 0.05})
    while True:
        _, _, terminated, truncated, info = keep.step(np.zeros(3))
        if terminated or truncated:
            break
    assert info["result"].physics.time_s.size > 0


RENDER = """
import gymnasium as gym, iiwa_wipe, numpy as np
env = gym.make("iiwa_wipe/Wipe-v0", render_mode="rgb_array")
env.reset(seed=1000)
for _ in range(5):
    env.step(np.zeros(3))
frame = env.render()
print(frame.shape, frame.dtype, int(frame.std() > 5))
"""


@pytest.mark.timeout(200)
def test_an_rgb_frame_renders_off_screen():
    """With MUJOCO_GL=egl (or osmesa), `render_mode="rgb_array"` gives the wipe camera's frame."""
    import os
    import subprocess
    import sys

    reasons = []
    for gl in ("egl", "osmesa"):
        env = {**os.environ, "MUJOCO_GL": gl, "PYOPENGL_PLATFORM": gl}
        done = subprocess.run([sys.executable, "-c", RENDER], capture_output=True, text=True, env=env, timeout=90)
        if done.returncode == 0:
            assert done.stdout.split()[-5:] == ["(480,", "640,", "3)", "uint8", "1"], done.stdout
            return
        reasons.append(f"{gl}: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else done.returncode}")
    pytest.skip("no off-screen OpenGL here (" + "; ".join(reasons) + ")")


def _drive_with_the_modulated_ds(env, seed):
    obs, _ = env.reset(seed=seed)
    ds = setup_trial(env.unwrapped._cfg).controller  # a fresh modulated DS, the agent's own
    dt = env.unwrapped._cfg.control_dt_s
    total, steps, onsets = 0.0, 0, 0
    while True:
        t = steps * dt  # the tick's time as the loop counts it (k dt, not a sum of dt)
        out = ds.step(obs["x_cmd"], obs["v_cmd"], bool(obs["contact"][0]), t, float(obs["force_n"][0]), dt)
        obs, reward, terminated, truncated, info = env.step(obs["v_cmd"] + out.state.accel * dt)
        total, steps, onsets = total + reward, steps + 1, onsets + info["contact_onsets"]
        if terminated or truncated:
            assert onsets == info["metrics"]["contact_onsets"]  # the env's count is the trial's
            return info, total, steps, terminated


def test_the_modulated_ds_through_the_actions_gives_run_trials_trial():
    """The agent steps the DS as the semi-implicit loop does (v + a dt from the commanded tip): the
    same trial as run_trial with that integrator, bit for bit."""
    semi = {**SHORT, "modulation": {"integrator": "semi_implicit"}}
    env = WipeEnv(semi, keep_result=True)
    info, total, steps, terminated = _drive_with_the_modulated_ds(env, 1000)
    reference = run_trial(TrialConfig.model_validate({**semi, "seed": 1000}))
    assert terminated and info["metrics"] == json.loads(json.dumps(reference.metrics))
    assert np.array_equal(info["result"].physics.tip_pos_m, reference.physics.tip_pos_m)
    assert steps == reference.control.time_s.size
    assert total > 0  # it wipes without a bounce beyond the first touch
    info2, total2, _, _ = _drive_with_the_modulated_ds(env, 1000)
    assert info2["metrics"] == info["metrics"] and total2 == total  # same seed, same episode


def test_an_agent_with_the_exact_flow_meets_the_surface_at_delta():
    """An agent that keeps its own DS state and advances it by the law's flow (controllers/flow.py),
    commanding the tick's mean velocity, meets the plate at |delta|, as run_trial's exact loop does."""
    from iiwa_wipe.controllers.flow import advance

    env = WipeEnv(SHORT)
    obs, _ = env.reset(seed=1000)
    ds = setup_trial(env.unwrapped._cfg).controller
    dt = env.unwrapped._cfg.control_dt_s
    x, v = obs["x_cmd"], obs["v_cmd"]
    for k in range(2000):
        ds.step(x, v, bool(obs["contact"][0]), k * dt, float(obs["force_n"][0]), dt)
        x_next, v_next = advance(ds.tick_law(), x, v, dt)
        obs, _, terminated, truncated, info = env.step((x_next - obs["x_cmd"]) / dt)
        x, v = x_next, v_next
        if terminated or truncated:
            break
    reference = run_trial(TrialConfig.model_validate({**SHORT, "seed": 1000}))
    assert terminated
    assert info["metrics"]["pre_contact_normal_velocity"] == pytest.approx(-0.01, abs=0.002)
    assert info["metrics"]["pre_contact_normal_velocity"] == pytest.approx(
        reference.metrics["pre_contact_normal_velocity"], abs=1e-3
    )


def test_an_idle_agent_is_truncated_at_the_approach_timeout():
    env = WipeEnv({**SHORT, "approach_timeout_s": 0.2})
    env.reset(seed=3)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(np.zeros(3))
        if terminated or truncated:
            break
    assert truncated and not terminated and reward == 0.0 and info["metrics"]["time_to_contact"] is None
    with pytest.raises(ValueError, match="shape"):
        env.reset(seed=3)
        env.step(np.zeros(7))


def test_the_dm_env_form_steps_through_a_whole_episode():
    import dm_env

    from iiwa_wipe.env import WipeDmEnv

    env = WipeDmEnv({**SHORT, "approach_timeout_s": 0.1}, seed=3)
    assert isinstance(env, dm_env.Environment)
    ts = env.reset()
    assert ts.first() and set(ts.observation) == set(env.observation_spec())
    spec = env.action_spec()
    assert spec.shape == (3,) and spec.dtype == np.float32
    spec.validate(np.zeros(3, dtype=np.float32))  # a float32 action is the spec's
    steps = 0
    while not ts.last():
        ts = env.step(np.zeros(spec.shape, dtype=np.float32))
        steps += 1
        for k, s in env.observation_spec().items():
            s.validate(ts.observation[k])
    assert ts.step_type == dm_env.StepType.LAST and ts.discount == 1.0  # truncated: not a failure
    assert steps == 20 and env.reset().first()  # 0.1 s of 5 ms ticks, then a new episode


HEADLESS = """
import gymnasium, numpy as np
import iiwa_wipe
from gymnasium.utils.env_checker import check_env
from iiwa_wipe.sim.viewer import ViewerUnavailable

env = gymnasium.make("iiwa_wipe/Wipe-v0")
assert "human" not in env.unwrapped.metadata["render_modes"], env.unwrapped.metadata
check_env(env.unwrapped)  # default arguments: it makes an env for every listed render mode
try:
    gymnasium.make("iiwa_wipe/Wipe-v0", render_mode="human")
except ViewerUnavailable as exc:
    assert "no display" in str(exc)
else:
    raise AssertionError("render_mode='human' without a display did not raise")
rgb = gymnasium.make("iiwa_wipe/Wipe-v0", render_mode="rgb_array", width=320, height=200, camera_name="wipe")
rgb.reset(seed=0)
frame = rgb.render()
assert frame.shape == (200, 320, 3) and frame.dtype == np.uint8 and frame.std() > 0
depth = gymnasium.make("iiwa_wipe/Wipe-v0", render_mode="depth_array", width=80, height=60, camera_id=0)
depth.reset(seed=0)
d = depth.render()
assert d.shape == (60, 80) and d.dtype == np.float32 and 0 < d.min() < d.max()
print("headless: alive")
"""


@pytest.mark.timeout(300)
def test_headless_check_env_passes_and_human_mode_raises_without_ending_the_process():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")} | {"MUJOCO_GL": "egl"}
    out = subprocess.run([sys.executable, "-c", HEADLESS], env=env, capture_output=True, text=True, timeout=280)
    assert out.returncode == 0 and out.stdout.strip().endswith("headless: alive"), out.stdout + out.stderr


def test_a_bad_camera_or_size_is_refused_by_name():
    with pytest.raises(ValueError, match="camera_name 'nope': the scene's cameras are"):
        WipeEnv(render_mode="rgb_array", camera_name="nope")
    with pytest.raises(ValueError, match="not both"):
        WipeEnv(render_mode="rgb_array", camera_name="wipe", camera_id=0)
    with pytest.raises(ValueError, match="at most 1920 x 1080"):
        WipeEnv(render_mode="rgb_array", width=4000)


@pytest.mark.timeout(600)
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_runs_one_trial_an_env(mode):
    import gymnasium as gym

    envs = gym.make_vec("iiwa_wipe/Wipe-v0", num_envs=2, vectorization_mode=mode)
    try:
        obs, _ = envs.reset(seed=5)
        assert obs["q"].shape == (2, 7) and not np.allclose(obs["q"][0], obs["q"][1])  # seeds 5 and 6
        obs, reward, terminated, truncated, _ = envs.step(np.zeros((2, 3)))
        assert reward.shape == (2,) and np.all(np.isfinite(obs["tip_pos"])) and not terminated.any()
    finally:
        envs.close()
