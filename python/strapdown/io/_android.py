"""What the readers of Android phone logs share (IPIN GetSensorData logfiles, Microsoft
indoor-location traces): one tagged reading per text line, grouped by tag and split into
fields with file line numbers, and Android's rotation vector as a quaternion."""

from __future__ import annotations

import numpy as np

from ._clean import split_fields

__all__ = ["last_line", "rotation_vector_quat", "split_group"]


def last_line(lines: list[str]) -> int:
    """1-based number of the file's last non-blank line (0 if none): where a logger cut off
    mid-line leaves its partial reading."""
    last = len(lines)
    while last > 0 and not lines[last - 1].strip():
        last -= 1
    return last


def split_group(lines: list[str], idx: list[int], sep: str, nfields: int, *, source: str,
                last: int, text_ends_line: bool = True
                ) -> tuple[list[str], np.ndarray, list[str]]:
    """The lines ``idx`` (0-based indices into ``lines``, one tag's readings) split into
    ``nfields`` fields each (more are allowed and ignored): ``(tokens, 1-based line numbers,
    repair notes)`` as :func:`strapdown.io._clean.split_fields`, whose truncated-last-line
    repair applies when a reading is on line ``last`` (``text_ends_line``: whether the file
    ends with a line break, see :func:`strapdown.io._clean.ends_line`)."""
    return split_fields([lines[i] for i in idx], sep, nfields, source=source,
                        line_numbers=np.asarray(idx) + 1, last_line=last, allow_extra=True,
                        text_ends_line=text_ends_line)


def rotation_vector_quat(xyz: np.ndarray) -> np.ndarray:
    """Android rotation vectors (N, 3) (the quaternion's x, y, z; device → ENU) as unit
    quaternions (N, 4) ``[w, x, y, z]``, ``w = sqrt(1 − x² − y² − z²)`` (0 where rounding
    makes the vector a little longer than 1)."""
    with np.errstate(over="ignore", invalid="ignore"):
        # a NaN/Inf reading gives a NaN row (its sample is already marked invalid) without
        # numpy's warnings
        w = np.sqrt(np.clip(1.0 - np.sum(xyz * xyz, axis=1), 0.0, None))
        q = np.column_stack([w, xyz])
        return q / np.linalg.norm(q, axis=1, keepdims=True)
