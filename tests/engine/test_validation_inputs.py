"""Input checks whose messages and boundaries no radiometric test sees (found by mutation testing).

Each bad setting must be refused with a ValueError whose message names the setting; each value at
the edge of its documented range must be accepted.
"""

import numpy as np
import pytest

from etendue import engine as et


def test_light_settings_are_checked_at_their_documented_bounds():
    """DistantLight angular_radius in [0, pi/2), SpotProfile half_angle in (0, pi], PointLight spot a
    SpotProfile (message names it exactly)."""
    for bad in (np.pi / 2, 2.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="^angular_radius must be in"):
            et.DistantLight(1.0, (0.0, 0.0, -1.0), angular_radius=bad)
    et.DistantLight(1.0, (0.0, 0.0, -1.0), angular_radius=np.nextafter(np.pi / 2, 0.0))
    full = et.SpotProfile(np.pi)  # a spot may open to the whole sphere
    np.testing.assert_array_equal(full.relative_intensity(np.array([1.0, 0.3, -0.9])), 1.0)
    for bad in (0.0, np.nextafter(np.pi, 4.0)):
        with pytest.raises(ValueError, match="^spot half_angle must be in"):
            et.SpotProfile(bad)
    with pytest.raises(ValueError, match="^spot must be a SpotProfile$"):
        et.PointLight(1.0, spot=0.5)
