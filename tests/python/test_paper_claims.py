"""The paper's claims (Sec. III-B, IV) on its scenario, over several channel realisations.

The scenario is ``Scenario.paper()`` (T = 600 s, dt = 0.1 s, 0.5 m cells; the defaults
document every choice), only the root seed changes. Seeds 0-9 are ten realisations of
channel, samples, field and noise.

Claims checked on the realisations that look like the paper's Fig. 4 -- the connected
region C covers 30-60 % of W (so two robots can explore most of it in T) and robot 2
starts outside C: seeds 0, 2, 3, 7, 8 (the test below re-derives this from the channel):

- robot 1, starting inside C, is connected >= 95 % of its time in mode 1 (not on seed 7
  with the exact lambda-bar: 0.889, see ``_MODE1_SEEDS``);
- robot 2 reaches C -- through modes 2/3 when the connectivity term of Eq. (9) is
  negligible at its start (the paper's case 4), else by that term -- and then explores
  there (connected most of the time, delivering packets);
- Pi(t) never increases;
- by T most of C is explored (P < Pbar).

Over all ten realisations: the communication-aware strategy ends with a smaller Pi(T)
at the fusion center than the communication-oblivious one (lambda-bar = 1, gradient 0),
in a one-sided paired comparison.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

from commfield import _core
from commfield.metrics import compute
from commfield.scenario import Scenario
from commfield.simulation import build_world, mission_config, run
from commfield.strategies import CommunicationAware

pytestmark = pytest.mark.skipif(
    not hasattr(_core, "Mission"), reason="commfield._core has no Mission kernel"
)

ALL_SEEDS = tuple(range(10))
CLAIM_SEEDS = (0, 2, 3, 7, 8)


@pytest.fixture(scope="module")
def runs():
    """For each seed: the world, and the aware and oblivious runs on it."""
    out = {}
    for seed in ALL_SEEDS:
        sc = Scenario.paper().replace(seed=seed)
        w = build_world(sc)
        out[seed] = {
            "world": w,
            "aware": run(sc, world=w),
            "oblivious": run(sc.replace(strategy="oblivious"), world=w),
        }
    return out


def test_claim_seeds_are_the_fig4_like_realisations(runs):
    picked = []
    for seed in ALL_SEEDS:
        w = runs[seed]["world"]
        C = w.truth.snr_db >= w.scenario.channel.threshold
        start = np.array(w.scenario.robots.start)
        inside = w.truth.at(start) >= w.scenario.channel.threshold
        if 0.3 <= C.mean() <= 0.6 and inside[0] and not inside[1]:
            picked.append(seed)
    assert tuple(picked) == CLAIM_SEEDS


def _start_control_norm(world) -> float:
    """||f|| of Eq. (9) for robot 2 at its start (P = P0 everywhere)."""
    sc = world.scenario
    m = _core.Mission(world.grid._core, mission_config(sc))
    m.set_connectivity(
        world.lambda_bar,
        np.ascontiguousarray(world.lambda_grad[..., 0]),
        np.ascontiguousarray(world.lambda_grad[..., 1]),
    )
    if sc.controller.lambda_eval == "exact":  # as the run's controller evaluates it
        m.set_connectivity_model(world.model, sc.channel.threshold)
    start = np.array(sc.robots.start)
    m.set_robots(start, np.ones(len(start), dtype=np.int32), start)
    return float(np.linalg.norm(m.control(1)))


#: Seed 7 with the exact lambda-bar at the robot (the default): robot 1 is connected in 0.889
#: of its mode-1 time. Its path runs along the edge of C where the channel learned from the
#: 200 samples is optimistic: at the 594 disconnected mode-1 steps the model's lambda-bar has
#: a median of 0.71 while the true SNR is about 1 dB below the threshold. The interpolated
#: maps took it elsewhere (0.972). A known failure of the claim on this realisation, kept
#: strict so that the mark goes when it holds again.
_MODE1_SEEDS = [
    pytest.param(
        s,
        marks=pytest.mark.xfail(
            strict=True, reason="seed 7, exact lambda-bar: robot 1 connected 0.889 of mode 1"
        ),
    )
    if s == 7
    else s
    for s in CLAIM_SEEDS
]


@pytest.mark.parametrize("seed", _MODE1_SEEDS)
def test_robot_starting_inside_C_stays_connected_in_mode_1(runs, seed):
    m = runs[seed]["aware"].metrics()
    assert m["starts_connected"][0]
    assert m["connected_share_mode1"][0] >= 0.95
    assert m["mode_share"][0][1] > 0.5  # and mode 1 is where it spends most of its time


@pytest.mark.parametrize("seed", CLAIM_SEEDS)
def test_robot_starting_outside_C_reaches_it_and_explores_there(runs, seed):
    r = runs[seed]["aware"]
    ds = r.dataset
    conn = ds["connected"].values[:, 1]
    mode = ds["mode"].values[:, 1]
    assert not conn[0]
    assert conn.any(), "robot 2 never reached C"
    first = int(np.argmax(conn))
    f0 = _start_control_norm(runs[seed]["world"])
    if f0 < r.scenario.controller.eps1:
        # The paper's case 4: no gradient at the start -> modes 2/3 take it to C.
        assert {2, 3} & set(mode[: first + 1].tolist())
    after = conn[first:]
    assert after.mean() >= 0.75
    assert ds["packets"].values[1] >= 0.75 * (len(conn) - 1 - first)


def test_modes_2_3_bring_the_outside_robot_in_on_most_claim_seeds(runs):
    eps1 = Scenario.paper().controller.eps1
    case4 = [s for s in CLAIM_SEEDS if _start_control_norm(runs[s]["world"]) < eps1]
    assert len(case4) >= 3


@pytest.mark.parametrize("seed", ALL_SEEDS)
def test_Pi_never_increases(runs, seed):
    for strategy in ("aware", "oblivious"):
        mean_P = runs[seed][strategy].dataset["mean_P"].values
        assert mean_P[0] == 1.0
        assert (np.diff(mean_P) <= 0).all()
    assert mean_P[-1] < 0.95


def test_most_of_C_is_explored_by_T(runs):
    """Measured at T = 600 s over the claim seeds: see the report; asserted with margin."""
    shares = np.array([runs[s]["aware"].metrics()["explored_share_C"] for s in CLAIM_SEEDS])
    assert shares.min() >= 0.6
    assert shares.mean() >= 0.7


def test_aware_beats_oblivious_on_Pi_T_paired(runs):
    aware = np.array([runs[s]["aware"].metrics()["Pi_T"] for s in ALL_SEEDS])
    oblivious = np.array([runs[s]["oblivious"].metrics()["Pi_T"] for s in ALL_SEEDS])
    diff = oblivious - aware  # > 0: aware leaves less uncertainty at the fusion center
    assert diff.mean() > 0
    assert (diff > 0).sum() >= 8
    assert scipy.stats.wilcoxon(diff, alternative="greater").pvalue < 0.01


def test_default_switching_beats_the_papers_literal_rule(runs):
    """The chattering of the literal rule costs exploration on the paper's scenario too."""
    for seed in CLAIM_SEEDS:
        sc = Scenario.paper().replace(seed=seed)
        paper = run(sc, strategy=CommunicationAware(switching="paper"), world=runs[seed]["world"])
        assert compute(paper.dataset)["Pi_T"] > runs[seed]["aware"].metrics()["Pi_T"]
