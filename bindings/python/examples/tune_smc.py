"""Tunes the SMC gains (k1, k2, k3) on paper-fig5 for the shortest settle time: optuna if it
is installed, else scipy's Nelder-Mead, else a random search. --fast: kinematic plant and
ideal sensing; --trials: the budget; --set: more overrides (key=value)."""
import argparse, numpy as np, pixytrack

p = argparse.ArgumentParser(description=__doc__)
p.add_argument("--trials", type=int, default=40)
p.add_argument("--fast", action="store_true")
p.add_argument("--set", action="append", default=[])
a = p.parse_args()
base = (["plant.model=kinematic", "sensors.model=geometric"] if a.fast else []) + a.set
sc = pixytrack.Scenario.load("paper-fig5", set=base)

def settle(k):  # s; a run that never settles counts twice its duration
    s, _ = pixytrack.run(sc.with_set({"controller.gains": [float(x) for x in k]}))
    return s["settle_time"] if s["settle_time"] is not None else 2 * sc.duration

lo, hi = np.array([0.001, 0.05, 0.1]), np.array([0.2, 3.0, 5.0])
try:
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=0))
    study.optimize(lambda t: settle([t.suggest_float(f"k{i + 1}", lo[i], hi[i], log=True)
                                     for i in range(3)]), n_trials=a.trials)
    how, best, t = "optuna", list(study.best_params.values()), study.best_value
except ImportError:
    try:
        from scipy.optimize import minimize
        r = minimize(lambda z: settle(np.clip(z, lo, hi)), [0.01, 0.5, 1.0],
                     method="Nelder-Mead", options={"maxfev": a.trials})
        how, best, t = "scipy", np.clip(r.x, lo, hi).tolist(), r.fun
    except ImportError:
        rng = np.random.default_rng(0)
        cands = [[0.01, 0.5, 1.0]] + [np.exp(rng.uniform(np.log(lo), np.log(hi))).tolist()
                                      for _ in range(a.trials - 1)]
        how, (t, best) = "random search", min((settle(k), k) for k in cands)
print(f"{how}: best gains k1={best[0]:.4g} k2={best[1]:.4g} k3={best[2]:.4g}, "
      f"settle time {t:.3f} s")
