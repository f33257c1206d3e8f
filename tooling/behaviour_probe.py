"""Numbers a refactoring must not move: printed one per line, to diff between two checkouts.

Usage (docs in README, "How the code is organised"):
    git worktree add /tmp/before <commit>
    PYTHONPATH=/tmp/before python tooling/behaviour_probe.py > before.txt
    python tooling/behaviour_probe.py > after.txt && diff before.txt after.txt
"""
import gymnasium as gym
import numpy as np

import shakenv  # noqa: F401  (registers the env)
from analysis import theory
from analysis.critical import critical_froude
from shakenv import Column, Drive, linear_inverse_response, simulate

col = Column.paper()
print("theory", repr(theory.inverse_response(col, 120.0)), repr(theory.omega_max(col)),
      repr(theory.response_minimum(col).value))
print("linear", repr(float(linear_inverse_response(col, 120.0))))
for g, w in [(0.3, 120.0), (0.9, 50.0), (0.5, 180.0)]:
    r = simulate(col, Drive.from_froude(g, w))
    print("simulate", g, w, repr(r.margin), repr(r.margin_force), r.n_steps, r.converged)
for model in ("linear", "continuum", "timedomain", "periodic"):
    for crit in ("force", "geometric"):
        if model == "periodic" and crit == "geometric":
            continue
        try:
            c = critical_froude(col, 120.0, criterion=crit, model=model)
        except TypeError:  # an older signature
            c = critical_froude(col, 120.0, criterion=crit,
                                model="nonlinear" if model == "timedomain" else model)
        print("critical", model, crit, repr(c.gamma), c.n_simulations, c.converged)
env = gym.make("shakenv/BeadColumn-v0")
obs, _ = env.reset(seed=3)
rng = np.random.default_rng(0)
for _ in range(6):
    obs, rew, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    print("env", np.array2string(obs, precision=10), repr(rew), info.get("separated"))
