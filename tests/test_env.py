"""The Gymnasium environment: API conformance, determinism, events, tasks, bad input."""

from __future__ import annotations

import math
import os
import warnings

import cohesive_hopper_envs  # noqa: F401  (registers the environments)
import gymnasium as gym
import numpy as np
import pytest
from cohesive_hopper_envs import CohesiveHopperEnv, default_params, tasks
from conftest import tiny_env as tiny
from gymnasium.utils.env_checker import check_env, data_equivalence

ENV_ID = "cohesive_hopper_envs:CohesiveHopper-v1"
DOSE_ID = "cohesive_hopper_envs:CohesiveHopperDose-v1"


def test_registered_with_limits_and_vector_entry_point() -> None:
    for env_id in ("CohesiveHopper-v1", "CohesiveHopperDose-v1"):
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == 200
        assert spec.vector_entry_point == "cohesive_hopper_envs.vector_env:CohesiveHopperVectorEnv"
        assert spec.entry_point == "cohesive_hopper_envs.hopper_env:CohesiveHopperEnv"


@pytest.mark.parametrize("render_mode", [None, "rgb_array", "human"])
def test_gymnasium_check_env_every_render_mode(render_mode: str | None) -> None:
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    if render_mode == "human":
        pytest.importorskip("pygame")
    env = gym.make(ENV_ID, render_mode=render_mode, **tiny())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped)
    env.close()


def test_check_env_image_observations_and_dose_task() -> None:
    env = gym.make(DOSE_ID, obs_type="rgb", image_size=(36, 48), **tiny())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (36, 48, 3) and obs.dtype == np.uint8
    assert obs.std() > 0  # the hopper is drawn


def test_stable_baselines3_check_env() -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(ENV_ID, **tiny())
    sb3_check(env.unwrapped, warn=True)
    assert sb3 is not None


def rollout(env: gym.Env, seed: int, actions: list[float]) -> list[tuple]:
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for a in actions:
        step = env.step(np.array([a], np.float32))
        out.append(step)
        if step[2] or step[3]:
            break
    return out


def test_same_seed_same_episode_different_seed_differs() -> None:
    acts = [1.0, -1.0, 0.3, 1.0, 0.8, -0.2]
    a = rollout(gym.make(ENV_ID, **tiny()), 7, acts)
    b = rollout(gym.make(ENV_ID, **tiny()), 7, acts)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert data_equivalence(x, y, exact=True)
    c = rollout(gym.make(ENV_ID, **tiny()), 8, acts)
    assert not np.array_equal(a[0][0], c[0][0]) or not np.array_equal(a[-1][0], c[-1][0])
    assert a[0][4]["trial_seed"] != c[0][4]["trial_seed"]


def test_step_types_bounds_and_physics_info() -> None:
    env = gym.make(ENV_ID, **tiny())
    obs, info = env.reset(seed=3)
    core = env.unwrapped.core
    assert env.observation_space.contains(obs)
    for a, theta in ((-1.0, 5.0), (1.0, 90.0)):
        obs, r, te, tr, info = env.step(np.array([a], np.float32))
        assert type(r) is float and type(te) is bool and type(tr) is bool
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        # g_s = g_max sin(theta), with the default range [5, 90] degrees
        assert info["tilt_deg"] == pytest.approx(theta)
        assert info["g_s"] == pytest.approx(0.04 * math.sin(math.radians(theta)), rel=1e-12)
        assert obs[0] == pytest.approx(a)
    # delta = sqrt(F_c / (rho g pi R)): F_c from the library, the rest by hand
    from cohesive_hopper.model.cohesion import delta_over_d

    inter = core.params.interactions
    assert info["delta_over_d"] == pytest.approx(delta_over_d(inter, 0.04), rel=1e-9)
    assert info["w_over_delta"] == pytest.approx(3.0 / info["delta_over_d"], rel=1e-12)
    # the step is a whole number of engine steps, the nearest to the 5.0 asked for
    assert core.step_time == pytest.approx(core.n_sub * core.params.dt)
    assert abs(core.step_time - 5.0) <= core.params.dt / 2


def test_discharge_events_add_up() -> None:
    env = gym.make(ENV_ID, params=default_params(n=10, phi_c=0.0), backend="numpy", step_time=25.0)
    obs, info = env.reset(seed=5)
    total, steps, times, avalanches, ret = 0, 0, [], [], 0.0
    te = tr = False
    while not (te or tr):
        obs, r, te, tr, info = env.step(np.array([1.0], np.float32))
        steps += 1
        ret += r
        total += info["discharged"]
        assert len(info["exit_times"]) == info["discharged"]
        # exits of this step lie inside this step's time window (measured from the opening)
        assert np.all(np.asarray(info["exit_times"]) <= info["time"] + 1e-9)
        assert np.all(np.asarray(info["exit_times"]) > info["time"] - 25.0 - 1e-9)
        times.extend(info["exit_times"])
        avalanches.extend(info["avalanches"])
        assert obs[2] == pytest.approx(info["discharged"] / 10)
    # without cohesion, at full tilt, w/d = 3 and 10 droplets: the hopper empties
    assert te and not tr and info["emptied"] and total == 10 == info["n_discharged"]
    assert obs[1] == 0.0
    assert np.all(np.diff(times) >= 0)
    assert sum(avalanches) == 10  # the avalanches partition the discharged droplets
    # the return is the fraction discharged minus the per-step costs at sin(90 deg) = 1
    assert ret == pytest.approx(1.0 - steps * 0.005 * (1 + 4.0), rel=1e-9)


def test_rate_limited_tilt() -> None:
    env = gym.make(ENV_ID, max_tilt_rate=0.4, **tiny())  # 0.4 deg/time * ~5 time = ~2 deg/step
    env.reset(seed=2)
    dmax = 0.4 * env.unwrapped.core.step_time
    theta = 47.5  # initial_tilt 0 -> the middle of [5, 90]
    for a in (1.0, 1.0, -1.0, 0.0):
        _, _, _, _, info = env.step(np.array([a], np.float32))
        want = 5.0 + 0.5 * (a + 1) * 85.0
        theta = theta + float(np.clip(want - theta, -dmax, dmax))
        assert info["tilt_deg"] == pytest.approx(theta)


@pytest.mark.parametrize(
    "action",
    [
        np.array([1.5], np.float32),
        np.array([np.nan], np.float32),
        np.array([0.1, 0.2]),
        np.array([-1.0001]),
        "up",
    ],
)
def test_bad_actions_raise(action) -> None:
    env = gym.make(ENV_ID, **tiny())
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"task": "juggle"}, "task"),
        ({"theta_min_deg": 0.0}, "theta_min_deg"),
        ({"theta_min_deg": 60.0, "theta_max_deg": 30.0}, "theta_max_deg"),
        ({"step_time": -1.0}, "step_time"),
        ({"dose_target": 10}, "dose_target"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"obs_type": "graph"}, "obs_type"),
        ({"max_tilt_rate": 0.0}, "max_tilt_rate"),
        ({"clog_indicator_speed": 2.0}, "clog_indicator_speed"),
    ],
)
def test_bad_arguments_raise_before_work(kw: dict, name: str) -> None:
    args = tiny()
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        CohesiveHopperEnv(**args)


def test_the_protocols_clog_speed_is_a_scene_parameter_not_the_indicators() -> None:
    # the clog indicator's threshold is clog_indicator_speed; clog_speed is Params.protocol's
    with pytest.raises(TypeError, match=r"clog_speed is a scene parameter: pass params="):
        CohesiveHopperEnv(**tiny(), clog_speed=0.05)


def test_step_before_reset_raises() -> None:
    env = CohesiveHopperEnv(**tiny())
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))


def test_reward_functions_by_hand() -> None:
    # 2 of 40 out at half gravity: 2/40 - 0.005 (1 + 4 * 0.25)
    assert tasks.discharge_reward(2, 40, 0.5, 0.005, 4.0) == pytest.approx(0.05 - 0.01)
    assert tasks.dose_reward(18, 22, 20, 0.01) == pytest.approx(-0.01)  # 2 under -> 2 over
    assert tasks.dose_reward(10, 15, 20, 0.0) == pytest.approx(0.25)
    # the dose shaping telescopes: sum = (M - |M - n_end|) / M - steps * cost
    path = [0, 3, 9, 17, 21, 24]
    total = sum(tasks.dose_reward(a, b, 20, 0.01) for a, b in zip(path, path[1:], strict=False))
    assert total == pytest.approx((20 - 4) / 20 - 5 * 0.01)
    assert tasks.dose_done(20, 40, True, 20) and not tasks.dose_done(19, 40, True, 20)
    assert not tasks.dose_done(25, 40, False, 20) and tasks.dose_done(40, 40, False, 20)
    assert tasks.discharge_done(40, 40, False, 40) and not tasks.discharge_done(39, 40, True, 40)


def test_rgb_frame_shows_the_hopper() -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array", render_size=(160, 120), **tiny())
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    from cohesive_hopper.render.scene import BACKGROUND

    assert (np.any(frame != BACKGROUND, axis=-1)).mean() > 0.05


def test_settled_packing_is_static_and_independent_of_batch_and_cache() -> None:
    from cohesive_hopper_envs import core as core_mod

    p = default_params(n=10)
    core = core_mod.HopperCore(1, p, "numpy")
    core_mod.settled_packing.cache_clear()
    both = core.settle([11, 12])
    core_mod.settled_packing.cache_clear()
    alone = core.settle([12])
    np.testing.assert_array_equal(both.pos[1], alone.pos[0])
    np.testing.assert_array_equal(both.vel[1], alone.vel[0])
    assert core.settle([12]).pos is not None and np.array_equal(core.settle([12]).pos, alone.pos)
    # settled: every droplet slower than settle_speed * g_s; then the exit is open
    speed = np.hypot(both.vel[..., 0], both.vel[..., 1])
    assert speed.max() < p.protocol.settle_speed * core.g_settle
    assert not both.floor.any() and (both.phase == 1).all()
    assert (both.pos[..., 1] > 0).all() and both.n_exited.sum() == 0


def test_baseline_controllers_on_crafted_observations() -> None:
    from cohesive_hopper_envs import baselines

    obs = np.zeros((4, 12), np.float32)
    obs[:, 5] = np.array([10, 1, 3, 0]) / 40  # droplets still to deliver
    obs[2, 4] = 1.0  # sub-env 2 is clogged short of the target
    a = baselines.valve(40, lead=1)(obs)[:, 0]
    assert a.tolist() == [1.0, -1.0, 1.0, -1.0]
    assert baselines.tilt_action(5.0) == -1.0 and baselines.tilt_action(90.0) == 1.0
    assert baselines.tilt_action(47.5) == pytest.approx(0.0)
    obs = np.zeros((3, 12), np.float32)
    obs[1, 4] = 1.0
    obs[2, 3] = 0.5
    b = baselines.clog_breaker(30.0)(obs)[:, 0]
    assert b[0] == pytest.approx(baselines.tilt_action(30.0)) and b[1] == 1.0 and b[2] == 1.0


def test_record_video_wrapper() -> None:
    pytest.importorskip("moviepy")
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        env = gym.wrappers.RecordVideo(
            gym.make(ENV_ID, render_mode="rgb_array", render_size=(96, 64), **tiny()),
            d,
            episode_trigger=lambda e: True,
            disable_logger=True,
        )
        env.reset(seed=0)
        for _ in range(3):
            env.step(np.array([1.0], np.float32))
        env.close()
        assert any(f.endswith(".mp4") for f in os.listdir(d))


def test_env_on_the_compiled_backend_tracks_the_reference() -> None:
    pytest.importorskip("numba")
    from cohesive_hopper_envs import default_backend

    assert default_backend() == "numba"
    args = tiny(settle_max_time=20.0)
    ref = CohesiveHopperEnv(**{**args, "backend": "numpy"})
    fast = CohesiveHopperEnv(**{**args, "backend": "numba"})
    o1, _ = ref.reset(seed=4)
    o2, _ = fast.reset(seed=4)
    # the two engines agree closely over short horizons (the flow is chaotic over long ones)
    np.testing.assert_allclose(o2, o1, atol=1e-5)
    for a in (1.0, -1.0):
        o1, r1, *_ = ref.step(np.array([a], np.float32))
        o2, r2, *_ = fast.step(np.array([a], np.float32))
        np.testing.assert_allclose(o2, o1, atol=1e-5)
        assert r2 == pytest.approx(r1, abs=1e-9)


def test_image_observations_show_the_applied_tilt_in_the_gauge() -> None:
    import dataclasses

    from cohesive_hopper.render import rasterize
    from cohesive_hopper.render.scene import BACKGROUND, gauge_frame, scene_bounds, world_to_pixel

    env = CohesiveHopperEnv(obs_type="rgb", max_tilt_rate=0.5, **tiny())
    env.reset(seed=0)
    env.step(np.array([1.0], np.float32))
    core = env.core
    h, w = core.image_size
    assert (h, w) == (72, 96)
    snap = env.get_state()
    frames = {}
    for theta in (10.0, 12.0, 47.5, 85.0):  # same state, only the applied tilt differs
        arrays = {**snap.core.arrays, "tilt": np.array([theta])}
        env.set_state(dataclasses.replace(snap, core=dataclasses.replace(snap.core, arrays=arrays)))
        frames[theta] = core.observe()[0]
    # the gauge's box in pixels: the quarter disc of the needle, one pixel of margin
    x, y, ln = gauge_frame(core.sim)
    s, ox, oy = world_to_pixel(scene_bounds(core.sim), w, h)
    u0, u1 = int(np.floor(x * s + ox)) - 2, int(np.ceil((x + ln) * s + ox)) + 2
    v0, v1 = int(np.floor(oy - (y + ln) * s)) - 2, int(np.ceil(oy - y * s)) + 2
    inside = np.zeros((h, w), bool)
    inside[max(v0, 0) : v1, max(u0, 0) : u1] = True
    assert inside.mean() < 0.2
    thetas = list(frames)
    for a in range(len(thetas)):
        for b in range(a + 1, len(thetas)):
            diff = np.any(frames[thetas[a]] != frames[thetas[b]], axis=-1)
            assert diff.any(), (thetas[a], thetas[b])  # 2 degrees apart still differ
            assert not diff[~inside].any()
    # outside the gauge, the image is the gauge-less picture of the hopper
    plain = rasterize(core.scene(0, overlay=False, gauge=False), w, h)
    for f in frames.values():
        np.testing.assert_array_equal(f[~inside], plain[~inside])
        assert np.any(f[~inside] != BACKGROUND, axis=-1).mean() > 0.05  # walls and droplets
    # and the observation of a step carries the gauge of the applied tilt
    obs, *_ = env.step(np.array([-1.0], np.float32))
    want = rasterize(core.scene(0, overlay=False), w, h)
    np.testing.assert_array_equal(obs, want)
