"""The strategies of ssao_ref.testing take what their docstring promises: sub-strategies or
plain values for the drawn arguments, plain numbers for the bounds."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssao_ref.testing import strategies as sst


@given(sst.cameras(width=64, height=st.just(48), fov_y_deg=50.0))
def test_cameras_take_plain_values_and_strategies(camera):
    # once: width=64 failed 20 frames deep ("'int' object has no attribute 'validate'")
    assert (camera.width, camera.height, camera.fov_y_deg) == (64, 48, 50.0)


@given(sst.images(height=3, width=st.integers(2, 5), dtype=np.float32, lo=0.25, hi=0.5))
def test_images_take_plain_values_and_keep_their_bounds(image):
    assert image.shape[0] == 3 and 2 <= image.shape[1] <= 5 and image.dtype == np.float32
    assert image.min() >= 0.25 and image.max() <= 0.5


@given(sst.unit_vectors(z_min=0.5))
def test_unit_vectors_keep_their_bound(v):
    assert v[2] >= 0.5 and abs(np.linalg.norm(v) - 1.0) < 1e-12


@pytest.mark.parametrize("strategy, match", [
    (sst.images(lo=st.just(0.0)), r"lo is a plain number \(a bound\), got just\(0\.0\)"),
    (sst.unit_vectors(z_min=st.just(0.0)), r"z_min is a plain number"),
])
def test_a_strategy_given_for_a_bound_is_refused_with_its_name(strategy, match):
    @settings(max_examples=1, database=None)
    @given(strategy)
    def draw_one(value):
        pass

    with pytest.raises(ValueError, match=match):
        draw_one()
