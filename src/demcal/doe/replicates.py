"""How many times to simulate each design point: from the response's seed-to-seed SD.

A main effect of a two-level design of N runs with r replicates each is the difference of
two means of N r / 2 runs. To find an effect of size ``effect`` with probability
``power`` at significance ``alpha`` (two-sided), the two means need ``n`` runs each, the
smallest whole number (at least 2) at which a two-sample t test of standardised effect
``effect / seed_sd`` reaches that power (statsmodels' ``TTestIndPower.power``); then
``r = ceil(2 n / N)``, at least 1. This is the
normal-theory approximation of the screening ANOVA (its error degrees of freedom come
from the spare columns and the replicates, which the t test's pooled variance stands
for).
"""

from __future__ import annotations

import math

from demcal.errors import InputError, check_range


def replicates_for_effect(seed_sd: float, effect: float, n_runs: int, alpha: float = 0.05,
                          power: float = 0.8) -> int:
    """Replicates per design point (module docstring).

    Parameters
    ----------
    seed_sd : float
        SD of the response from seed to seed at fixed inputs [response unit], > 0.
    effect : float
        Smallest main effect (high minus low) the design must find [same unit], > 0.
    n_runs : int
        Runs of the design (e.g. 12 for a 12-run Plackett-Burman), >= 4.
    alpha, power : float
        Significance level and probability of finding the effect, in (0, 1).
    """
    from statsmodels.stats.power import TTestIndPower

    check_range("seed_sd", seed_sd, 0.0, lo_open=True)
    check_range("effect", effect, 0.0, lo_open=True)
    check_range("alpha", alpha, 0.0, 1.0, lo_open=True, hi_open=True)
    check_range("power", power, 0.0, 1.0, lo_open=True, hi_open=True)
    if int(n_runs) < 4:
        raise InputError("n_runs", f"a two-level design has at least 4 runs, got {n_runs}")
    es = effect / seed_sd
    tp = TTestIndPower()
    n = 2  # the smallest group a t test has (statsmodels' root finder fails below)
    while tp.power(effect_size=es, nobs1=n, alpha=alpha, ratio=1.0) < power:
        n += 1
        if n > 100000:
            raise InputError("effect", f"an effect of {effect:g} is not detectable with "
                             f"a seed SD of {seed_sd:g}")
    return max(1, math.ceil(2.0 * n / int(n_runs)))
