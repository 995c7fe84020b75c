"""Which protocol the recording supports: blocked cross-validation's held-out errors compared
robustly (median over folds, paired differences), the one-standard-error rule for the
simplest protocol, and the protocols the record cannot tell apart."""

from __future__ import annotations

import numpy as np

from hkbproof.fit.protocols import ENTRAINED, ProtocolFit, robust_sigma

TIE = 0.01  # cross-validation errors closer than this fraction of the best are ties
DRIVE_MATERIAL = 0.1  # the share of NC's held-out error a drive must explain to be chosen


def within_noise(f: ProtocolFit, best: ProtocolFit) -> bool:
    """Is f's held-out error within the folds' noise of best's?  Paired over folds, robustly:
    the median difference at most its robust standard error, or within TIE of the best."""
    diff = f.cv_folds - best.cv_folds
    return bool(np.median(diff) <= max(robust_sigma(diff) / np.sqrt(diff.size), TIE * best.cv_error))


def drive_explains(fits: list[ProtocolFit]) -> bool:
    """Does the entrained protocol's drive explain at least DRIVE_MATERIAL of the held-out
    error that NC leaves?  A drive is always on offer: any component common to the record
    (a metronome, but also a shared clock's jitter, one camera's shake) lowers the error a
    little, so a drive must explain a material share before it is called a cause."""
    nc = next(f for f in fits if f.kind == "nc")
    entrained = next(f for f in fits if f.kind == ENTRAINED)
    return entrained.cv_error <= (1 - DRIVE_MATERIAL) * nc.cv_error


def choose(fits: list[ProtocolFit]) -> ProtocolFit:
    """The protocol with the lowest cross-validation error (median over folds), unless a
    protocol with fewer coefficients is within the folds' noise of it (`within_noise`): then
    the simplest such (the one-standard-error rule, so that noise does not buy coefficients; a
    coupling fitted at strength 0 ties with NC).  The drive competes only when it explains a
    material share (`drive_explains`)."""
    if any(f.kind == ENTRAINED for f in fits) and not drive_explains(fits):
        fits = [f for f in fits if f.kind != ENTRAINED]
    best = min(fits, key=lambda f: f.cv_error)
    for f in sorted(fits, key=lambda f: (f.n_coefficients, f.cv_error)):
        if f.n_coefficients >= best.n_coefficients:
            break
        if within_noise(f, best):
            return f
    return best


def indistinguishable(fits: list[ProtocolFit], chosen: ProtocolFit) -> tuple[str, ...]:
    """The other protocols whose held-out error the data cannot tell from the chosen one's
    (either way within the folds' noise): the recording does not decide between them."""
    return tuple(f.kind for f in fits if f is not chosen and within_noise(f, chosen) and within_noise(chosen, f))
