"""The BDeu marginal likelihood of a family (§5.2, the chapter's closed form), with a cache.

log P(x_i | x_Pa(i)) = sum_j [lgamma(a/q) - lgamma(a/q + N_ij)]
                     + sum_jk [lgamma(a/(q r) + N_ijk) - lgamma(a/(q r))]
with a the equivalent sample size (1 by default, as in BNT), q the number of parent
configurations and r the child's cardinality. A structure's score is the sum of its
families' scores (eq. 5.2), so every structure search reads family scores from one cache.
"""

from __future__ import annotations

import numpy as np
from scipy.special import gammaln

from baltazar_drake.affordances.network import check_ess
from baltazar_drake.affordances.variables import Dataset
from baltazar_drake.errors import BaltazarError


DIRECT_COUNT_LIMIT = 1 << 20     # parent configurations x states counted in one array


def mask_members(mask: int) -> list[int]:
    """The variable indices in a parent bitmask, ascending."""
    out, i = [], 0
    while mask:
        if mask & 1:
            out.append(i)
        mask >>= 1
        i += 1
    return out


class BDeuScorer:
    """Family scores log P(x_i | x_Pa(i)) for one data set, keyed by (child, parent bitmask)."""

    def __init__(self, data: Dataset, ess: float = 1.0):
        self.ess = check_ess(ess)
        if data.n_rows == 0:
            raise BaltazarError(f"{data.source}: no rows to learn from")
        self.data = data
        self.codes = data.codes
        self.cards = data.cardinalities
        self.n_variables = len(data.variables)
        self._cache: dict[tuple[int, int], float] = {}

    def family(self, child: int, parent_mask: int) -> float:
        key = (child, parent_mask)
        score = self._cache.get(key)
        if score is None:
            score = self._cache[key] = self._score(child, parent_mask)
        return score

    def structure(self, parent_masks) -> float:
        return sum(self.family(i, m) for i, m in enumerate(parent_masks))

    def _score(self, child: int, parent_mask: int) -> float:
        parents = mask_members(parent_mask)
        weights = self.data.family_weights(child)
        r = int(self.cards[child])
        q = 1
        flat = np.zeros(self.codes.shape[0], dtype=np.int64)
        for p in parents:
            flat = flat * int(self.cards[p]) + self.codes[:, p]
            q *= int(self.cards[p])
        # Only observed parent configurations contribute (the others' terms cancel).
        if q * r <= DIRECT_COUNT_LIMIT:
            n_ijk = np.bincount(flat * r + self.codes[:, child], weights=weights,
                                minlength=q * r).reshape(q, r)
            n_ijk = n_ijk[n_ijk.any(axis=1)]
        else:
            _, config = np.unique(flat, return_inverse=True)
            n_configs = int(config.max()) + 1
            n_ijk = np.bincount(config * r + self.codes[:, child], weights=weights,
                                minlength=n_configs * r).reshape(n_configs, r)
        a_j = self.ess / q
        a_jk = a_j / r
        n_ij = n_ijk.sum(axis=1)
        return float(np.sum(gammaln(a_j) - gammaln(a_j + n_ij))
                     + np.sum(gammaln(a_jk + n_ijk)) - n_ijk.size * gammaln(a_jk))

    @property
    def cache_size(self) -> int:
        return len(self._cache)
