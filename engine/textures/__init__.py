"""Textures: images read at a hit's texture coordinates (:mod:`.image`, :mod:`.filtering`), their colours
as reflectance spectra through a precomputed table (:mod:`.spectra`), and a compiled scene's texture
tables with the per-hit lookup (:mod:`.table`)."""
