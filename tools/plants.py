"""A gallery of realistic plants for benchmarks and examples.

Each function returns ``(plant, pairs, x0, t_final)``: an ``ns.Plant``, a list of
``ns.NeuronPair``, the initial state and a horizon over which the closed loop fires some
60 spikes (the benchmarks' setting: one pair, collocated output ``C = B^T`` where that is
physical, alpha 0.2, mu 0.5, delta 0.05 unless the plant's units ask for others).

``GALLERY`` maps a short key to a zero-argument builder, for the benchmarks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import neurospike as ns

ALPHA, MU, DELTA = 0.2, 0.5, 0.05


def _pair(alpha: float = ALPHA, mu: float = MU, delta: float = DELTA) -> list:
    return [ns.NeuronPair(alpha, mu, delta)]


def dc_motor():
    """Armature-controlled DC motor, states (current i [A], speed w [rad/s]), input voltage.

    L di/dt = -R i - k w + V, J dw/dt = k i - b w: electrical pole near -R/L = -1e3 s^-1,
    mechanical pole near -1 s^-1. The pair watches the speed; a spike is a voltage pulse.
    """
    R, L, k, J, b = 1.0, 1e-3, 0.05, 0.01, 0.01
    A = [[-R / L, -k / L], [k / J, -b / J]]
    B = [[1.0 / L], [0.0]]
    C = [[0.0, 1.0]]
    return ns.Plant(A, B, C), _pair(alpha=1e-3, mu=0.5, delta=0.05), np.array([0.0, 20.0]), 0.17


def inverted_pendulum():
    """Linearised inverted pendulum on a cart, states (x, x', theta, theta'), input force.

    Cart mass M, pole mass m, length l: the upright pole is unstable (pole near +3.3 s^-1).
    The pair watches a stabilising combination of the states (an LQR gain's direction), as a
    sliding-mode designer would.
    """
    M, m, l, g = 1.0, 0.1, 1.0, 9.81
    A = np.array([[0, 1, 0, 0], [0, 0, -m * g / M, 0], [0, 0, 0, 1], [0, 0, (M + m) * g / (M * l), 0]])
    B = np.array([[0.0], [1.0 / M], [0.0], [-1.0 / (M * l)]])
    C = np.array([[-1.0, -2.0, -30.0, -8.0]]) / 30.0
    return ns.Plant(A, B, C), _pair(alpha=0.05, mu=0.5, delta=0.002), np.array([0.0, 0.0, 0.05, 0.0]), 20.0


def spring_chain(masses: int = 10):
    """Chain of unit masses and springs (k = 1, damping 0.02), states (positions, velocities).

    n = 2 masses (20 by default). A force on the first mass; the pair watches its velocity
    (collocated).
    """
    N = masses
    K = 2 * np.eye(N) - np.eye(N, k=1) - np.eye(N, k=-1)
    K[-1, -1] = 1.0  # free end
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-K, -0.02 * K]])
    B = np.zeros((2 * N, 1))
    B[N, 0] = 1.0
    x0 = np.zeros(2 * N)
    x0[:N] = 2.0
    return ns.Plant(A, B, B.T), _pair(), x0, 40.0


def flexible_beam(modes: int = 20):
    """Modal model of a pinned-pinned beam: modes i = 1..20 at omega_i = i^2 rad/s, damping
    ratio 0.005, each as (q_i omega_i, q_i') so that the blocks are balanced. n = 2 modes.

    A force at 0.3 of the span; the pair watches the collocated velocity.
    """
    n = 2 * modes
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    for i in range(modes):
        w, zeta = float(i + 1) ** 2, 0.005
        A[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = [[0.0, w], [-w, -2 * zeta * w]]
        B[2 * i + 1, 0] = np.sin((i + 1) * np.pi * 0.3)
    return ns.Plant(A, B, B.T), _pair(), 2.0 * np.ones(n) / np.sqrt(modes), 6.6


def _orthogonal(n: int, rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def stiff(spread: float = 1e4, n: int = 4, seed: int = 1):
    """Random plant with one slow unstable mode (+1) and stable modes -1 .. -spread (log-spaced),
    in random orthogonal coordinates; one pair with a collocated output: the stiffness rows of the cost table."""
    rng = np.random.default_rng(seed)
    lam = np.concatenate([[1.0], -np.logspace(0.0, np.log10(spread), n - 1)])
    Q = _orthogonal(n, rng)
    A = Q @ np.diag(lam) @ Q.T
    B = rng.standard_normal((n, 1))
    B /= np.linalg.norm(B)
    return ns.Plant(A, B, B.T), _pair(), 2.0 * np.ones(n), 3.0


def badly_scaled(seed: int = 1):
    """``stiff(1e2)`` in mixed units: states multiplied by 1e6, 1, 1e-6, 1e3 (x = D x~, with B
    and C transformed to match, so the outputs and the spikes are the same)."""
    plant, pairs, x0, t_final = stiff(1e2, 4, seed)
    D = np.array([1e6, 1.0, 1e-6, 1e3])
    A = (D[:, None] * plant.A) / D[None, :]
    return ns.Plant(A, D[:, None] * plant.B, plant.C / D[None, :]), pairs, D * x0, t_final


def random_stable(n: int, seed: int = 1):
    """Random stable plant of dimension n: A = R / sqrt(n) - 1.2 I with R standard normal
    (eigenvalues in a disc of radius ~1 about -1.2), one pair with a collocated output."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n) - 1.2 * np.eye(n)
    B = rng.standard_normal((n, 1))
    B /= np.linalg.norm(B)
    return ns.Plant(A, B, B.T), _pair(delta=0.01), 2.0 * np.ones(n), 8.0


GALLERY = {
    "dc_motor": dc_motor,
    "pendulum": inverted_pendulum,
    "spring_chain": spring_chain,
    "beam": flexible_beam,
    "badly_scaled": badly_scaled,
    "stiff_1e2": lambda: stiff(1e2),
    "stiff_1e4": lambda: stiff(1e4),
    "stiff_1e6": lambda: stiff(1e6),
}


# --------------------------------------------------------------------------- published benchmark plants
#
# Plants whose matrices are printed in their sources, each with the source, the equation or file
# it comes from and the licence of the copy taken. The controller is ours: an LQR state gain K
# (python-control, Q = I, R = I unless said otherwise), realised by one neuron pair per input that
# watches y_i = K_i x and kicks input i with gain alpha / delta = 1 and no leak, so that the
# analogue closed loop is A - B K (``ns.design(ns.Plant(A, B, K), gain=I, threshold=delta,
# leak=0)`` gives the same pairs with their guaranteed bound).

EXAMPLE_DATA = Path(__file__).resolve().parents[1] / "examples" / "data"


def _lqr_pairs(A, B, delta: float, Q=None, R=None, states=None) -> tuple:
    """The plant with outputs y = K x and its pairs, K the LQR gain of (A, B) on ``states``
    (all by default; a gain of zero on the others)."""
    import control as ct

    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape
    idx = np.arange(n) if states is None else np.asarray(states)
    Ar, Br = A[np.ix_(idx, idx)], B[idx]
    Qr = np.eye(len(idx)) if Q is None else np.asarray(Q, dtype=float)
    Rr = np.eye(m) if R is None else np.asarray(R, dtype=float)
    K = np.zeros((m, n))
    K[:, idx] = ct.lqr(Ar, Br, Qr, Rr)[0]
    pairs = [ns.NeuronPair(delta, 0.0, delta, output=i, input=i) for i in range(m)]
    return ns.Plant(A, B, K), pairs


def batch_reactor():
    """Linearised unstable batch reactor, the plant of the networked and event-triggered control
    literature (G. C. Walsh, H. Ye, "Scheduling of networked control systems", IEEE Control
    Systems Magazine 21(1), 2001; W. P. M. H. Heemels et al., "An introduction to event-triggered
    and self-triggered control", CDC 2012): n = 4, 2 inputs, eigenvalues 1.99 and 0.06 unstable.

    A and B as printed there (the same numbers are example 1 of Kautsky, Nichols and Van Dooren,
    Int. J. Control 41(5), 1985, reproduced in ``scipy.signal.place_poles``'s docstring, BSD
    licence, where B is printed in column-major order). Start x0 = (1, 0, 1, 0).
    """
    A = [[1.38, -0.2077, 6.715, -5.676],
         [-0.5814, -4.29, 0.0, 0.675],
         [1.067, 4.273, -6.654, 5.893],
         [0.048, 4.273, 1.343, -2.104]]
    B = [[0.0, 0.0],
         [5.679, 0.0],
         [1.136, -3.146],
         [1.136, 0.0]]
    plant, pairs = _lqr_pairs(A, B, delta=0.01)
    return plant, pairs, np.array([1.0, 0.0, 1.0, 0.0]), 10.0


def motor_control():
    """SLICOT benchmark "motor": two identical, decoupled 4-state blocks of a motor control
    loop (n = 8, 2 inputs), so every eigenvalue is repeated (-300, -200, -100 +- 100i, twice);
    entries up to 1.4e5.

    Source: the SLICOT collection as transcribed in JuliaReach/ReachabilityBenchmarks
    (``models/SLICOT/motor/motor_model.jl``, MIT licence): per block, x1' = x2,
    x2' = -1.0865 x2 + 8487.2 x3, x3' = -2592.1 x1 - 21.119 x2 - 698.91 x3 - 141399 x4,
    x4' = x1 - u; start inside its initial set, x1 = 0.0025, x5 = 0.0015. LQR weights
    Q = diag(1e4, 1, 1, 1e4) per block.
    """
    block = np.array([[0.0, 1.0, 0.0, 0.0],
                      [0.0, -1.0865, 8487.2, 0.0],
                      [-2592.1, -21.119, -698.91, -141399.0],
                      [1.0, 0.0, 0.0, 0.0]])
    A = np.kron(np.eye(2), block)
    B = np.zeros((8, 2))
    B[3, 0] = B[7, 1] = -1.0
    # Q = I would trade x1 (0.0025) against x4 (1e-5) and leave a mode at -1.4; weighting the
    # ends of each block by 1e4 keeps every closed-loop mode at least as fast as the open loop's.
    plant, pairs = _lqr_pairs(A, B, delta=2e-7, Q=np.kron(np.eye(2), np.diag([1e4, 1.0, 1.0, 1e4])))
    x0 = np.zeros(8)
    x0[0], x0[4] = 0.0025, 0.0015
    return plant, pairs, x0, 0.1


def vehicle_platoon():
    """ARCH-COMP's vehicle platoon (AFF category, benchmark PLA): a leader and three followers,
    states (e_i, e_i', a_i) per follower, e_i the spacing error to the vehicle ahead: n = 9,
    3 inputs (each follower's commanded acceleration).

    Kinematics e_i' = e_i', e_i'' = a_{i-1} - a_i as in the benchmark's connected mode
    (JuliaReach/ReachabilityBenchmarks ``models/ARCH/AFF/Platooning/Platooning.jl``, MIT
    licence); drivetrain a_i' = -gamma a_i + gamma u_i with gamma = 1/T_i = 0.5, eq. (9) of
    I. Ben Makhlouf, S. Kowalewski, "Networked cooperative platoon of vehicles for testing methods
    and verification tools", ARCH 2014 (as in CORA's ``models/Cora/platoon.m``). The benchmark's
    own feedback is replaced by the pairs; the leader's acceleration (its disturbance input) is 0.
    Start: every state 1, the centre of the benchmark's initial set.
    """
    gamma = 0.5
    A = np.kron(np.eye(3), [[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, -gamma]])
    A[4, 2] = A[7, 5] = 1.0  # e_i'' = a_{i-1} - a_i
    B = np.kron(np.eye(3), [[0.0], [0.0], [gamma]])
    plant, pairs = _lqr_pairs(A, B, delta=0.01)
    return plant, pairs, np.ones(9), 20.0


RENDEZVOUS_GAIN = np.array([[-28.8287, 0.1005, -1449.9754, 0.0046],
                            [-0.087, -33.2562, 0.00462, -1451.5013]])


def spacecraft_rendezvous():
    """ARCH-COMP's spacecraft rendezvous (N. Chan, S. Mitra, "Verifying safety of an autonomous
    spacecraft rendezvous mission", ARCH 2017): linearised Clohessy-Wiltshire-Hill equations of
    the chaser relative to the target in geostationary orbit, states (x, y [m], x', y' [m/min]),
    time in minutes, thrust inputs [N] on a 500 kg chaser: n = 4, 2 inputs.

    A is the benchmark's passive ("aborting") mode, x'' = 3 n^2 x + 2 n y', y'' = -2 n x' with
    3 n^2 = 5.75894721132e-5, 2 n = 0.00876276 (JuliaReach/ReachabilityBenchmarks
    ``models/ARCH/AFF/Rendezvous/SpacecraftRendezvous.jl``, MIT licence); B = I / m_c with
    m_c = 500 kg and the benchmark's LQR gain K_1 of the approach mode
    (``models/ARCH/NLN/SpacecraftRendezvous/eqs.jl``, u = K_1 x), which the pairs realise
    (they watch y = -K_1 x). Start (-900, -400, 0, 0), the centre of the initial set.
    """
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 0], A[2, 3], A[3, 2] = 5.75894721132e-5, 0.00876276, -0.00876276
    B = np.zeros((4, 2))
    B[2, 0] = B[3, 1] = 1.0 / 500.0
    delta = 20.0
    pairs = [ns.NeuronPair(delta, 0.0, delta, output=i, input=i) for i in range(2)]
    return ns.Plant(A, B, -RENDEZVOUS_GAIN), pairs, np.array([-900.0, -400.0, 0.0, 0.0]), 200.0


def filtered_oscillator(filters: int = 4):
    """ARCH-COMP's filtered oscillator (G. Frehse et al., "SpaceEx: scalable verification of
    hybrid systems", CAV 2011): a 2-state oscillator x' = -2 x + 1.4 u, y' = -y - 0.7 u driven by
    a relay on the switching function s = 0.714286 x + y, followed by a chain of ``filters``
    first-order filters x_1' = 5 x - 5 x_1, x_j' = 5 x_{j-1} - 5 x_j: n = 2 + k (k = 4 .. 32 in
    the benchmark), the filter chain one Jordan block of eigenvalue -5 (defective).

    Matrices as in JuliaReach/ReachabilityBenchmarks ``models/FilteredOscillator/
    FilteredOscillator.jl`` (MIT licence), the relay's drive (1.4, -0.7) as the input column. The
    benchmark's relay pushes s away from 0, which makes it oscillate; a neuron pair only pushes
    back, so here one pair watching s regulates the oscillator. Start (0.25, 0, 0, ...), the
    centre of the initial set.
    """
    if not 1 <= filters <= 64:
        raise ValueError(f"filters must be in 1 .. 64, got {filters}")
    n = 2 + filters
    A = np.zeros((n, n))
    A[0, 0], A[1, 1] = -2.0, -1.0
    A[2, 0], A[2, 2] = 5.0, -5.0
    for i in range(3, n):
        A[i, i - 1], A[i, i] = 5.0, -5.0
    B = np.zeros((n, 1))
    B[0, 0], B[1, 0] = 1.4, -0.7
    C = np.zeros((1, n))
    C[0, 0], C[0, 1] = 0.714286, 1.0
    x0 = np.zeros(n)
    x0[0] = 0.25
    return ns.Plant(A, B, C), [ns.NeuronPair(0.002, 0.0, 0.002)], x0, 10.0


def powertrain(theta: int = 1):
    """ARCH-COMP's powertrain with backlash (M. Althoff, B. H. Krogh, "Avoiding geometric
    intersection operations in reachability analysis of hybrid systems", HSCC 2012, after
    A. Lagerberg's Chalmers benchmark R005/2007): engine, backlash, shaft, ``theta`` additional
    rotating masses and the wheels; n = 2 theta + 7, one input (the engine torque command).

    States (x1 = backlash angle [rad], x2 = engine torque [Nm], x3, x4 = reference angle and
    speed, x5, x6 = wheel angle and speed, x7 = engine speed, then angle and speed of each
    additional mass). A is the benchmark's contact mode (x1 >= alpha) from
    JuliaReach/ReachabilityBenchmarks ``models/ARCH/AFF/Powertrain/Powertrain.jl`` (MIT licence),
    in deviations from the contact point (its affine term removed), with the benchmark's PID
    gains set to zero: the pairs replace that controller and drive x2' = (v - x2) / tau_eng. The
    reference states x3, x4 are then decoupled integrators left at 0; the LQR gain acts on the
    others. J_i = 100 kg m^2 as in the benchmark's SpaceEx model (the paper prints 0.01). Start:
    backlash 0.01 rad past contact, engine speed 10 rad/s, wheels at rest.
    """
    if theta < 1:
        raise ValueError(f"theta must be >= 1, got {theta}")
    n = 2 * theta + 7
    tau, gear, J_l, J_m, J_i = 0.1, 12.0, 140.0, 0.3, 100.0
    b_l, b_m, b_i, k_i, k_s = 5.6, 0.0, 1.0, 1e5, 1e4
    A = np.zeros((n, n))
    A[0, 6], A[0, 8] = 1.0 / gear, -1.0
    A[1, 1] = -1.0 / tau
    A[2, 3] = 1.0
    A[4, 5] = 1.0
    A[5, 4], A[5, 5], A[5, n - 2] = -k_i / J_l, -b_l / J_l, k_i / J_l
    A[6, 0], A[6, 1], A[6, 6] = -k_s / (J_m * gear), 1.0 / J_m, -b_m / J_m
    for i in range(7, n - 1, 2):  # 0-based: angle i, speed i + 1 of an additional mass
        A[i, i + 1] = 1.0
        if i == 7:
            A[i + 1, 0], A[i + 1, i] = k_s / J_i, -k_i / J_i
        else:
            A[i + 1, i - 2], A[i + 1, i] = k_i / J_i, -2.0 * k_i / J_i
        A[i + 1, i + 1] = -b_i / J_i
        A[i + 1, 4 if i == n - 2 else i + 2] = k_i / J_i
    B = np.zeros((n, 1))
    B[1, 0] = 1.0 / tau
    states = [i for i in range(n) if i not in (2, 3)]
    plant, pairs = _lqr_pairs(A, B, delta=0.05, states=states)
    x0 = np.zeros(n)
    x0[0], x0[6] = 0.01, 10.0
    return plant, pairs, x0, 10.0


def _slicot_text(name: str) -> dict:
    """A, B, C of a SLICOT model from ``examples/data/NAME.txt`` (one nonzero entry a line)."""
    mats: dict = {}
    for line in (EXAMPLE_DATA / f"{name}.txt").read_text(encoding="utf-8").splitlines():
        if not line or line.startswith("#"):
            continue
        word = line.split()
        if word[0] == "shape":
            mats[word[1]] = np.zeros((int(word[2]), int(word[3])))
        else:
            mats[word[0]][int(word[1]), int(word[2])] = float(word[3])
    return mats


def building():
    """SLICOT benchmark "build": a building (the Los Angeles University Hospital) as a
    second-order structural model, n = 48, one input, one output; stable, lightly damped
    (slowest mode Re = -0.26).

    Matrices from the SLICOT collection of benchmarks for model reduction (Y. Chahlaoui,
    P. Van Dooren, SLICOT Working Note 2002-2), as shipped in JuliaReach/ReachabilityBenchmarks
    (``models/SLICOT/building/building.mat``, MIT licence), written out as text in
    ``examples/data/building.txt``. One pair realises an LQR gain (Q = I, R = 1), which adds
    little to the structure's own damping at this scale. Start: the first ten states at 2.25e-4,
    the centre of ARCH-COMP's initial set for this model.
    """
    m = _slicot_text("building")
    plant, pairs = _lqr_pairs(m["A"], m["B"], delta=1e-7)
    x0 = np.zeros(48)
    x0[:10] = 2.25e-4
    return plant, pairs, x0, 20.0


def space_station():
    """SLICOT benchmark "iss": structural model of component 1r of the International Space
    Station, n = 270, 3 inputs, 3 outputs; stable, very lightly damped (slowest mode
    Re = -0.0031).

    Matrices from the SLICOT collection of benchmarks for model reduction (Y. Chahlaoui,
    P. Van Dooren, SLICOT Working Note 2002-2), as shipped in JuliaReach/ReachabilityBenchmarks
    (``models/SLICOT/iss/iss.mat``, MIT licence), written out as text in ``examples/data/iss.txt``.
    The plant is already stable; three pairs feed each measured output back to its input
    (C_i B_i > 0) with gain alpha / delta = 1e3, which takes about a tenth of the energy out of
    the first 20 s (its slowest modes need far longer). Start: every state 1e-4.
    """
    m = _slicot_text("iss")
    pairs = [ns.NeuronPair(1e-4, 0.0, 1e-7, output=i, input=i) for i in range(3)]
    return ns.Plant(m["A"], m["B"], m["C"]), pairs, np.full(270, 1e-4), 20.0


PUBLISHED = {
    "batch_reactor": batch_reactor,
    "motor_control": motor_control,
    "vehicle_platoon": vehicle_platoon,
    "spacecraft_rendezvous": spacecraft_rendezvous,
    "filtered_oscillator_4": lambda: filtered_oscillator(4),
    "filtered_oscillator_32": lambda: filtered_oscillator(32),
    "powertrain_1": lambda: powertrain(1),
    "building": building,
    "space_station": space_station,
}


# --------------------------------------------------------------------------- structured plants
#
# Plants outside the well-conditioned diagonalisable class, the block flow's home: Jordan blocks
# (the double integrator behind an actuator pole, or behind a double pole: a fast Jordan block),
# a near-defective pair (-1, -1 - 3e-4, cond(V) ~ 7e3) behind a fast pole, and for comparison
# the diagonalisable spring chain behind the same kind of actuator.

STRUCTURED_PAIR = ns.NeuronPair(alpha=0.1, mu=0.5, delta=0.005)


def double_integrator(pole: float):
    """Position, velocity, actuator state: a Jordan block at 0 behind an actuator pole at -pole
    (unit DC gain); the output mixes position and velocity (a PD-like loop)."""
    A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -pole]]
    return ns.Plant(A, [[0.0], [0.0], [pole]], [[1.0, 1.0, 0.0]]), [STRUCTURED_PAIR], [1.0, 0.0, 0.0], 1.0


def double_pole(pole: float):
    """The double integrator behind a double actuator pole at -pole: a fast Jordan block."""
    A = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, -pole, pole], [0.0, 0.0, 0.0, -pole]]
    return (ns.Plant(A, [[0.0], [0.0], [0.0], [pole]], [[1.0, 1.0, 0.0, 0.0]]), [STRUCTURED_PAIR],
            [1.0, 0.0, 0.0, 0.0], 1.0)


def triple_pole(pole: float):
    """The double integrator behind three equal actuator poles at -pole: a fast 3x3 Jordan block."""
    A = np.zeros((5, 5))
    A[0, 1] = A[1, 2] = 1.0
    A[2, 2] = A[3, 3] = A[4, 4] = -pole
    A[2, 3] = A[3, 4] = pole
    B = np.zeros((5, 1))
    B[4, 0] = pole
    return ns.Plant(A, B, [[1.0, 1.0, 0.0, 0.0, 0.0]]), [STRUCTURED_PAIR], [1.0, 0.0, 0.0, 0.0, 0.0], 1.0


def near_defective(pole: float):
    """Eigenvalues -1 and -1 - 3e-4 (cond(V) ~ 7e3) behind an actuator pole at -pole."""
    A = [[-1.0, 1.0, 0.3], [0.0, -1.0 - 3e-4, 1.0], [0.0, 0.0, -pole]]
    return (ns.Plant(A, [[0.0], [0.0], [pole]], [[1.0, 0.0, 0.0]]), [ns.NeuronPair(alpha=0.2, mu=0.5, delta=0.04)],
            [2.0, 1.0, 0.0], 6.0)


def spring_chain_actuated(pole: float):
    """Two unit masses, unit springs (wall-m1-m2), force on m1 through an actuator pole."""
    A = [[0.0, 1.0, 0.0, 0.0, 0.0], [-2.0, 0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0, 0.0],
         [1.0, 0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, -pole]]
    return (ns.Plant(A, [[0.0], [0.0], [0.0], [0.0], [pole]], [[1.0, 1.0, 0.0, 0.0, 0.0]]), [STRUCTURED_PAIR],
            [1.0, 0.0, 0.5, 0.0, 0.0], 2.0)


STRUCTURED = {
    "double integrator, pole -1e3": lambda: double_integrator(1e3),
    "double integrator, pole -1e4": lambda: double_integrator(1e4),
    "double integrator, pole -1e6": lambda: double_integrator(1e6),
    "double integrator, double pole -1e5": lambda: double_pole(1e5),
    "double integrator, double pole -1e6": lambda: double_pole(1e6),
    "double integrator, triple pole -1e5": lambda: triple_pole(1e5),
    "near-defective pair, pole -1e4": lambda: near_defective(1e4),
    "spring chain, pole -1e6": lambda: spring_chain_actuated(1e6),
}
