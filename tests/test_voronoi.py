import numpy as np
import pytest

from core.voronoi import VoronoiRaster


def test_two_sites_in_a_rectangle_move_to_the_centres_of_their_halves():
    region = np.zeros((50, 90), bool)
    region[10:30, 20:80] = True                  # away from the corner: the box is offset
    sites = np.array([[35.0, 15.0], [62.0, 24.0]])
    for step in (1.0, 0.5, 2.0):
        moved, has_cell = VoronoiRaster(region, 1.0, step).centroids(sites)
        assert has_cell.all()
        # the cells split the rectangle at the bisector; near x = 48.5 it is almost upright
        assert moved[0, 0] == pytest.approx(34.5, abs=1.5)
        assert moved[1, 0] == pytest.approx(64.5, abs=1.5)
        assert moved[:, 1] == pytest.approx([20.0, 20.0], abs=1.5)


def test_one_site_moves_to_the_density_weighted_centroid_of_the_region():
    region = np.zeros((40, 40), bool)
    region[5:35, 5:35] = True
    density = np.ones((40, 40))
    density[:, 20:] = 3.0                        # the right half weighs three times more
    site = np.array([[12.3, 12.3]])
    for step in (1.0, 0.5):
        moved, _ = VoronoiRaster(region, density, step).centroids(site)
        # x centroid: (12.5 * 1 + 27.5 * 3) / 4 = 23.75.  The site moves by the offset of
        # the centroid from its grid pixel's centre, so it keeps its place in the pixel:
        # off the centroid by at most half a step
        np.testing.assert_allclose(moved[0], [23.75, 20.0], atol=step / 2 + 1e-9)


def test_a_site_whose_cell_misses_the_region_stays_put():
    region = np.zeros((60, 60), bool)
    region[:, :10] = True                        # an L: the left side and the bottom
    region[50:, :] = True
    # the second site is in the empty corner of the L: its whole cell is outside
    sites = np.array([[5.0, 30.0], [55.0, 5.0], [30.0, 55.0]])
    raster = VoronoiRaster(region, 1.0, 1.0)
    moved, has_cell = raster.centroids(sites)
    np.testing.assert_array_equal(has_cell, [True, False, True])
    np.testing.assert_allclose(moved[1], sites[1])
    # the same answer from a tessellation made beforehand (as the worker thread does)
    again, _ = raster.centroids(sites, raster.tessellate(sites))
    np.testing.assert_allclose(again, moved)


def test_an_empty_region_or_a_bad_step_is_refused():
    with pytest.raises(ValueError, match="empty"):
        VoronoiRaster(np.zeros((5, 5), bool), 1.0, 1.0)
    with pytest.raises(ValueError, match="step must be positive"):
        VoronoiRaster(np.ones((5, 5), bool), 1.0, 0.0)
