"""Time-series helpers of the walk metrics: nearest samples, row interpolation, contact runs."""

from __future__ import annotations

import numpy as np

from heeltoe_walk.metrics.thresholds import CONTACT_GAP_S


def nearest_index(t_src: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Index into sorted ``t_src`` of the sample nearest each ``t_query``."""
    if t_src.size == 0:
        return np.zeros(len(t_query), dtype=int)
    i = np.clip(np.searchsorted(t_src, t_query), 1, max(len(t_src) - 1, 1))
    if len(t_src) == 1:
        return np.zeros(len(t_query), dtype=int)
    left = t_src[i - 1]
    right = t_src[i]
    return np.where(np.abs(t_query - left) <= np.abs(right - t_query), i - 1, i)


def contact_intervals(flag: np.ndarray, t: np.ndarray, min_gap: float = CONTACT_GAP_S) -> list[tuple[int, int]]:
    """[start, end] index pairs of True runs, with gaps shorter than ``min_gap`` [s] bridged and
    runs shorter than ``min_gap`` dropped."""
    runs: list[list[int]] = []
    k, n = 0, len(flag)
    while k < n:
        if flag[k]:
            j = k
            while j + 1 < n and flag[j + 1]:
                j += 1
            if runs and t[k] - t[runs[-1][1]] < min_gap:
                runs[-1][1] = j
            else:
                runs.append([k, j])
            k = j + 1
        else:
            k += 1
    return [(a, b) for a, b in runs if t[b] - t[a] >= min_gap or b == n - 1 or a == 0]


def interp_rows(t_src: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Each column of ``v`` (sampled at ``t_src``) linearly interpolated at ``t``."""
    return np.stack([np.interp(t, t_src, v[:, j]) for j in range(v.shape[1])], axis=1)
