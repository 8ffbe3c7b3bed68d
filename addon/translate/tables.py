"""'nm:value' tables typed into Étendue's settings (emission spectra, n and k, observer responses)."""

import math
import re

import numpy as np


def parse_table(text, owner="table"):
    """Parse ``'nm:value, nm:value, ...'`` into sorted (wavelengths, values) arrays.

    Pairs are separated by commas, semicolons or newlines; within a pair ':' or '=' (whitespace
    around them is ignored, a wavelength may carry an 'nm' suffix). At least two pairs, distinct
    wavelengths > 0, finite values >= 0; otherwise ValueError naming ``owner``.
    """
    wavelengths, (values,) = parse_rows(text, ("value",), owner)
    return wavelengths, values


def parse_rows(text, fields, owner="table"):
    """Parse rows ``'nm:v1:v2, ...'`` with one value per name in ``fields`` (as :func:`parse_table`).

    Returns the sorted wavelengths and a list of one value array per field.
    """
    form = ":".join(("nm",) + tuple(fields))
    items = [item.strip() for item in re.split(r"[,;\n]+", text or "") if item.strip()]
    rows = []
    for item in items:
        parts = re.split(r"\s*[:=]\s*", item)
        if len(parts) != len(fields) + 1:
            raise ValueError(f"{owner}: table entry {item!r} is not '{form}'")
        parts[0] = re.sub(r"\s*nm$", "", parts[0].strip(), flags=re.IGNORECASE)
        try:
            row = [float(part) for part in parts]
        except ValueError:
            raise ValueError(f"{owner}: table entry {item!r} is not '{form}' with numbers") from None
        if not (math.isfinite(row[0]) and row[0] > 0):
            raise ValueError(f"{owner}: wavelength in {item!r} must be finite and > 0 nm")
        if not all(math.isfinite(v) and v >= 0 for v in row[1:]):
            raise ValueError(f"{owner}: {', '.join(fields)} in {item!r} must be finite and >= 0")
        rows.append(row)
    if len(rows) < 2:
        raise ValueError(f"{owner}: the table needs at least two '{form}' entries, got {text!r}")
    table = np.array(sorted(rows))
    if np.any(np.diff(table[:, 0]) <= 0):
        raise ValueError(f"{owner}: the table repeats a wavelength")
    return table[:, 0], list(table[:, 1:].T)
