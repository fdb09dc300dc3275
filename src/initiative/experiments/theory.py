"""Monte Carlo check of the paper's Theorem 1 (degradation time bound, appendix "Relaxation 1").

Model: the robot errs at step t with probability eps_t, independently; every error raises
the rate by k (saturating at 1), starting from eps_0. It is fully degraded once
S_deg = (1 - eps_0) / k errors have accumulated. The theorem: with probability at least
1 - delta it is fully degraded by

    t_deg = ((sqrt(L/2) + sqrt(L/2 + 4 eps_0 S_deg)) / (2 eps_0))^2,   L = ln(1/delta).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..atomic import atomic_save

DEFAULT_CASES = ((0.05, 0.05, 0.1), (0.1, 0.1, 0.05), (0.2, 0.02, 0.1), (0.02, 0.1, 0.01), (0.3, 0.05, 0.2))


def t_deg(eps0: float, k: float, delta: float) -> float:
    if not (0 < eps0 < 1 and k > 0 and 0 < delta < 1):
        raise ValueError("need 0 < eps0 < 1, k > 0, 0 < delta < 1")
    s = (1 - eps0) / k
    L = math.log(1 / delta)
    return ((math.sqrt(L / 2) + math.sqrt(L / 2 + 4 * eps0 * s)) / (2 * eps0)) ** 2


def degradation_times(eps0: float, k: float, horizon: int, runs: int, rng: np.random.Generator) -> np.ndarray:
    """Step at which each simulated robot becomes fully degraded (``horizon + 1`` if not by then)."""
    need = math.ceil((1 - eps0) / k - 1e-12)  # errors needed for the rate to reach 1
    errors = np.zeros(runs, dtype=np.int64)
    when = np.full(runs, horizon + 1, dtype=np.int64)
    alive = np.ones(runs, dtype=bool)
    for t in range(1, horizon + 1):
        rate = np.minimum(1.0, eps0 + k * errors)
        err = alive & (rng.random(runs) < rate)
        errors += err
        newly = alive & (errors >= need)
        when[newly] = t
        alive &= ~newly
        if not alive.any():
            break
    return when


@dataclass
class TheoremCase:
    eps0: float
    k: float
    delta: float
    s_deg: float
    t_deg: float
    runs: int
    p_degraded: float  # empirical P(fully degraded by t_deg)
    bound: float  # 1 - delta
    holds: bool
    median_time: float
    p_without_compounding: float  # P(Binomial(t_deg, eps0) >= S_deg): the non-compounding process the proof bounds

    def to_dict(self) -> dict:
        return asdict(self)


def check_theorem(cases=DEFAULT_CASES, runs: int = 20000, seed: int = 0) -> list[TheoremCase]:
    rng = np.random.default_rng(seed)
    out = []
    for eps0, k, delta in cases:
        td = t_deg(eps0, k, delta)
        horizon = int(math.floor(td))
        times = degradation_times(eps0, k, horizon, runs, rng)
        p = float(np.mean(times <= horizon))
        p_lower = float(np.mean(rng.binomial(horizon, eps0, size=runs) >= math.ceil((1 - eps0) / k - 1e-12)))
        out.append(TheoremCase(eps0, k, delta, (1 - eps0) / k, td, runs, p, 1 - delta, p >= 1 - delta,
                               float(np.median(times)), p_lower))
    return out


def theorem_figure(cases: list[TheoremCase], path, runs: int = 4000, seed: int = 1) -> None:
    """Empirical CDF of the degradation time for each case, with the bound t_deg marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    for i, c in enumerate(cases):
        times = degradation_times(c.eps0, c.k, int(c.t_deg * 1.2) + 1, runs, rng)
        xs = np.sort(times)
        ys = np.arange(1, len(xs) + 1) / len(xs)
        line, = ax.plot(xs / c.t_deg, ys, label=f"ε0={c.eps0}, k={c.k}, δ={c.delta}")
        ax.plot([1.0], [c.p_degraded], "o", color=line.get_color())
        ax.hlines(1 - c.delta, 0.8, 1.2, colors=line.get_color(), linestyles=":")
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_xlabel("steps / t_deg (log scale; 1 = the Theorem 1 bound)")
    ax.set_ylabel("P(fully degraded by then)")
    ax.set_title("Theorem 1: fully degraded by t_deg with probability ≥ 1 − δ (dotted)", fontsize=10)
    ax.set_xscale("log")
    ax.set_xlim(0.005, 1.2)
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_save(path, fig.savefig)
    plt.close(fig)
