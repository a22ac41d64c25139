"""Closed-loop behaviour on the feasible tasks and the paper's claims, measured and pinned.

Bounds are measured figures with margin; none comes from the paper's Table 4. The figures
themselves are the quick suite's (``hfv-bench run --quick``: median theta IAE on ``pitch-hybrid``,
seeds 0-7, repair 0.00317, LQR 0.00394, PID 0.0089 rad s), computed by :mod:`hfv_gym.metrics`.
"""

from __future__ import annotations

import numpy as np
import pytest
from baselines_support import draw_for, make_env, rollout, step_metrics

from baselines import make_controller
from baselines.gains import RepairGains
from hfv_gym import linear_model

IY0 = 65073.8
DEG = np.pi / 180


def rms(v) -> float:
    return float(np.sqrt(np.mean(np.square(v))))


@pytest.fixture(scope="module")
def design():
    return make_env("pitch-hybrid").unwrapped.design_model()


BOUNDS = {  # iae (rad s), settling 2 % (s), overshoot (%), steady-state error (rad)
    "repaired-hybrid-ndi": (0.0035, 0.25, 1.5, 2e-4),
    "lqr-integral": (0.0045, 0.30, 1.5, 3e-4),
    "pid-cascade": (0.011, 0.30, 2.0, 6e-4),
}


@pytest.mark.parametrize("name", list(BOUNDS))
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_theta_step_on_pitch_hybrid(name, seed, design):
    """Inertia +-20 %, the eq-82 disturbance, d_mu* = 1 deg, morph at 8.5 s: the step settles
    and stays in the 2 % band through the morph."""
    run = rollout(make_controller(name, design), "pitch-hybrid", seed=seed)
    assert not run["terminated"] and len(run["t"]) == 2000
    m = step_metrics(run)
    iae, settling, overshoot, ss = BOUNDS[name]
    assert m["iae"] < iae
    assert m["settling"] < settling
    assert m["overshoot"] < overshoot
    assert m["ss_error"] < ss


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_repair_respects_the_limit_without_chattering(seed, design):
    run = rollout(make_controller("repaired-hybrid-ndi", design), "pitch-hybrid", seed=seed)
    delta = run["elevator"]
    limit = design.elevator_limit
    assert np.mean(np.abs(delta) >= limit - 1e-12) <= 0.01  # at most 1 % of steps at the limit
    after = run["t"] > 0.5
    assert np.abs(np.diff(delta[after])).sum() < 0.05  # rad over 19.5 s, morph included
    assert np.abs(np.diff(delta[after])).max() < 0.002  # no step-to-step jumps after the transient


def test_paper_ndis_do_not_track_theta(design):
    """The structural defect in behaviour: theta drifts far from theta_c on pitch-hybrid."""
    for name in ("ndi-nominal", "ndi-adaptive", "ndi-smo", "ndi-hybrid"):
        m = step_metrics(rollout(make_controller(name, design), "pitch-hybrid", seed=0))
        assert m["iae"] > 0.5 and m["settling"] == np.inf


# -- the sliding-mode observer (Fig 6) ------------------------------------------------------


def estimate_error(name: str, design, **draw_changes):
    run = rollout(make_controller(name, design), "paper-hybrid",
                  draw=draw_for("paper-hybrid", 0, **draw_changes), keep_state=True)  # fmt: skip
    t_obs = np.r_[0.0, run["t"][:-1]]
    keep = (t_obs > 1.0) & ((t_obs < 8.45) | (t_obs > 8.7))  # after convergence, off the morph
    err = run["diag"]["disturbance_estimate"] - run["obs_disturbance"]
    return run, err[keep], keep


@pytest.mark.parametrize("name,rms_bound,max_bound", [
    ("ndi-smo", 0.006, 0.012),  # measured RMS (1e-4, 4.2e-3, 3e-4), max (2e-3, 6.8e-3, 5.7e-3)
    ("repaired-hybrid-ndi", 0.001, 0.0015),  # measured max (3.8e-4, 3.5e-4, 7.2e-4)
])  # fmt: skip
def test_observer_estimate_converges_to_the_disturbance(name, rms_bound, max_bound, design):
    """With the nominal inertia and d_mu* = 0 the only mismatch is eq 82's d(t) (amplitude
    0.07): every component of the estimate follows it (the paper's Fig 6)."""
    _, err, _ = estimate_error(name, design, inertia=IY0, d_mu=0.0)
    for i in range(3):
        assert rms(err[:, i]) < rms_bound
        assert np.abs(err[:, i]).max() < max_bound


def test_observer_estimates_the_lumped_disturbance_under_the_hidden_inertia(design):
    """With the hidden inertia off nominal the observer estimates d plus the model mismatch
    ``(A_p - A) x + (B_p - B) u`` (computed here from the hidden truth), not d alone."""
    c = make_controller("ndi-smo", design)
    for seed in range(6):
        env = make_env("pitch-hybrid")
        env.reset(seed=seed)
        draw = env.unwrapped.draw
        if abs(draw.inertia / IY0 - 1.0) < 0.1:
            continue
        run = rollout(c, "pitch-hybrid", seed=seed, keep_state=True)
        x, dS = run["obs_state"], run["obs"][:, 12].astype(float) * design.params.dS_max
        u_prev = np.r_[0.0, run["elevator"][:-1]]
        A_p, B_p = linear_model(design.params, dS, draw.inertia, draw.d_mu)
        A, B = linear_model(design.params, dS, None, 0.0)
        lumped = run["obs_disturbance"] + np.einsum("nij,nj->ni", A_p - A, x)
        lumped += (B_p - B)[:, :, 0] * u_prev[:, None]
        t_obs = np.r_[0.0, run["t"][:-1]]
        keep = (t_obs > 1.0) & ((t_obs < 8.45) | (t_obs > 8.7))
        d_hat = run["diag"]["disturbance_estimate"][keep]
        to_lumped = rms(d_hat[:, 1] - lumped[keep, 1])
        to_d = rms(d_hat[:, 1] - run["obs_disturbance"][keep, 1])
        assert to_lumped < 0.7 * to_d
        return
    pytest.fail("no draw with the inertia 10 % off nominal among seeds 0-5")


def test_compensation_removes_the_matched_part(design):
    """u_o = -B+ d_hat (eq 76) cancels the disturbance's projection on B up to the observer's
    error (measured 8 %); the pitch-rate response to the disturbance drops sixfold, while the
    unmatched theta component still moves theta (the paper's scheme cannot cancel it)."""
    nominal, smo = (make_controller(n, design) for n in ("ndi-nominal", "ndi-smo"))
    base = {"inertia": IY0, "d_mu": 0.0}
    quiet = {**base, "disturbance_amplitude": (0.0, 0.0, 0.0)}
    response = {}
    for name, c in (("nominal", nominal), ("smo", smo)):
        with_d = rollout(c, "paper-hybrid", draw=draw_for("paper-hybrid", 0, **base),
                         keep_state=name == "smo")  # fmt: skip
        without = rollout(c, "paper-hybrid", draw=draw_for("paper-hybrid", 0, **quiet))
        response[name] = with_d["state"] - without["state"]
        if name == "smo":
            B_pinv = c.model.B_pinv(with_d["obs"][:, 12].astype(float) * design.params.dS_max)
            d, d_hat = with_d["obs_disturbance"], with_d["diag"]["disturbance_estimate"]
            later = np.r_[0.0, with_d["t"][:-1]] > 1.0
            matched = (B_pinv * d).sum(axis=1)[later]
            residual = (B_pinv * (d - d_hat)).sum(axis=1)[later]
            assert rms(residual) < 0.15 * rms(matched)
    assert rms(response["smo"][:, 1]) < 0.25 * rms(response["nominal"][:, 1])  # q: 0.0076 / 0.045
    assert rms(response["smo"][:, 2]) > 0.3 * rms(response["nominal"][:, 2])  # theta: 0.086 / 0.19


# -- the adaptive compensation ----------------------------------------------------------------


def test_adaptive_against_nominal_under_inertia(design):
    """The paper claims less oscillation with the adaptive NDI under inertia uncertainty.

    Measured: on ``paper-hybrid`` (inertia +-20 % and the disturbance, seeds 0-9) the RMS pitch
    rate is 0.0164 rad/s against 0.0448 for the nominal NDI, and its total variation 0.35
    against 0.81 rad: less oscillation, as claimed. But the same happens with the nominal
    inertia (0.0164 against 0.0451): Theta absorbs part of the matched disturbance. Without the
    disturbance (``paper-nominal`` with the inertia at 0.8 and 1.2 Iy0) the two are within 3 %:
    the literal NDI barely moves the elevator (under 2 % of its range), so the inertia has
    little to act on and the adaptation little to compensate.
    """
    nominal, adaptive = (make_controller(n, design) for n in ("ndi-nominal", "ndi-adaptive"))
    q_rms = {"nominal": [], "adaptive": []}
    tv = {"nominal": [], "adaptive": []}
    for seed in range(10):
        for key, c in (("nominal", nominal), ("adaptive", adaptive)):
            q = rollout(c, "paper-hybrid", seed=seed)["state"][:, 1]
            q_rms[key].append(rms(q))
            tv[key].append(np.abs(np.diff(q)).sum())
    assert np.mean(q_rms["adaptive"]) < 0.5 * np.mean(q_rms["nominal"])
    assert np.mean(tv["adaptive"]) < 0.6 * np.mean(tv["nominal"])
    # the same with the nominal inertia: the gain is disturbance absorption
    draw = draw_for("paper-hybrid", 0, inertia=IY0)
    n_q = rms(rollout(nominal, "paper-hybrid", draw=draw)["state"][:, 1])
    a_q = rms(rollout(adaptive, "paper-hybrid", draw=draw)["state"][:, 1])
    assert a_q < 0.5 * n_q
    # without the disturbance, no measurable difference
    for factor in (0.8, 1.2):
        draw = draw_for("paper-nominal", 0, inertia=IY0 * factor)
        n_q = rms(rollout(nominal, "paper-nominal", draw=draw)["state"][:, 1])
        a_q = rms(rollout(adaptive, "paper-nominal", draw=draw)["state"][:, 1])
        assert abs(a_q - n_q) < 0.03 * n_q


def test_repair_adaptation_changes_little(design):
    """In the repair the observer already absorbs the inertia mismatch as a lumped disturbance;
    the (deliberately slow) adaptation is measured to change the IAE by under 1 % on
    ``pitch-hybrid`` and not to add elevator activity under ``heldout`` noise."""
    on = make_controller("repaired-hybrid-ndi", design)
    off = make_controller("repaired-hybrid-ndi", design, gains=RepairGains(adapt=False))
    for seed in range(3):
        iae_on = step_metrics(rollout(on, "pitch-hybrid", seed=seed))["iae"]
        iae_off = step_metrics(rollout(off, "pitch-hybrid", seed=seed))["iae"]
        assert abs(iae_on - iae_off) < 0.01 * iae_off
    tv_on = [np.abs(np.diff(rollout(on, "heldout", seed=s)["elevator"])).sum() for s in range(4)]
    tv_off = [np.abs(np.diff(rollout(off, "heldout", seed=s)["elevator"])).sum() for s in range(4)]
    assert np.mean(tv_on) < 1.15 * np.mean(tv_off)


@pytest.mark.parametrize("scenario", ["train", "heldout"])
def test_repair_and_lqr_survive_the_randomised_scenarios(scenario, design):
    for name in ("repaired-hybrid-ndi", "lqr-integral", "pid-cascade"):
        for seed in range(2):
            run = rollout(make_controller(name, design), scenario, seed=seed)
            assert not run["terminated"], (name, seed)
            assert np.abs(run["state"][:, 2] - run["reference"][:, 2]).max() < 10 * DEG
