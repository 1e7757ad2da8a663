"""The practical bound under disturbance and noise, rigorous, cheap on stiff plants, checked on the whole arc.

References are independent of the package: closed forms evaluated in mpmath from the exact
doubles of the inputs, and dense exact samples of the engine's own runs (the arc, not the bound).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

import neurospike as ns
from neurospike.cli import main
from neurospike.theory import bound as bd
from neurospike.theory import l1_modal

PAPER_PLANT = ns.Plant([[1.0]], [[1.0]], [[1.0]])
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


# --------------------------------------------------------------------------- stiff plants


def _stiff_loop(fast: float = 100.0):
    plant = ns.Plant(np.diag([0.5, 0.0]), np.eye(2), np.eye(2))
    pairs = [ns.NeuronPair(alpha=0.501 * 0.05, mu=0.3, delta=0.05, output=0, input=0),
             ns.NeuronPair(alpha=fast * 0.02, mu=0.5, delta=0.02, output=1, input=1)]
    return plant, pairs


def _decoupled_exact(plant, pairs):
    """Exact ultimate bound of decoupled scalar symmetric loops (pair k on state k), in mpmath.

    x_k = eta_k + g s_k, eta_k' = lam eta_k + g (lam + mu) s_k with lam = a - g, s in [-Delta, Delta]
    with xi in [0, Delta]: eta_inf = 0 and the bound is
    Delta/2 * 2 (g + g |lam + mu| / |lam|) = alpha (1 + |lam + mu| / |lam|).
    """
    mp.mp.dps = 40
    out = []
    for k, p in enumerate(pairs):
        a = mp.mpf(float(plant.A[k, k]))
        g = mp.mpf(p.alpha[0]) / mp.mpf(p.delta[0])
        lam = a - g
        out.append(mp.mpf(p.alpha[0]) * (1 + abs(lam + mp.mpf(p.mu[0])) / abs(lam)))
    return out


def test_stiff_plant_is_tight_and_cheap():
    plant, pairs = _stiff_loop()
    b = bd.practical_bound(plant, pairs, initial_state=[1.0, -1.0])
    exact = _decoupled_exact(plant, pairs)
    assert b.covered and b.rigorous
    for u, e in zip(b.ultimate, exact):  # an enclosure from above, and tight (1.5x was the target)
        assert mp.mpf(float(u)) >= e and u <= float(e) * (1 + 1e-5), (u, e)
    assert float(exact[0]) == pytest.approx(7.515, rel=1e-4) and float(exact[1]) == pytest.approx(3.99, rel=1e-4)


def test_stiff_plant_in_a_design_loop_is_tight_too():
    """rigorous=False (a design's inner evaluations) took the float march on every plant: 457 for
    the exact 3.99, after 400,000 steps. On a stiff loop the enclosure is the cheaper of the two."""
    plant, pairs = _stiff_loop()
    b = bd.practical_bound(plant, pairs, initial_state=[1.0, -1.0], rigorous=False)
    for u, e in zip(b.ultimate, _decoupled_exact(plant, pairs)):
        assert mp.mpf(float(u)) >= e and u <= float(e) * (1 + 1e-5), (u, e)
    # a loop that is not stiff keeps the march
    assert not bd.practical_bound(PAPER_PLANT, ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), rigorous=False).rigorous


def test_stiff_plant_transient_follows_each_mode():
    """The bounds for all t on the stiff plant: decoupled loops, potentials at 0, so w0 = x0 and each
    state's free response is x0_k e^{lam_k t} exactly (a Lyapunov envelope gave the fast state 451)."""
    plant, pairs = _stiff_loop()
    x0 = [1.0, -1.0]
    b = bd.practical_bound(plant, pairs, initial_state=x0)
    exact = _decoupled_exact(plant, pairs)
    mp.mp.dps = 40
    for u, e, x in zip(b.uniform, exact, x0):  # |x_k(t)| <= ultimate_k + |x0_k| e^{lam_k t}
        assert u == pytest.approx(float(e + abs(mp.mpf(x))), rel=1e-9)
    # the slow state's free response |x0_1| e^{-0.001 t} is within 1% of |x|_inf's bound at ln(1/0.0752..)/0.001
    settle = mp.log(abs(mp.mpf(x0[0])) / (mp.mpf(b.settle_rtol) * mp.mpf(float(b.ultimate_inf)))) / mp.mpf("0.001")
    assert b.settling_time == pytest.approx(float(settle), rel=1e-6)
    run = ns.simulate(plant, pairs, 5.0, x0)
    dense = np.abs(run.sample(np.linspace(0.0, 5.0, 100_001)).states).max(axis=1)
    assert np.all(dense <= b.uniform) and not b.check(run).violated


@pytest.mark.parametrize("fast", [1e2, 1e4, 1e6, 1e8])
def test_l1_cost_does_not_grow_with_stiffness(fast):
    """A_cl = diag(-0.001, -fast): the pieces proved stay few, the norms exact to rtol."""
    A = np.diag([-0.001, -fast])
    enc = l1_modal.l1_enclosure(l1_modal.to_arb_mat(A), l1_modal.to_arb_mat(np.eye(2)),
                                l1_modal.to_arb_mat(np.array([[0.3, 0.0], [0.0, 2.0]])))
    assert enc is not None and enc.pieces < 500
    assert enc.lo[0, 0] <= 300.0 <= enc.hi[0, 0] and enc.hi[0, 0] <= 300.0 * (1 + 1e-6)
    ref = float(mp.mpf(2.0) / mp.mpf(fast))
    assert enc.lo[1, 1] <= ref <= enc.hi[1, 1] <= ref * (1 + 1e-6)
    assert enc.hi[0, 1] < 1e-20 and enc.hi[1, 0] < 1e-20  # structural zeros stay zero


def test_identical_loops_are_enclosed_block_by_block():
    """An eigenvalue repeated across decoupled loops: each block is enclosed in Arb on its own.

    Two copies of the stiff plant's slow loop beside its fast one (A_cl = diag(-0.001, -0.001,
    -100)): Arb cannot isolate a repeated eigenvalue of the whole A_cl, and the floating-point
    march it fell back to stopped at its step budget, 115x above the fast state's bound.
    """
    plant = ns.Plant(np.diag([0.5, 0.5, 0.0]), np.eye(3), np.eye(3))
    slow, fast = _stiff_loop()[1]
    pairs = [dataclasses.replace(slow, output=k, input=k) for k in (0, 1)] + [dataclasses.replace(fast, output=2, input=2)]
    b = bd.practical_bound(plant, pairs, initial_state=[1.0, 1.0, -1.0])
    assert b.covered and b.rigorous and "Arb" in b.method
    exact = _decoupled_exact(plant, pairs)
    for u, e in zip(b.ultimate, exact):
        assert mp.mpf(float(u)) >= e and u <= float(e) * (1 + 1e-5), (u, e)
    enc = l1_modal.l1_enclosure(*(l1_modal.to_arb_mat(M) for M in (b.analog.A_cl, np.eye(3), np.eye(3))))
    assert enc is not None and enc.pieces < 1500  # a few hundred per block, whatever the stiffness
    assert enc.hi[0, 1] < 1e-300 and enc.hi[1, 2] < 1e-300  # no block feeds another
    run = ns.simulate(plant, pairs, 60.0, [1.0, 1.0, -1.0])
    assert not b.check(run).violated


def _mixed_loops(slow, fast):
    """Three decoupled loops seen through x = T x_loops: one coupled block of A_cl in which the
    first two loops' eigenvalue is repeated exactly (x_i responds to loop k through T[i, k] alone)."""
    T = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    Tinv = np.array([[1.0, 0.0, -1.0], [0.0, 1.0, -1.0], [0.0, 0.0, 1.0]])
    plant = ns.Plant(T @ np.diag([slow[0], slow[0], fast[0]]) @ Tinv, T, Tinv)
    pairs = [dataclasses.replace(slow[1], output=k, input=k) for k in (0, 1)] + [dataclasses.replace(fast[1], output=2,
                                                                                                      input=2)]
    loops = ns.Plant(np.diag([slow[0], slow[0], fast[0]]), np.eye(3), np.eye(3))
    exact = [sum(abs(mp.mpf(T[i, k])) * e for k, e in enumerate(_decoupled_exact(loops, pairs))) for i in range(3)]
    A_cl = ns.theory.analog_equivalent(plant, pairs).A_cl
    assert A_cl[0, 0] == A_cl[1, 1] and A_cl[0, 2] != 0 and A_cl[1, 2] != 0
    return plant, pairs, exact


@pytest.mark.parametrize("stiff", [False, True])
def test_repeated_eigenvalue_in_a_coupled_block_takes_floating_point_modes_and_says_so(stiff):
    """Arb cannot isolate the repeated eigenvalue: the same closed-form integrals of floating-point
    modes, tight and as cheap as isolated ones (the march took 400,000 steps on the stiff one)."""
    slow, fast = _stiff_loop()[1]
    plant, pairs, exact = (_mixed_loops((0.5, slow), (0.0, fast)) if stiff else
                           _mixed_loops((0.2, ns.NeuronPair(alpha=0.1, mu=0.5, delta=0.1)),
                                        (0.5, ns.NeuronPair(alpha=0.1, mu=0.5, delta=0.1))))
    b = bd.practical_bound(plant, pairs)
    assert b.covered and not b.rigorous and "floating-point modes" in b.method
    assert "computed in floating point, with an error estimate" in str(b)
    assert b.ultimate == pytest.approx([float(e) for e in exact], rel=1e-6)
    assert all(u >= float(e) * (1 - 1e-12) for u, e in zip(b.ultimate, exact))


def test_defective_block_falls_back_to_the_march_and_says_so():
    """A Jordan block of A_cl has no modal form at all: the floating-point march."""
    plant = ns.Plant([[0.2, 1.0], [0.0, 0.2]], np.eye(2), np.eye(2))  # A_cl = [[-0.8, 1], [0, -0.8]]
    pairs = [ns.NeuronPair(alpha=0.1, mu=0.5, delta=0.1, output=k, input=k) for k in range(2)]
    b = bd.practical_bound(plant, pairs, [1.0, 1.0])
    assert b.covered and not b.rigorous and "floating-point march" in b.method
    run = ns.simulate(plant, pairs, max(1.2 * b.settling_time, 10.0), [1.0, 1.0])
    assert b.check(run).ok


# --------------------------------------------------------------------------- disturbance and noise


def test_disturbance_and_noise_add_their_l1_gains_exactly():
    """Scalar loop, symmetric pair: the gains from v and w are closed forms."""
    pair = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)
    base = bd.practical_bound(PAPER_PLANT, pair)
    V, W = 0.07, 0.03
    b = bd.practical_bound(PAPER_PLANT, pair, disturbance=V, noise=W)
    # eta' = -4 eta + ... + v - 5 w: ||e^{-4t}||_1 = 1/4, so the x bound grows by V/4 + 5 W/4.
    mp.mp.dps = 30
    extra = mp.mpf(V) / 4 + 5 * mp.mpf(W) / 4
    assert b.ultimate_inf - base.ultimate_inf == pytest.approx(float(extra), rel=1e-6)
    assert b.rigorous and mp.mpf(b.ultimate_inf) >= mp.mpf("0.9375") + extra
    sig = ns.PiecewiseLinear([0.0, 1.0, 2.0], [0.0, -V, 0.02])
    assert bd.practical_bound(PAPER_PLANT, pair, disturbance=sig).disturbance_bound.tolist() == [V]
    with pytest.raises(ValueError, match="noise"):
        bd.practical_bound(PAPER_PLANT, pair, noise=[-1.0])
    with pytest.raises(ValueError, match="disturbance_matrix"):
        bd.practical_bound(PAPER_PLANT, pair, disturbance_matrix=[[1.0]])


def test_paper_noisy_scenario_is_bounded_and_checked():
    sc = ns.load_scenario("paper-noisy")
    b = bd.practical_bound(sc.plant, list(sc.pairs), sc.x0(), disturbance=sc.disturbance,
                           disturbance_matrix=sc.disturbance_matrix, noise=sc.noise)
    assert b.covered and b.rigorous and 0 < b.small_gain < 1 and "disturbance and noise" in b.method
    run = sc.simulate(record_events=True)
    c = b.check(run)
    assert c.bound is b  # the run's signals stay within the sups the bound was computed for
    assert c.ok and c.ultimate_checked and c.max_transient_ratio <= 1


def _random_disturbed(rng):
    n, m = int(rng.integers(1, 5)), int(rng.integers(1, 3))
    ni, no = int(rng.integers(1, 3)), int(rng.integers(1, 3))
    B, C = rng.normal(size=(n, ni)), rng.normal(size=(no, n))
    links = [(int(rng.integers(ni)), int(rng.integers(no))) for _ in range(m)]
    g = np.exp(rng.uniform(np.log(0.3), np.log(3.0), size=m))
    K = np.zeros((ni, no))
    for k, (i, o) in enumerate(links):
        K[i, o] += g[k]
    M = rng.normal(size=(n, n)) / np.sqrt(n)
    M -= (np.max(np.linalg.eigvals(M).real) + rng.uniform(0.3, 2.0)) * np.eye(n)
    pairs = []
    for k, (i, o) in enumerate(links):
        d = float(rng.uniform(0.02, 0.2))
        if rng.random() < 0.6:
            pairs.append(ns.NeuronPair(alpha=g[k] * d, mu=float(rng.uniform(0, 2)), delta=d, output=o, input=i))
        else:
            dd, e = d * rng.uniform(0.5, 2.0, size=2), float(rng.uniform(-0.1, 0.1))
            pairs.append(ns.NeuronPair(alpha=tuple(g[k] * np.array([1 + e, 1 - e]) * dd),
                                       mu=tuple(rng.uniform(0, 2, size=2)), delta=tuple(dd), output=o, input=i))
    plant = ns.Plant(M + B @ K @ C, B, C)
    x0 = rng.normal(size=n)
    x0 *= 10.0 / np.abs(x0).max()
    q = int(rng.integers(1, 3))
    amp = float(rng.uniform(0.01, 0.5))
    v = ns.PiecewiseLinear.uniform_random(60.0, float(rng.uniform(0.01, 0.5)), amp, channels=q,
                                          seed=int(rng.integers(1 << 30)))
    w = ns.PiecewiseLinear.uniform_random(60.0, 0.05, 0.2 * amp, channels=no, seed=int(rng.integers(1 << 30)))
    return plant, tuple(pairs), x0, v, rng.normal(size=(n, q)), w


def test_random_disturbed_plants_never_exceed_the_bounds_on_the_dense_arc():
    """A subset of tools/bench_guarantees.py (which runs 200+): 0 violations, every run decided."""
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 20:
        plant, pairs, x0, v, E, w = _random_disturbed(rng)
        b = bd.practical_bound(plant, pairs, x0, disturbance=v, disturbance_matrix=E, noise=w)
        if not b.covered:
            assert "small-gain" in b.reason
            continue
        t_final = float(min(max(1.2 * b.settling_time, 5.0), 60.0))
        res = ns.simulate(plant, pairs, t_final, x0, disturbance=v, disturbance_matrix=E, noise=w, max_jumps=50_000)
        c = b.check(res)
        assert not c.violated and c.ok_transient and c.ok_dwell, f"plant {checked}:\n{c}"
        assert c.ok == (res.t_end >= b.settling_time)
        checked += 1


# --------------------------------------------------------------------------- the whole arc


def test_check_sees_peaks_between_jumps():
    """A lightly damped oscillator: its peaks lie inside flow intervals, not at jump sides."""
    A = np.array([[-0.3, 4.0], [-4.0, -0.3]])
    plant = ns.Plant(A + np.array([[0.0], [1.0]]) @ np.array([[0.6, 0.0]]), [[0.0], [1.0]], [[1.0, 0.0]])
    pair = ns.NeuronPair(alpha=0.02, mu=0.0, delta=0.1, output=0, input=0)
    b = bd.practical_bound(plant, pair, initial_state=[2.0, 0.0])
    assert b.covered
    res = ns.simulate(plant, pair, t_final=max(1.1 * b.settling_time, 10.0), initial_state=[2.0, 0.0])
    arc = res.hybrid_arc()
    fine = res.sample(np.linspace(b.settling_time, res.t_end, 200_001)).states
    true_peak = np.abs(fine).max(axis=1)
    sides = np.abs(arc.states[:, arc.time >= b.settling_time]).max(axis=1)
    c = b.check(res)
    assert c.ok
    assert np.all(c.observed_after_upper >= true_peak)            # proved sup >= the dense samples'
    assert np.all(c.observed_after <= true_peak * (1 + 1e-12))    # and attained at samples
    # and close to it: the proved sup covers the whole flow interval that straddles the settling
    # time, so it is compared with the peak from one sample spacing before it
    wider = res.sample(np.linspace(b.settling_time - c.spacing, res.t_end, 200_001)).states
    assert np.all(c.observed_after_upper <= np.abs(wider).max(axis=1) * (1 + 1e-3))
    assert np.max(true_peak / np.maximum(sides, 1e-300)) > 1.01   # jump sides alone miss it
    # A bound between the jump-side maximum and the true peak is reported violated.
    lim = float((sides.max() + true_peak.max()) / 2)
    tight = dataclasses.replace(b, ultimate=np.full(2, lim), ultimate_inf=lim, settle_rtol=0.0)
    assert tight.check(res).violated and tight.check(res).status == "violated"


def test_potentials_above_threshold_fire_first_and_are_covered():
    pair = ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1)
    b = bd.practical_bound(PAPER_PLANT, pair, [2.0], [[0.35, 0.0]])
    assert b.covered and b.initial_firings == 1
    res = ns.simulate(PAPER_PLANT, pair, t_final=10.0, initial_state=[2.0], initial_potentials=[[0.35, 0.0]])
    assert res.spikes.time[0] == 0.0 and res.sample([0.0]).states[0, 0] == 1.5  # fired at t = 0
    c = b.check(res)
    assert c.ok, str(c)


# --------------------------------------------------------------------------- neurospike guarantee


def _toml(tmp_path, name, body):
    p = tmp_path / name
    p.write_text(body)
    return str(p)


SCALAR = """t_final = {t}
initial_state = [{x0}]
{extra}
[plant]
A = 1.0
B = 1.0
C = 1.0
[[pairs]]
alpha = 0.5
mu = 0.5
delta = 0.1
"""


def test_guarantee_exit_status_table(tmp_path, capsys, monkeypatch):
    def status(path, *more):
        rc = main(["guarantee", path, *more])
        return rc, capsys.readouterr()

    # 0 guaranteed: the run outlasts the settling time and satisfies every bound.
    rc, out = status(_toml(tmp_path, "ok.toml", SCALAR.format(t=10.0, x0=20.0, extra="")))
    assert rc == 0, out.out
    # 4 not checked: the same loop run for 1 s (settling time 1.9 s) is not a pass.
    rc, out = status(_toml(tmp_path, "short.toml", SCALAR.format(t=1.0, x0=20.0, extra="")))
    assert rc == 4 and "ultimate bound not checked" in out.out and out.out.strip().startswith("Theorem 1")
    # 3 nothing guaranteed: A_cl = 1 - 0.5 is not Hurwitz.
    rc, out = status(_toml(tmp_path, "weak.toml", SCALAR.format(t=5.0, x0=1.0, extra="").replace(
        "alpha = 0.5", "alpha = 0.05")))
    assert rc == 3 and "nothing is guaranteed" in out.out
    # 2 bad input.
    rc, out = status(str(tmp_path / "missing.toml"))
    assert rc == 2 and "error" in out.err
    # Potentials above threshold: a valid scenario, not bad input.
    rc, out = status(_toml(tmp_path, "fired.toml", SCALAR.format(t=10.0, x0=2.0,
                                                              extra="initial_potentials = [[0.35, 0.0]]")))
    assert rc == 0, out.out + out.err
    # 1 violated: the same run against a bound ten times too small.
    real = ns.theory.practical_bound

    def shrunk(*a, **k):
        b = real(*a, **k)
        return dataclasses.replace(b, ultimate=b.ultimate / 10, ultimate_inf=b.ultimate_inf / 10)

    monkeypatch.setattr(ns.theory, "practical_bound", shrunk)
    rc, out = status(_toml(tmp_path, "ok.toml", SCALAR.format(t=10.0, x0=20.0, extra="")))
    assert rc == 1 and "VIOLATED" in out.out


def test_theorem_1_is_not_counted_on_disturbed_runs(tmp_path, capsys):
    # x0 = 0.3 inside Theorem 1's region (delta = 0.01 satisfies its threshold condition).
    body = SCALAR.format(t=20.0, x0=0.3, extra="").replace("delta = 0.1", "delta = 0.01")
    clean = _toml(tmp_path, "clean.toml", body)
    rc = main(["guarantee", clean, "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert doc["theorem1"]["conditions"] and doc["theorem1_applies_to_run"] is True and rc == 0
    noisy = _toml(tmp_path, "noisy.toml", body + "[disturbance]\nrandom = { step = 0.01, amplitude = 0.05, seed = 1 }\n")
    rc = main(["guarantee", noisy, "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert doc["theorem1_applies_to_run"] is False
    assert doc["practical_bound"]["disturbance_bound"][0] > 0 and doc["status"] == "guaranteed" and rc == 0


def test_guarantee_for_signal_bounds_given_on_the_command_line(tmp_path, capsys):
    """--disturbance-bound and --noise-bound: a guarantee for every signal within them, checked
    against the scenario's run (within them too, or the command refuses before running)."""
    clean = _toml(tmp_path, "clean.toml", SCALAR.format(t=10.0, x0=20.0, extra=""))
    rc = main(["guarantee", clean, "--json", "--disturbance-bound", "0.05", "--noise-bound", "0.01"])
    doc = json.loads(capsys.readouterr().out)
    b = bd.practical_bound(PAPER_PLANT, ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), [20.0], disturbance=0.05,
                           noise=0.01)
    assert rc == 0 and doc["status"] == "guaranteed"
    assert doc["practical_bound"]["disturbance_bound"] == [0.05] and doc["practical_bound"]["noise_bound"] == [0.01]
    assert doc["practical_bound"]["ultimate_inf"] == b.ultimate_inf > 0.9375  # above the signal-free bound
    # the signal-free run is checked against that bound, not against a new one without signals
    assert b.check(ns.simulate(PAPER_PLANT, ns.NeuronPair(alpha=0.5, mu=0.5, delta=0.1), 10.0, [20.0])).bound is b
    # the scenario's own disturbance reaches 0.1: a bound of 0.05 contradicts it (bad input, before the run)
    rc = main(["guarantee", str(EXAMPLES / "paper_noisy.toml"), "--disturbance-bound", "0.05"])
    assert rc == 2 and "above the bound" in capsys.readouterr().err
    for bad in ("-1", "x", "inf"):
        assert main(["guarantee", clean, "--noise-bound", bad]) == 2
        assert "--noise-bound: expected" in capsys.readouterr().err
    rc = main(["guarantee", clean, "--noise-bound", "0.1,0.2"])
    assert rc == 2 and "noise needs 1 channel(s), got 2" in capsys.readouterr().err
