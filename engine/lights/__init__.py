"""Lights: the :class:`~.base.Light` interface and its candidate records (base), point and spot lights
(point), distant lights and suns (distant), emitting surfaces as targets (surface, planar) and the light
sampler (sampler). Spectral quantities per nm: intensity W/sr/nm, irradiance W/m^2/nm, radiance W/m^2/sr/nm."""
