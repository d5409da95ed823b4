"""How often do starting points beyond the first find a better MLE optimum, and does the
screen (``MleOptions.screen_starts``) run them where they do?

Run::

    python bench/bench_multistart.py M SEEDS     # e.g. 200 40, 2000 4

For eight channels on the 100 m workspace (the paper's beta = 50 m with a nugget, short
beta down to 1 m, nugget-heavy ones), SEEDS simulated fields each sampled at M points: the
dense MLE with n_starts = 1, with 4 starts screened (the default) and with all 4 always
(``screen_starts=False``). Prints per channel, as JSON: how many seeds all 4 starts beat 1
by more than 1e-6 (better4) and by more than 1e-3 (better4_1e3), how many 1 start won
(worse4), the largest and smallest gain; how many seeds the screen ran only the first start
(first_only) and how many it lost more than 1e-3 against all 4 (missed); the mean
evaluations of the screened and of the all-starts fits.
"""

from __future__ import annotations

import json
import sys

import commfield as cf
from commfield import _core

CHANNELS = {  # (zeta2, beta, omega2)
    "paper b=50": (20.0, 50.0, 0.5),
    "short b=2": (20.0, 2.0, 0.5),
    "short b=5": (20.0, 5.0, 0.5),
    "b=10": (20.0, 10.0, 0.5),
    "b=2 w=5": (20.0, 2.0, 5.0),
    "b=5 w=10": (10.0, 5.0, 10.0),
    "b=20 w=20": (20.0, 20.0, 20.0),
    "b=1 w=2": (20.0, 1.0, 2.0),
}


def main(m: int, n_seeds: int, channels: dict[str, tuple[float, float, float]] = CHANNELS) -> None:
    base = cf.ChannelModel(base=(10.0, 10.0), base_height=0.5)._core_base()
    grid = cf.Grid(size=(100.0, 100.0), cell=0.5)
    for name, (z, b, w) in channels.items():
        p = cf.ChannelParams(K_PL=60.0, n_PL=2.0, zeta2=z, beta=b, omega2=w)
        gains, missed, first_only, ev_screen, ev_all = [], 0, 0, 0, 0
        for seed in range(n_seeds):
            truth = cf.simulate_channel(
                grid, p, base=(10.0, 10.0), base_height=0.5, seed=1000 + seed
            )
            X, y = truth.sample(n=m, seed=seed)
            r1 = _core.fit_mle(X, y, base, _core.MleOptions(n_starts=1))
            rs = _core.fit_mle(X, y, base, _core.MleOptions(n_starts=4))
            r4 = _core.fit_mle(X, y, base, _core.MleOptions(n_starts=4, screen_starts=False))
            gains.append(r4.report.log_likelihood - r1.report.log_likelihood)
            missed += r4.report.log_likelihood - rs.report.log_likelihood > 1e-3
            first_only += "from 1 of 4 starts" in rs.report.message
            ev_screen += rs.report.n_evaluations
            ev_all += r4.report.n_evaluations
        row = dict(
            M=m,
            channel=name,
            seeds=n_seeds,
            better4=sum(g > 1e-6 for g in gains),
            better4_1e3=sum(g > 1e-3 for g in gains),
            worse4=sum(g < -1e-6 for g in gains),
            max_gain=max(gains),
            min_gain=min(gains),
            first_only=first_only,
            missed=missed,
            evaluations_screened=ev_screen / n_seeds,
            evaluations_all=ev_all / n_seeds,
        )
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]))
