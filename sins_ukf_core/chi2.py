"""The chi-square quantiles the gates and the health monitor compare Mahalanobis distances with.

``scipy.stats.chi2.ppf(p, k)`` is ``2 * gammaincinv(k / 2, p)`` (scipy's own definition); taken
here from ``scipy.special`` because importing ``scipy.stats`` costs 1-2 s of every start-up
(process_bag's, the node's) for these few numbers.
"""

from __future__ import annotations

import math

from scipy.special import gammaincinv


def chi2_quantile(probability: float, dof: int) -> float:
    """The value a chi-square variable of ``dof`` degrees of freedom stays below with
    ``probability`` (0 for 0, infinity for 1 and above)."""
    if probability >= 1.0:
        return math.inf
    return 2.0 * float(gammaincinv(0.5 * dof, probability))
