"""Observers: the :class:`~.base.Observer` interface and its :class:`~.base.RayBatch` (base), apertures with
area that read power (W) and radiance (apertures: pixel, CCD, fibre) and observers without area that read
radiance only (cameras: sight line, pinhole camera)."""
