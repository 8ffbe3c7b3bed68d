"""Two runs compared, observer by observer: did a change matter, beyond the Monte-Carlo noise?

Observers are matched by name and frame. For a matched pair of band totals x_A +/- s_A and
x_B +/- s_B (power, or mean radiance for an observer without power) the difference is d = x_B - x_A,
its combined standard error sigma_d = sqrt(s_A^2 + s_B^2) (independent runs) and z = d / sigma_d. For
two independent runs of an unchanged scene each total is close to normal (a mean of many samples),
so z is close to standard normal and |z| > 3 happens by chance in 0.27 % of comparisons: a flagged
observer most likely changed. Runs with the same seed share their random numbers and are not
independent (said in a note: sigma_d then need not describe d). A pair that cannot be compared
(an observer missing from one run, failed or not run, other units or band, an unknown value or error)
says "no comparison: ..." with the reason; an unknown error still shows the difference, without z.

Records are ``readings.json`` observer entries (:meth:`.Reading.record`) or the history entries a
Blender object keeps; :func:`load` reads a ``readings.json``, :class:`Previous` the one already in an
output folder before a run replaces it.
"""

import json
import math
from dataclasses import dataclass

Z_FLAG = 3.0


@dataclass(frozen=True)
class Difference:
    """One observer's comparison: totals before and after, sigma_d and z (None where unknown)."""

    name: str
    frame: object = None
    quantity: str = None
    units: str = None
    before: float = None
    after: float = None
    sigma: float = None
    z: float = None
    problem: str = None
    notes: tuple = ()

    @property
    def difference(self):
        return None if self.before is None or self.after is None else self.after - self.before

    @property
    def flagged(self):
        return self.z is not None and abs(self.z) > Z_FLAG

    def parts(self):
        """The comparison in short phrases: totals, the difference d +/- sigma_d (and relative), z
        (flagged when |z| > Z_FLAG) or why there is none, and the notes."""
        if self.difference is None:
            return [f"no comparison: {self.problem}"]
        d = self.difference
        delta = f"d = {d:+.3e}" + (f" +/- {self.sigma:.2e}" if self.sigma is not None else "") + f" {self.units}"
        if self.before:
            delta += f" ({100 * d / abs(self.before):+.3g} %)"
        verdict = (f"no comparison: {self.problem}" if self.z is None else
                   f"z = {self.z:+.2f}" + (f"  <-- |z| > {Z_FLAG:g}" if self.flagged else ""))
        return [f"{self.quantity} {self.before:.6e} -> {self.after:.6e} {self.units}", delta, verdict, *self.notes]

    def line(self):
        """One line: "name [frame f]: P a -> b W; d = +x +/- s W (+r %); z = +z" and the notes."""
        label = self.name if self.frame is None else f"{self.name} [frame {self.frame}]"
        return f"{label}: " + "; ".join(self.parts())


def _known(value):
    return isinstance(value, (int, float)) and math.isfinite(value)


def band_total(record):
    """(quantity, value, error, units) of a record's band total: power, else mean radiance."""
    if record.get("power_W") is not None:
        return "P", record["power_W"], record.get("power_error_W"), record.get("units", "W")
    units = "W/m^2/sr" if record.get("units", "W") == "W" else f"{record['units']}/m^2/sr"
    return "L", record.get("radiance_W_m2_sr"), record.get("radiance_error_W_m2_sr"), units


def difference(before, after, labels=("A", "B")):
    """The comparison of two records of one observer (either may be None: missing from that run)."""
    present = after if after is not None else before
    name, frame = present.get("name", "?"), present.get("frame")
    for record, label in zip((before, after), labels):
        if record is None:
            return Difference(name, frame, problem=f"not in {label}")
        if record.get("status") in ("failed", "not run"):
            why = f" ({record['error']})" if record.get("error") else ""
            return Difference(name, frame, problem=f"{record['status']} in {label}{why}")
    (quantity, x_a, s_a, units), (other, x_b, s_b, units_b) = band_total(before), band_total(after)
    if (quantity, units) != (other, units_b):
        return Difference(name, frame, problem=f"{labels[0]} has {quantity} in {units}, {labels[1]} {other} in {units_b}")
    if before.get("band_nm") != after.get("band_nm"):
        return Difference(name, frame, problem=f"bands differ ({before.get('band_nm')} and {after.get('band_nm')} nm)")
    for value, label in ((x_a, labels[0]), (x_b, labels[1])):
        if not _known(value):
            return Difference(name, frame, problem=f"the value is unknown in {label}")
    notes = [f"{label} {record['status']}" for record, label in zip((before, after), labels)
             if record.get("status") not in (None, "complete")]
    notes += [f"{label}'s error bar not trusted" for record, label in zip((before, after), labels)
              if record.get("error_trusted") is False]
    if before.get("seed") is not None and before.get("seed") == after.get("seed"):
        notes.append("same seed: the runs are not independent")
    common = dict(name=name, frame=frame, quantity=quantity, units=units, before=x_a, after=x_b, notes=tuple(notes))
    unknown = [label for error, label in ((s_a, labels[0]), (s_b, labels[1])) if not _known(error)]
    if unknown:
        return Difference(**common, problem=f"the error is unknown in {' and '.join(unknown)}")
    sigma = math.hypot(s_a, s_b)
    d = x_b - x_a
    z = d / sigma if sigma > 0 else (0.0 if d == 0 else math.copysign(math.inf, d))
    return Difference(**common, sigma=sigma, z=z)


def _key(record):
    return record.get("name"), record.get("frame")


def compare(before, after, labels=("A", "B")):
    """Differences of two lists of records, matched by (name, frame): the second list's order, then
    the observers only in the first."""
    first = {_key(r): r for r in before}
    second = {_key(r): r for r in after}
    keys = list(second) + [k for k in first if k not in second]
    return [difference(first.get(k), second.get(k), labels) for k in keys]


def report(differences):
    """The differences as lines, with a summary line last."""
    lines = [d.line() for d in differences]
    compared = [d for d in differences if d.z is not None]
    flagged = sum(d.flagged for d in compared)
    lines.append(f"{len(compared)} compared, {flagged} with |z| > {Z_FLAG:g}, "
                 f"{len(differences) - len(compared)} without comparison")
    return lines


def changed_settings(before, after):
    """Lines "setting: a -> b" for the settings (a dict each) that differ."""
    return [f"{key}: {before.get(key)!r} -> {after.get(key)!r}"
            for key in dict.fromkeys([*before, *after]) if before.get(key) != after.get(key)]


def load(path):
    """The observer records of the ``readings.json`` at ``path``; ValueError naming it if unreadable."""
    if not path.is_file():
        raise ValueError(f"cannot read {path}: no such file")
    try:
        document = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"cannot read {path}: {error}") from None
    observers = document.get("observers") if isinstance(document, dict) else None
    if not isinstance(observers, list) or not all(isinstance(o, dict) for o in observers):
        raise ValueError(f"cannot read {path}: no list of observers (is it a readings.json?)")
    return observers


class Previous:
    """The ``readings.json`` in an output folder before a run replaces it (read at construction)."""

    LABELS = ("previous run", "this run")

    def __init__(self, path):
        self.path, self.records, self.problem = path, None, None
        if path.is_file():
            try:
                self.records = load(path)
            except ValueError as error:
                self.problem = str(error)

    def report(self, records):
        """Lines comparing ``records`` with the previous run's (none if there was no previous run)."""
        if self.problem:
            return [f"no comparison with the previous run: {self.problem}"]
        if self.records is None:
            return []
        return [f"compared with the previous {self.path}:", *report(compare(self.records, records, self.LABELS))]
