"""Plots of readings: a fibre's or pixel's spectrum with its error band, a CCD array's power map.

Both work from a reading's record (the ``readings.json`` entry, :meth:`.Reading.record`, as stored on a
Blender object) so the command line and Blender draw the same picture:

* :func:`spectrum_figure` — spectral power per bin (W/nm, or photons/s/nm when the record's ``units``
  are photons/s) against wavelength as a step line (each bin's value is its average over the bin), a
  shaded band of +/- one standard error per bin, the band total P +/- sigma_P in the title and the
  status and samples in a corner;
* :func:`power_map_figure` — the CCD's power per pixel (W) with a colour bar, on a linear or
  logarithmic scale, and the relative standard error sigma/P per pixel beside it; pixel size and total
  power in the title.

An unknown error (``null`` in the record, NaN in an array) is drawn as a gap in the band and written
"unknown", never as zero; pixels without power or error are grey. Records of observers that did not
run ("failed", "not run") give a figure saying so. The functions return a matplotlib ``Figure`` (the
object-oriented API, no pyplot state; tests read the plotted data back from it); :func:`png` renders
one. matplotlib is imported only here, when a plot is made; without it :class:`PlotsUnavailable`
(an ImportError) says how to get it.
"""

import io

import numpy as np

SCALES = ("auto", "linear", "log")
LOG_RANGE = 100.0  # "auto" uses a log colour scale when lit pixels span more than this factor


class PlotsUnavailable(ImportError):
    """matplotlib cannot be imported: plots are skipped, readings are unaffected."""


def _figure(**options):
    try:
        from matplotlib.figure import Figure
    except ImportError as error:
        raise PlotsUnavailable(f"no plots: matplotlib cannot be imported ({error}); install it with "
                               "pip install matplotlib (the Blender extension bundles it)") from None
    return Figure(layout="constrained", **options)


def png(figure, dpi=100):
    """The figure rendered as PNG bytes."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def _floats(sequence):
    """A float64 array of a record's numbers, ``None`` (unknown) as NaN; None for a missing entry."""
    return None if sequence is None else np.array(sequence, dtype=np.float64)


def plus_minus(value, error, units):
    """"v ± e units" with an unknown (None or non-finite) error written as such."""
    if value is None or not np.isfinite(value):
        return f"unknown {units}"
    if error is None or not np.isfinite(error):
        return f"{value:.5g} ± unknown {units}"
    return f"{value:.5g} ± {error:.2g} {units}"


def _provenance(record):
    """Corner lines: status (and what stopped the run), samples (of those requested), error trust."""
    status = record.get("status", "unknown")
    stopped = record.get("stopped_by")
    lines = [f"status: {status}" + (f" ({stopped})" if stopped else "")]
    samples, requested = record.get("samples"), record.get("samples_requested")
    if samples is not None:
        lines.append(f"samples: {samples:,}" + (f" of {requested:,}" if requested not in (None, samples) else ""))
    if record.get("error_trusted") is False:
        lines.append("error bar not trusted")
    return lines


def _corner(axes, record):
    """The provenance lines above the top right corner of ``axes`` (red unless complete and trusted)."""
    complete = record.get("status") == "complete" and record.get("error_trusted") is not False
    axes.set_title("\n".join(_provenance(record)), loc="right", fontsize=8, color="black" if complete else "firebrick")


def _nothing_to_plot(figure, title, record):
    axes = figure.subplots()
    axes.set_axis_off()
    reason = record.get("error") or "no data in the record"
    axes.text(0.5, 0.5, f"nothing to plot: {record.get('status', 'unknown')}\n{reason}", ha="center",
              va="center", wrap=True)
    figure.suptitle(title)
    return figure


def spectrum_figure(record):
    """The spectrum of a fibre's or pixel's record: per-bin spectral power with a +/- sigma band.

    Bins are the record's ``bins`` equal intervals of ``band_nm``; the step line holds
    ``spectral_power_W_nm`` (W/nm, or photons/s/nm), the shaded band runs from value - sigma to
    value + sigma per bin (``spectral_power_error_W_nm``; a gap where it is unknown).
    """
    units = record.get("units", "W")
    title = record.get("name", "?") + (f" ({record['kind']})" if record.get("kind") else "")
    figure = _figure(figsize=(7.0, 4.2))
    spectrum = _floats(record.get("spectral_power_W_nm"))
    if spectrum is None or record.get("status") in ("failed", "not run"):
        return _nothing_to_plot(figure, title, record)
    error = _floats(record.get("spectral_power_error_W_nm"))
    if error is None:
        error = np.full_like(spectrum, np.nan)
    low, high = record["band_nm"]
    edges = np.linspace(low, high, int(record["bins"]) + 1)
    if spectrum.shape != (edges.size - 1,) or error.shape != spectrum.shape:
        raise ValueError(f"{record.get('name')}: the record's spectrum has {spectrum.size} values and "
                         f"{error.size} errors for {edges.size - 1} bins")
    axes = figure.subplots()
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.abs(error / spectrum)[np.isfinite(error) & (spectrum != 0)]
    typical = f" (median {100 * np.median(relative):.2g} % of the bin)" if relative.size else ""
    axes.stairs(spectrum + error, edges, baseline=spectrum - error, fill=True, alpha=0.3, color="tab:blue",
                label=f"± 1 standard error{typical}")
    axes.stairs(spectrum, edges, color="tab:blue", linewidth=1.5, label="spectral power per bin")
    unknown = int(np.count_nonzero(~np.isfinite(error)))
    if unknown:
        axes.plot([], [], " ", label=f"error unknown in {unknown} of {spectrum.size} bins")
    axes.set_xlim(low, high)
    axes.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    axes.set_xlabel("wavelength (nm)")
    axes.set_ylabel("spectral photon rate (photons/s/nm)" if units == "photons/s" else "spectral power (W/nm)")
    figure.suptitle(f"{title}: {'N' if units == 'photons/s' else 'P'} = "
                    f"{plus_minus(record.get('power_W'), record.get('power_error_W'), units)} "
                    f"over {low:g}-{high:g} nm")
    axes.legend(loc="best", fontsize=8)
    axes.grid(alpha=0.3)
    _corner(axes, record)
    return figure


def _colour_scale(data, scale):
    """A log norm over the positive values of ``data`` ("log", or "auto" when they span more than
    LOG_RANGE), else a linear one over its finite values (from 0 when all are positive)."""
    from matplotlib.colors import LogNorm, Normalize

    finite = data[np.isfinite(data)]
    positive = finite[finite > 0]
    if positive.size and (scale == "log" or (scale == "auto" and positive.max() > LOG_RANGE * positive.min())):
        return LogNorm(positive.min(), positive.max())
    return Normalize(min(0.0, finite.min(initial=0.0)), finite.max(initial=0.0))


def power_map_figure(record, power, error, pixel_size_m, scale="auto"):
    """A CCD array's power map (ny, nx; row 0 at the top, +Y) with a colour bar, and its relative error.

    ``record``: the array's stored entry (``power_W`` its total, ``power_error_W`` that total's error);
    ``power``, ``error``: the per-pixel power and standard error (W, or photons/s); ``pixel_size_m``:
    (width, height) of one pixel. ``scale``: "linear", "log" (pixels without power are grey) or "auto"
    (log when the lit pixels span more than a factor LOG_RANGE), for each map separately.
    """
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {', '.join(SCALES)}, got {scale!r}")
    units = record.get("units", "W")
    power, error = np.asarray(power, dtype=np.float64), np.asarray(error, dtype=np.float64)
    if power.ndim != 2 or error.shape != power.shape:
        raise ValueError(f"power and error maps must be 2-D of one shape, got {power.shape} and {error.shape}")
    ny, nx = power.shape
    width, height = pixel_size_m
    figure = _figure(figsize=(11.0, 4.6))
    from matplotlib import colormaps
    from matplotlib.colors import LogNorm

    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(power != 0, error / np.abs(power), np.nan)
    extent = np.array([-nx * width, nx * width, -ny * height, ny * height]) * 0.5e3  # mm, centred
    power_axes, error_axes = figure.subplots(1, 2)
    for axes, data, colour_map, label, title in (
            (power_axes, power, "inferno", f"power per pixel ({units})", "power"),
            (error_axes, relative, "viridis", "relative standard error σ/P", "relative error")):
        norm = _colour_scale(data, scale)
        if isinstance(norm, LogNorm):
            data, label = np.where(data > 0, data, np.nan), f"{label}, log scale"
        if not np.all(np.isfinite(data)):
            label += "; grey: none or unknown"
        axes.set_title(title, loc="left")
        colours = axes.imshow(np.ma.masked_invalid(data), origin="upper", extent=extent, interpolation="nearest",
                              norm=norm, cmap=colormaps[colour_map].with_extremes(bad="0.6"))
        figure.colorbar(colours, ax=axes, label=label)
        axes.set(xlabel="x (mm)", ylabel="y (mm)")
    figure.suptitle(f"{record.get('name', '?')}: {nx}×{ny} pixels of {width * 1e3:.4g}×{height * 1e3:.4g} mm, "
                    f"total {plus_minus(record.get('power_W'), record.get('power_error_W'), units)}")
    _corner(error_axes, record)
    return figure
