"""Motion-capture recordings: a C3D file (Vicon, Qualisys, OptiTrack exports) read into a
`Recording` through ezc3d (pyomeca's maintained C3D library).

One marker per person: `markers` names them (default every marker of the file, in its order),
each person's position is that marker's coordinate along `axis` (x, y, z, or pc1: the first
principal component of the marker's own path, oriented so that its largest component is
positive).  The frame rate and the units (POINT:RATE, POINT:UNITS) come from the file; times are
(first frame + k) / rate.  A sample whose residual flag is negative (the format's "invalid
point") is missing: frames where any chosen marker is missing are dropped, and the record then
goes through the checks every recording does (`recordings.from_samples`): refused with the frame
named, or resampled with `resample_hz` (gaps beyond `max_gap` are never bridged).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hkbproof.data.recordings import Recording, from_samples
from hkbproof.data.timegrid import FRAME, MAX_GAP, STEP_TOLERANCE
from hkbproof.errors import InputError

AXES = ("x", "y", "z", "pc1")


def _open(path: Path) -> Any:
    import ezc3d  # a compiled library: loaded only for a C3D file

    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        return ezc3d.c3d(str(path))
    except (OSError, RuntimeError, ValueError) as exc:
        why = str(exc).strip() or exc.__class__.__name__
        raise InputError(f"{path.name}: not a readable C3D file ({why})") from None


def _parameter(c3d: Any, group: str, name: str) -> list[Any]:
    try:
        return list(c3d["parameters"][group][name]["value"])
    except KeyError:
        return []


def principal_coordinate(path_xyz: np.ndarray) -> np.ndarray:
    """The coordinate of a 3-d path (M, 3) along its first principal component (NaN rows kept
    as NaN), the direction oriented so that its largest component is positive."""
    ok = np.all(np.isfinite(path_xyz), axis=1)
    centred = path_xyz[ok] - path_xyz[ok].mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    direction = vt[0] * np.sign(vt[0][np.argmax(np.abs(vt[0]))])
    out = np.full(path_xyz.shape[0], np.nan)
    out[ok] = centred @ direction
    return out


def read_c3d(path: str | Path, *, markers: tuple[str, ...] | None = None, axis: str = "pc1", units: str = "",
             resample_hz: float | None = None, step_tolerance: float = STEP_TOLERANCE, max_gap: float = MAX_GAP,
             drop_dead: bool = False) -> Recording:
    """A Recording of one marker per person from a C3D file (see the module docstring)."""
    p = Path(path)
    if axis not in AXES:
        raise InputError(f"`axis` {axis!r}: expected one of {', '.join(AXES)}")
    c3d = _open(p)
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, markers, frames)
    labels = [str(s).strip() for s in _parameter(c3d, "POINT", "LABELS")][:points.shape[1]]
    if points.shape[1] == 0 or points.shape[2] == 0 or not labels:
        raise InputError(f"{p.name}: the file holds no marker points (POINT:USED = 0); a C3D file of analog data "
                         "only has no movement to measure")
    rate = float((_parameter(c3d, "POINT", "RATE") or [0.0])[0])
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"{p.name}: POINT:RATE is {rate:g}; a positive frame rate is needed")
    chosen = tuple(labels) if markers is None else markers
    for name in chosen:
        if name not in labels:
            raise InputError(f"{p.name}: `markers` {name!r} is not a marker of the file (markers: {', '.join(labels)})")
    if len(set(chosen)) != len(chosen):
        raise InputError(f"{p.name}: `markers` names a marker twice")
    idx = [labels.index(n) for n in chosen]
    xyz = np.transpose(points[:3, idx, :], (2, 1, 0))  # (frames, people, 3)
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)[0, idx, :].T
    xyz[residuals < 0] = np.nan
    if axis == "pc1":
        x = np.column_stack([principal_coordinate(xyz[:, k]) for k in range(len(idx))])
    else:
        x = xyz[:, :, AXES.index(axis)]
    first = int(c3d["header"]["points"]["first_frame"])
    frames = first + np.arange(x.shape[0])
    present = np.all(np.isfinite(x), axis=1)
    if present.sum() < 2:
        raise InputError(f"{p.name}: the chosen markers are all missing in almost every frame")
    unit = units or str((_parameter(c3d, "POINT", "UNITS") or [""])[0]).strip()
    rec = from_samples(frames[present] / rate, x[present], chosen, source=p.name, units=unit, lines=frames[present],
                       resample_hz=resample_hz, step_tolerance=step_tolerance, max_gap=max_gap, time_column=FRAME,
                       drop_dead=drop_dead)
    lost = int((~present).sum())
    what = (f"C3D at {rate:g} Hz: marker{'s' if len(chosen) > 1 else ''} {', '.join(chosen)} along "
            + ("each path's first principal component" if axis == "pc1" else axis)
            + (f"; {lost} frame{'s' if lost > 1 else ''} with a missing marker dropped" if lost else ""))
    return rec.replace(history=(rec.history[0], what, *rec.history[1:]))
