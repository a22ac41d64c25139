"""HFVWingedCone-v0 (issue 16.4): the API, the single env as the vector env at N = 1, the draws
and the noise of HFV-v1, the RK4 step against solve_ivp, bad input, design models."""

import dataclasses
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.integrate import solve_ivp

import hfv_gym
from hfv_gym import streams
from hfv_gym.env import HFVEnv
from hfv_gym.scenarios import SCENARIOS
from hfv_gym.winged_cone import step as kernel
from hfv_gym.winged_cone.dynamics import engine_acceleration, servo_acceleration, vehicle_rates
from hfv_gym.winged_cone.env import WingedConeEnv
from hfv_gym.winged_cone.vector_env import AUTOTHROTTLE, MORPH_SETTLED, WingedConeVectorEnv

ID = hfv_gym.ENV_ID_WINGED_CONE


def _pd(obs):
    """A gentle pitch PD on the observation (deg): keeps the vehicle near trim, no saturation."""
    e_theta, q, alpha = obs[..., 8], obs[..., 1], obs[..., 0]
    return np.clip(0.05 * (-1.0 * e_theta - 1.5 * q - 0.5 * alpha), -1, 1).astype(np.float32)


@pytest.mark.parametrize("scenario", ["pitch-hybrid", "pitch-actuated", "train-actuated"])
def test_gymnasium_check_env(scenario):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(ID, scenario=scenario).unwrapped, skip_render_check=True)


def test_the_observation_and_info_are_hfv_v1s_plus_the_flight():
    env = gym.make(ID, scenario="pitch-hybrid")
    obs, info = env.reset(seed=0)
    assert env.unwrapped.observation_labels == hfv_gym.OBSERVATION_LABELS
    assert obs.shape == (18,) and obs[5] == pytest.approx(3.27)
    ref = HFVEnv(scenario="pitch-hybrid").reset(seed=0)[1]
    assert set(ref) <= set(info)
    assert info["airspeed"] == 15060.0 and info["altitude"] == 110000.0


@pytest.mark.parametrize("scenario", ["pitch-hybrid", "pitch-actuated", "train"])
def test_the_single_env_is_the_vector_env_at_n_1_and_seeds_match(scenario):
    n, seed = 3, 7
    venv = WingedConeVectorEnv(num_envs=n, scenario=scenario)
    vobs, _ = venv.reset(seed=seed)
    singles = [WingedConeEnv(scenario=scenario) for _ in range(n)]
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    rng = np.random.default_rng(0)
    for _ in range(150):
        assert np.array_equal(vobs, np.stack(sobs))
        a = _pd(vobs)[:, None] + rng.normal(0, 0.05, (n, 1)).astype(np.float32)
        vobs, vr, vte, vtr, _ = venv.step(a)
        out = [e.step(a[i]) for i, e in enumerate(singles)]
        sobs = [o[0] for o in out]
        assert np.array_equal(vr, [o[1] for o in out])


def test_the_episodes_are_drawn_as_in_hfv_v1():
    ours = WingedConeEnv(scenario="train")
    theirs = HFVEnv(scenario="train")
    for seed in (0, 5):
        ours.reset(seed=seed)
        theirs.reset(seed=seed)
        a, b = ours.draw, theirs.draw
        assert a.d_mu == b.d_mu and a.morph_time == b.morph_time
        assert a.command_times == b.command_times and a.command_values == b.command_values
        assert a.morph_amplitude / ours.config.params.dS_max == pytest.approx(
            b.morph_amplitude / theirs.config.params.dS_max, rel=1e-12
        )
        assert a.inertia / ours.config.params.Iy0 == pytest.approx(
            b.inertia / theirs.config.params.Iy0, rel=1e-12
        )


def test_the_noise_is_the_streams_bit_for_bit():
    keys = streams.noise_keys(np.array([3, 11]), np.array([0, 4]))
    assert kernel.noise_key(3, 0) == keys[0] and kernel.noise_key(11, 4) == keys[1]
    h = kernel._mix(keys[1] ^ (np.uint64(17) + kernel._GOLDEN))
    expected = streams.normals(keys[1:], np.array([17]))[0]
    assert [kernel._normal(h, ch) for ch in range(3)] == expected.tolist()


def _reference(env, actions, x_final_steps):
    """The episode integrated by solve_ivp (DOP853, rtol 1e-11) with the env's actions, the
    same autothrottle (a PI at the control rate) and the same dS(t), d(t); the interval of a
    step is split at the morph's start (eq 80 has a kink there)."""
    u = env.unwrapped
    cfg, t, draw = u.config, u.trim, u.draw
    dt, limit = cfg.dt, cfg.elevator_limit
    servo = cfg.actuator
    ratio = draw.inertia / cfg.params.Iy0
    amp = np.array(draw.disturbance_amplitude)
    tm, A_m, rate = draw.morph_time, draw.morph_amplitude, cfg.morph_rate

    def f(time, y, beta_c, c):
        V, g, h, a, q, b, bd, d, dd = y
        dS = 0.0 if time < tm else A_m * math.tanh(rate * (time - tm))
        s = math.sin(draw.disturbance_frequency * time + draw.disturbance_phase)
        r = vehicle_rates(
            V,
            g,
            h,
            a,
            q,
            b,
            t.delta_e + d,
            1.0 + dS / cfg.params.S,
            ratio,
            0.0,
            amp[0] * s,
            amp[1] * s,
            amp[2] * s,
        )
        out = [*r, bd, engine_acceleration(b, bd, beta_c), 0.0, 0.0]
        if not servo.ideal:
            w, z = draw.actuator_frequency, servo.damping
            out[7:] = [
                dd,
                servo_acceleration(d, dd, c, draw.actuator_rate_limit, w / (2 * z), 2 * z * w),
            ]
        return out

    x0 = draw.x0
    y = np.array(
        [t.V, draw.d_mu + x0[2] - x0[0], t.h, t.alpha + x0[0], x0[1], t.beta, 0.0, 0.0, 0.0]
    )
    v_int = 0.0
    states = []
    for k, a in enumerate(actions):
        c = float(np.clip(a, -1, 1)) * limit
        if servo.ideal:
            y[7] = c
        err = t.V - y[0]
        beta_c = t.beta + AUTOTHROTTLE.kp * err + AUTOTHROTTLE.ki * v_int
        v_int += err * dt
        t0, t1 = k * dt, (k + 1) * dt
        cuts = [t0] + ([tm] if t0 < tm < t1 else []) + [t1]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            y = solve_ivp(
                f, (lo, hi), y, method="DOP853", rtol=1e-11, atol=1e-12, args=(beta_c, c)
            ).y[:, -1]
        if k + 1 in x_final_steps:
            states.append(y.copy())
    return states


@pytest.mark.parametrize("scenario, tolerance", [("pitch-hybrid", 1e-8), ("pitch-actuated", 1e-6)])
def test_the_rk4_step_agrees_with_solve_ivp(scenario, tolerance):
    """RK4 at the default substeps (dt = 10 ms ideal, 5 ms with the servo; 0.2 ms over the
    morph at 8.5 s) against solve_ivp over 10 s: the stated error (docs/winged-cone.md)."""
    env = gym.make(ID, scenario=scenario)
    obs, info = env.reset(seed=1)
    steps, actions, ours = 1000, [], []
    for _ in range(steps):
        a = _pd(obs)
        actions.append(float(a))
        obs, _, terminated, _, info = env.step(np.array([a]))
        assert not terminated
        S = env.unwrapped._batch._S[0]
        ours.append(S[:9].copy())
    checks = (200, 500, 850, 1000)
    ref = _reference(env, actions, checks)
    for k, y in zip(checks, ref):
        mine = ours[k - 1]
        angles = np.abs(mine[[1, 3, 4, 7]] - y[[1, 3, 4, 7]]).max()  # gamma, alpha, q, delta
        assert angles < tolerance, (k, angles)
        assert abs(mine[0] - y[0]) < 1e3 * tolerance and abs(mine[2] - y[2]) < 1e4 * tolerance


def test_a_non_finite_state_ends_the_episode_and_says_so():
    env = WingedConeEnv(scenario="pitch-nominal")
    env.reset(seed=0)
    draw = env.draw
    import dataclasses

    env.reset(seed=0, options={"draw": dataclasses.replace(draw, inertia=1e-300)})
    with pytest.warns(RuntimeWarning, match="non-finite state"):
        for _ in range(5):
            _, _, terminated, _, info = env.step(np.ones(1, np.float32))
            if terminated:
                break
    assert terminated


def test_the_design_model_is_the_wc_m15_preset_and_lqr_flies_it():
    from baselines import make_controller

    env = WingedConeEnv(scenario="pitch-hybrid")
    design = env.design_model()
    assert design.params == hfv_gym.PRESETS["wc-m15"]
    controller = make_controller("lqr-integral", design)
    obs, _ = env.reset(seed=0)
    state, start = None, True
    for _ in range(500):
        action, state = controller.predict(obs, state, np.array([start]))
        start = False
        obs, _, terminated, truncated, info = env.step(np.asarray(action, np.float32).reshape(1))
        if terminated or truncated:
            break
    assert np.isfinite(obs).all()


def _bad(**kwargs):
    return WingedConeEnv(**kwargs)


def _step(action):
    env = WingedConeEnv()
    env.reset(seed=0)
    return env.step(action)


BAD = [
    ("condition", lambda: _bad(condition="mars"), "'mars'"),
    ("throttle", lambda: _bad(throttle="full"), "'full'"),
    ("elevator_lift", lambda: _bad(elevator_lift="yes"), "'yes'"),
    ("substeps zero", lambda: _bad(substeps=0), "substeps.*0"),
    ("substeps float", lambda: _bad(substeps=1.5), "substeps.*1.5"),
    ("scenario", lambda: _bad(scenario="nope"), "'nope'"),
    ("dt", lambda: _bad(dt=-0.01), "dt.*-0.01"),
    ("sensor noise", lambda: _bad(sensor_noise=-1.0), "-1.0"),
    ("render mode", lambda: _bad(render_mode="human"), "'human'"),
    ("autoreset", lambda: WingedConeVectorEnv(autoreset_mode="Sometimes"), "'Sometimes'"),
    ("num_envs", lambda: WingedConeVectorEnv(num_envs=0), "num_envs.*0"),
    ("seed", lambda: WingedConeEnv().reset(seed=-1), "-1"),
    ("seed float", lambda: WingedConeEnv().reset(seed=1.5), "1.5"),
    ("options", lambda: WingedConeEnv().reset(options={"foo": 1}), "foo"),
    ("action nan", lambda: _step(np.array([math.nan])), "nan"),
    ("action shape", lambda: _step(np.zeros(2)), r"shape \(2,\)"),
    ("vector action inf", lambda: _vstep(np.array([[0.0], [np.inf]])), "inf at index 1"),
]


def _vstep(actions):
    venv = WingedConeVectorEnv(num_envs=2)
    venv.reset(seed=0)
    return venv.step(actions)


@pytest.mark.parametrize("name, call, pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_refused_naming_the_value(name, call, pattern):
    with pytest.raises(ValueError, match=pattern):
        call()


def test_step_before_reset_and_after_the_end_raise():
    with pytest.raises(RuntimeError, match="reset"):
        WingedConeEnv().step(np.zeros(1, np.float32))
    env = WingedConeEnv(scenario="pitch-nominal", alpha_limit_deg=0.5)
    env.reset(seed=0)
    for _ in range(3000):
        _, _, terminated, truncated, _ = env.step(np.ones(1, np.float32))
        if terminated or truncated:
            break
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))


def test_the_morph_settles_within_the_stated_window():
    assert MORPH_SETTLED / 1000.0 == pytest.approx(0.008)


@pytest.mark.parametrize("kwargs", [{"condition": "table2"}, {"elevator_lift": True},
                                    {"throttle": "trim"}])  # fmt: skip
def test_the_other_conditions_and_options_fly_and_design_at_their_trim(kwargs):
    import dataclasses

    from hfv_gym.winged_cone import linear_preset

    env = WingedConeEnv(scenario="pitch-nominal", **kwargs)
    design, built = env.design_model().params, linear_preset(env.trim)
    for field in dataclasses.fields(built):
        assert getattr(design, field.name) == pytest.approx(getattr(built, field.name), rel=1e-12)
    obs, info = env.reset(seed=0)
    assert info["airspeed"] == env.trim.V and info["altitude"] == env.trim.h
    for _ in range(50):
        obs, _, terminated, _, info = env.step(np.zeros(1, np.float32))
    assert np.isfinite(obs).all() and not terminated
    if kwargs.get("throttle") == "trim":
        assert info["throttle"] == pytest.approx(env.trim.beta, rel=1e-6)


# -- autoresets: SAME_STEP (stable-baselines3's convention) against fresh single envs ------------

#: 0.4 s episodes: several truncations in a short test.
SHORT = dataclasses.replace(SCENARIOS["train"], name="short-train", duration=0.4)
#: A tight alpha limit, so that the hard-pushed sub-environment 0 also ends by termination.
TIGHT = {"alpha_limit_deg": 1.0}


@pytest.mark.parametrize("mode", ["same_step", "next_step"])
def test_autoresets_follow_fresh_single_envs_of_the_right_seed(mode):
    """Each sub-environment against its own single env, reset with seed ``s + i`` and then
    without a seed (the stream's next episode) whenever its episode ends. SAME_STEP: the step
    that ends an episode returns its reward and flags, the last observation and info in
    ``final_obs`` / ``final_info`` (and the masks), the next episode's first observation and
    info in their place. NEXT_STEP: the end is returned as such, the reset one step later with
    reward 0."""
    n, seed = 3, 21
    venv = WingedConeVectorEnv(num_envs=n, scenario=SHORT, autoreset_mode=mode, **TIGHT)
    singles = [WingedConeEnv(scenario=SHORT, **TIGHT) for _ in range(n)]
    obs, info = venv.reset(seed=seed)
    s_obs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    rng = np.random.default_rng(5)
    ends = {"terminated": 0, "truncated": 0}
    restart = np.zeros(n, dtype=bool)  # NEXT_STEP: this step is the sub-environment's reset
    for _ in range(200):
        assert np.array_equal(obs, np.stack(s_obs))
        a = np.clip(_pd(obs)[:, None] + rng.normal(0, 0.3, (n, 1)), -1, 1).astype(np.float32)
        a[0] = 1.0  # pushed hard: ends by termination
        obs, reward, terminated, truncated, info = venv.step(a)
        ended = terminated | truncated
        if mode == "same_step":
            assert ("final_obs" in info) == ended.any()
        else:
            assert "final_obs" not in info
        for i, env in enumerate(singles):
            if restart[i]:  # NEXT_STEP's reset step: the single env's fresh episode
                s_obs[i], s_info = env.reset()
                assert reward[i] == 0.0 and not ended[i]
                assert info["t"][i] == 0.0
                np.testing.assert_array_equal(info["state"][i], s_info["state"])
                continue
            s_obs[i], s_reward, s_term, s_trunc, s_info = env.step(a[i])
            assert (reward[i], terminated[i], truncated[i]) == (s_reward, s_term, s_trunc)
            if not (s_term or s_trunc):
                np.testing.assert_array_equal(info["state"][i], s_info["state"])
                continue
            ends["terminated" if s_term else "truncated"] += 1
            if mode == "same_step":
                assert info["_final_obs"][i] and info["_final_info"][i]
                np.testing.assert_array_equal(info["final_obs"][i], s_obs[i])
                for key in ("t", "state", "reference", "airspeed"):
                    np.testing.assert_array_equal(info["final_info"][key][i], s_info[key])
                s_obs[i], s_info = env.reset()  # no seed: the next episode of seed + i's stream
                assert info["t"][i] == 0.0
                np.testing.assert_array_equal(info["state"][i], s_info["state"])
                np.testing.assert_array_equal(info["reference"][i], s_info["reference"])
            else:
                restart[i] = True
        restart = ended.copy() if mode == "next_step" else np.zeros(n, dtype=bool)
        if "final_obs" in info:
            np.testing.assert_array_equal(info["_final_obs"], ended)
    assert ends["terminated"] >= 2 and ends["truncated"] >= 4  # both kinds of end, repeatedly


def test_the_sb3_adapter_runs_the_winged_cone():
    """plant="winged-cone": the winged cone's SAME_STEP env behind the same adapter, whose
    terminal observations and restarts are the native env's."""
    pytest.importorskip("stable_baselines3")
    from hfv_gym.sb3 import HFVSB3VecEnv

    sb3_env = HFVSB3VecEnv(num_envs=2, plant="winged-cone", scenario=SHORT, **TIGHT)
    assert isinstance(sb3_env.venv, WingedConeVectorEnv)
    native = WingedConeVectorEnv(num_envs=2, scenario=SHORT, autoreset_mode="same_step", **TIGHT)
    sb3_env.seed(8)
    obs = sb3_env.reset()
    obs_n, _ = native.reset(seed=8)
    dones_seen = 0
    for _ in range(100):
        assert np.array_equal(obs, obs_n)
        a = np.clip(_pd(obs)[:, None], -1, 1).astype(np.float32)
        obs, reward, dones, infos = sb3_env.step(a)
        obs_n, reward_n, term, trunc, info = native.step(a)
        assert np.array_equal(reward, reward_n.astype(np.float32))
        assert np.array_equal(dones, term | trunc)
        for i in np.flatnonzero(dones):
            np.testing.assert_array_equal(infos[i]["terminal_observation"], info["final_obs"][i])
            assert infos[i]["TimeLimit.truncated"] == bool(trunc[i] and not term[i])
            dones_seen += 1
    assert dones_seen >= 4
    assert sb3_env.env_method("design_model", indices=[1])[0] == native.design_model()
    with pytest.raises(ValueError, match="'mars'.*valid plants"):
        HFVSB3VecEnv(num_envs=1, plant="mars")


def test_stable_baselines3_check_env():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(gym.make(ID, scenario="pitch-hybrid"), warn=True)
